# Residual PPO on the vehicle-manipulator (issue 12), session 16: the fast config
# (ppo_uvms-residual-fast.yaml) with a linear policy: the residual's mean is an affine function of
# the normalised observation (no hidden layer; the value function keeps its 64 x 64 MLP). What the
# printed law lacks under current is stiffness in surge and sway (README, "A linear residual"): a
# body-frame PD term on the vehicle offset holds every episode, and that is an affine map of the
# observation, so the policy class is cut to what the correction needs (216 weights instead of 6,500),
# and the exploration noise is wider (log_std_init -1.0: 0.37, 15 N in surge, instead of -1.5).
# Session 16: 499,904 steps in 30 min, 13 (seed 0) and 19 (seed 1) of 20 held-out episodes (README, "A linear residual").
#   shoal-train --config ppo_uvms-residual-linear --max-minutes 30 --out runs/uvms-linear
# Only what differs from the base config is written here (mappings merge, other values replace).
base: ppo_uvms-residual-fast
hyperparams:
  policy_kwargs:
    net_arch:
      pi: []
      vf: [64, 64]
    log_std_init: -1.0   # the fast config's -1.5 with this policy: 0 of 20 after 30 min (README)
