# TD3 on the union-boundary VecEnv (parameter sharing).
algo: td3
env: union-boundary
scenario: ismail2012-disturbed
residual: false
n_envs: 4
n_timesteps: 300000
seed: 0
env_kwargs:
  reward: dense
  info_level: minimal
  residual_scale: 0.3
normalize:
  obs: true
  reward: false
policy: MlpPolicy
hyperparams:
  learning_rate: 0.0003
  buffer_size: 200000
  batch_size: 256
  learning_starts: 2000
  train_freq: 1
  gradient_steps: 1
  noise_type: normal     # exploration noise on the actions in [-1, 1] (RL Zoo keys; without it TD3
  noise_std: 0.1         # explores only during learning_starts): shoal.baselines.sb3_hyperparams
  gamma: 0.99
  policy_kwargs:
    net_arch: [64, 64]
eval:
  freq: 50000
  episodes: 16   # one batched team per episode, the same seeds at every evaluation
  seed: 1000000
checkpoint_freq: 50000
