# Residual PPO on the vehicle-manipulator (issue 12), session 11: the margin config
# (ppo_uvms-residual-margin.yaml) with 8 x the gradient steps per sample (batch_size 128 instead
# of 1024: 320 minibatch updates per 4096-step rollout instead of 40) and evaluations every
# 100,000 steps. One run, seed 0: 758,528 steps in 30 min, 17 of 20 held-out episodes (12 of 20 fresh) at >= 0.9
# of the last 30 s (README, "More gradient steps per sample"); two more runs were weaker.
#   shoal-train --config ppo_uvms-residual-fast --max-minutes 30 --out runs/uvms-fast
# Only what differs from the base config is written here (mappings merge, other values replace).
base: ppo_uvms-residual-margin
n_timesteps: 4000000     # an upper bound: the runs of the README stop at --max-minutes 30
hyperparams:
  batch_size: 128        # 32 minibatches x 10 epochs per update (the margin config: 1024, 4 x 10)
eval:
  freq: 100000
