# Multi-agent PPO (RLlib) on the PettingZoo union-boundary env: shoal-train --backend rllib.
# policies: shared (one policy for every AUV) or per-agent (one per AUV).
# Any key can be overridden from the command line: --set hyperparams.lr=1e-4 --set policies=per-agent
backend: rllib
algo: ppo
env: union-boundary
scenario: ismail2012-disturbed
residual: false
policies: shared
n_env_runners: 1
n_envs: 4
n_timesteps: 2000000
seed: 0
env_kwargs:
  reward: dense
  residual_scale: 0.3
model:
  fcnet_hiddens: [64, 64]
  fcnet_activation: tanh
hyperparams:
  lr: 0.0003
  train_batch_size_per_learner: 4000
  minibatch_size: 500
  num_epochs: 5
  gamma: 0.99
  lambda_: 0.95
  clip_param: 0.2
  entropy_coeff: 0.0
  grad_clip: 0.5
eval:
  freq: 200000
  episodes: 8    # sequential on the driver (seeds seed..seed+7 at every evaluation)
  seed: 1000000
checkpoint_freq: 200000
