# PPO on the vehicle-manipulator with direct generalised-force actions (action_mode force, no analytic law):
# a from-scratch baseline for the residual config ppo_uvms-residual.yaml, on the per-episode
# draws of uvms-robust-disturbed (shoal.envs.tasks.uvms_randomization).
#   shoal-train --env uvms --out runs/uvms-force
# Any key can be overridden from the command line: --set hyperparams.learning_rate=1e-4
# Training seeds: env b of the batch is seeded seed + b (0 .. n_envs - 1, auto-resets continue
# each generator); the evaluation callback uses eval.seed .. eval.seed + episodes - 1.
algo: ppo
env: uvms
scenario: uvms-robust-disturbed
residual: false
n_envs: 128
n_timesteps: 2000000     # 100 000 simulated seconds (env steps of 0.05 s)
seed: 0
env_kwargs:
  force_scale: [200.0, 200.0, 200.0, 50.0, 50.0, 50.0, 20.0, 20.0, 20.0]   # N, N m per unit action
  reward_scale: 100.0
  action_cost: 0.001
normalize:
  obs: true
  reward: true
policy: MlpPolicy
hyperparams:
  learning_rate: 0.0003
  n_steps: 64            # 128 envs x 64 = 8192 steps per update
  batch_size: 2048
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch: [64, 64]
    log_std_init: -1.5
eval:
  freq: 100000
  episodes: 8            # one batched environment per episode, the same seeds at every evaluation
  seed: 1000000
checkpoint_freq: 100000
