algo: ppo
env: union-boundary
scenario: ismail2012-disturbed
residual: true
n_envs: 16
n_timesteps: 20000000
seed: 0
env_kwargs:
  reward: dense
  info_level: minimal
  residual_scale: 0.3
  effort_weight: 0.1
  safety_filter: cbf
normalize:
  obs: true
  reward: true
policy: MlpPolicy
hyperparams:
  learning_rate: 0.0003
  n_steps: 256
  batch_size: 4096
  n_epochs: 5
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch:
    - 64
    - 64
    log_std_init: -1.5
eval:
  freq: 200000
  episodes: 16
  seed: 1000000
checkpoint_freq: 200000
