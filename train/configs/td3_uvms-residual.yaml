# Residual TD3 on the vehicle-manipulator (issue 12), session 14: the env of the PPO margin config
# (ppo_uvms-residual-margin.yaml: uvms-robust-disturbed, the same residual scale, reward terms and
# margin slope) with an off-policy learner, the one family no earlier 30-minute run had tried.
# The actor starts at zero (the printed law exactly) and explores by Gaussian noise on its action
# (std 0.1 of the residual scale: 4 N in surge) from the first step: learning_starts 0, because
# SB3's warm-up draws uniform actions (40 N in surge), which knock the vehicle out of its sphere.
#   shoal-train --config td3_uvms-residual --max-minutes 30 --out runs/uvms-td3
algo: td3
env: uvms
scenario: uvms-robust-disturbed
residual: true
n_envs: 64
n_timesteps: 4000000     # an upper bound: the README's run stops at --max-minutes 30
seed: 0
env_kwargs:
  residual_scale: [40.0, 40.0, 40.0, 5.0, 5.0, 5.0, 2.0, 2.0, 2.0]   # N, N m per unit action
  reward_scale: 0.0
  outside_weight: 1.0
  inside_bonus: 1.0
  termination_penalty: 1000.0
  action_cost: 0.001
  vehicle_margin: 0.05
  margin_weight: 10.0
normalize:
  obs: true
  reward: false          # a replay buffer keeps rewards of every age: one fixed scale
policy: MlpPolicy
hyperparams:
  learning_rate: 0.0003
  buffer_size: 500000
  batch_size: 256
  learning_starts: 0
  train_freq: 1          # one vector step: 64 transitions
  gradient_steps: 16     # per 64 transitions
  noise_type: normal
  noise_std: 0.1
  gamma: 0.99
  tau: 0.005
  policy_kwargs:
    net_arch: [128, 128]
eval:
  freq: 100000
  episodes: 8
  seed: 1000000
checkpoint_freq: 100000
keep_checkpoints: true
