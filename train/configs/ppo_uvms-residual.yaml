# Residual PPO on the vehicle-manipulator (issue 12): the policy learns a correction on top of the
# printed adaptive-robust law [B 49]-[B 56] under the current, nominal model, force limits and
# sensor noise drawn per episode by uvms-robust-disturbed (shoal.envs.tasks.uvms_randomization).
#   shoal-train --env uvms --residual --out runs/uvms-residual
# Any key can be overridden from the command line: --set hyperparams.learning_rate=1e-4
# Training seeds: env b of the batch is seeded seed + b (0 .. n_envs - 1, auto-resets continue
# each generator); the evaluation callback uses eval.seed .. eval.seed + episodes - 1.
algo: ppo
env: uvms
scenario: uvms-robust-disturbed
residual: true
n_envs: 64
n_timesteps: 2000000     # 100 000 simulated seconds (env steps of 0.05 s); the shipped run: 1.47 M in 60 min
seed: 0
env_kwargs:
  residual_scale: [40.0, 40.0, 40.0, 5.0, 5.0, 5.0, 2.0, 2.0, 2.0]   # N, N m per unit action
  reward_scale: 0.0      # the squared-hinge potentials give almost no signal near the boundary
  outside_weight: 1.0    # per metre outside the vehicle's / end-effector's intersection
  inside_bonus: 1.0      # per step, half per body inside its intersection: ending early costs reward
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
