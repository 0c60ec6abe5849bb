# Residual PPO on the vehicle-manipulator (issue 12), session 9: the shipped config
# (ppo_uvms-residual.yaml) plus a slope inside the vehicle's sphere (vehicle_margin, margin_weight:
# the flat inside bonus lets a policy hover at the edge) and every checkpoint kept, for selection
# after the run by the acceptance metric (README, "A slope inside the sphere"; shipped as
# uvms-residual-margin-ppo from the snapshot step-2105344 of this config resumed to 2.6 M steps).
#   shoal-train --config ppo_uvms-residual-margin --out runs/uvms-margin
algo: ppo
env: uvms
scenario: uvms-robust-disturbed
residual: true
n_envs: 64
n_timesteps: 2000000     # 100 000 simulated seconds; the session-9 run: 2.0 M steps in 69 min
seed: 0
env_kwargs:
  residual_scale: [40.0, 40.0, 40.0, 5.0, 5.0, 5.0, 2.0, 2.0, 2.0]   # N, N m per unit action
  reward_scale: 0.0      # the squared-hinge potentials give almost no signal near the boundary
  outside_weight: 1.0    # per metre outside the vehicle's / end-effector's intersection
  inside_bonus: 1.0      # per step, half per body inside its intersection: ending early costs reward
  vehicle_margin: 0.05   # m (region-function units): 0 penalty at least this deep inside the sphere
  margin_weight: 10.0    # per metre of that depth missing: -0.5 per step at the boundary and outside
  termination_penalty: 1000.0   # leaving 2 m: more than any stretch of the episode outside
  action_cost: 0.001
normalize:
  obs: true
  reward: true
policy: MlpPolicy
hyperparams:
  learning_rate: 0.0003
  n_steps: 64            # 64 envs x 64 = 4096 steps per update
  batch_size: 1024
  n_epochs: 10
  gamma: 0.99
  gae_lambda: 0.95
  clip_range: 0.2
  ent_coef: 0.0
  max_grad_norm: 0.5
  policy_kwargs:
    net_arch: [64, 64]
    log_std_init: -1.5
eval:
  freq: 50000
  episodes: 8            # one batched environment per episode, the same seeds at every evaluation
  seed: 1000000
checkpoint_freq: 100000
keep_checkpoints: true
