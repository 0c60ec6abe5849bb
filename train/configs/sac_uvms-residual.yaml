# Residual SAC with generalised state-dependent exploration (gSDE) on the vehicle-manipulator
# (issue 12), session 14: the env of the PPO margin config (ppo_uvms-residual-margin.yaml), like
# td3_uvms-residual.yaml. The actor's mean starts at zero (the printed law exactly); gSDE draws
# smooth, state-dependent exploration instead of per-step white noise (log_std_init -3: a small
# start), from the first step (learning_starts 0: SB3's warm-up would draw uniform actions).
#   shoal-train --config sac_uvms-residual --max-minutes 30 --out runs/uvms-sac
algo: sac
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
  gradient_steps: 8      # per 64 transitions
  gamma: 0.99
  tau: 0.005
  use_sde: true
  sde_sample_freq: 8     # a new exploration matrix every 8 steps (0.4 s)
  policy_kwargs:
    net_arch: [128, 128]
    log_std_init: -3.0
eval:
  freq: 100000
  episodes: 8
  seed: 1000000
checkpoint_freq: 100000
keep_checkpoints: true
