# Residual PPO on the vehicle-manipulator (issue 12), session 11: the margin config
# (ppo_uvms-residual-margin.yaml) with 8 x the gradient steps per sample (batch_size 128 instead
# of 1024: 320 minibatch updates per 4096-step rollout instead of 40) and evaluations every
# 100,000 steps. One run, seed 0: 758,528 steps in 30 min, 17 of 20 held-out episodes (12 of 20 fresh) at >= 0.9
# of the last 30 s (README, "More gradient steps per sample"); two more runs were weaker.
#   shoal-train --config ppo_uvms-residual-fast --max-minutes 30 --out runs/uvms-fast
algo: ppo
env: uvms
scenario: uvms-robust-disturbed
residual: true
n_envs: 64
n_timesteps: 4000000     # an upper bound: the runs of the README stop at --max-minutes 30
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
  batch_size: 128        # 32 minibatches x 10 epochs per update (the margin config: 1024, 4 x 10)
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
  freq: 100000
  episodes: 8            # one batched environment per episode, the same seeds at every evaluation
  seed: 1000000
checkpoint_freq: 100000
keep_checkpoints: true
