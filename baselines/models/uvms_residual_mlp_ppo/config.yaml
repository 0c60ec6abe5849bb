algo: ppo
env: uvms
scenario: uvms-robust-disturbed
residual: true
n_envs: 64
n_timesteps: 2000000
seed: 0
env_kwargs:
  residual_scale:
  - 40.0
  - 40.0
  - 40.0
  - 5.0
  - 5.0
  - 5.0
  - 2.0
  - 2.0
  - 2.0
  reward_scale: 0.0
  outside_weight: 1.0
  action_cost: 0.001
  inside_bonus: 1.0
  termination_penalty: 1000.0
normalize:
  obs: true
  reward: true
policy: MlpPolicy
hyperparams:
  learning_rate: 0.0003
  n_steps: 64
  batch_size: 1024
  n_epochs: 10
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
  freq: 50000
  episodes: 8
  seed: 1000000
checkpoint_freq: 100000
