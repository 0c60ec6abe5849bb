algo: ppo
env: uvms
scenario: uvms-robust-disturbed
residual: true
n_envs: 64
n_timesteps: 800000
seed: 2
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
  inside_bonus: 1.0
  termination_penalty: 1000.0
  action_cost: 0.001
  vehicle_margin: 0.05
  margin_weight: 10.0
  scenario_options:
    integrator: semi-implicit-euler
normalize:
  obs: true
  reward: true
policy: MlpPolicy
hyperparams:
  learning_rate: lin_3e-4
  n_steps: 64
  batch_size: 128
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch:
      pi: []
      vf:
      - 64
      - 64
    log_std_init: -1.0
eval:
  freq: 100000
  episodes: 8
  seed: 1000000
checkpoint_freq: 100000
keep_checkpoints: true
