# Residual PPO on the vehicle-manipulator (issue 12), session 17: the linear config
# (ppo_uvms-residual-linear.yaml: an affine policy, log_std_init -1.0) trained on the cheaper plant and
# with a learning rate that decays to 0 over the run. This is the config of the shipped
# `uvms-residual-ppo` (README, "Every held-out episode in 30 minutes"):
#   shoal-train --config ppo_uvms-residual-linear-euler --out runs/uvms-linear-euler   # 800 k steps, about 30 min
# - integrator semi-implicit-euler: one model evaluation per 0.5 ms period instead of RK4's four,
#   1.5 x the env steps per second (README, "A cheaper plant for training"); the policy is evaluated
#   on RK4, as every row of the README (shoal-eval builds its env core on the evaluated scenario);
# - learning_rate lin_3e-4: 3e-4 at the start (the base configs' constant) falling linearly to 0 at
#   n_timesteps, so that the policy settles at the end of the budget instead of drifting (the linear
#   config's seed 0 peaked at 602 k steps and collapsed by 822 k at a constant 3e-4);
# - n_timesteps 800000: what 30 minutes give on this 2-core machine at about 440 env steps/s, so the
#   decay ends with the budget; the run ends by steps, not by the clock (a slower machine takes longer).
# seed 2 is the shipped run; seed 3, the same recipe, is its reproduction (README).
# Only what differs from the base config is written here (mappings merge, other values replace).
base: ppo_uvms-residual-linear
n_timesteps: 800000
seed: 2
env_kwargs:
  scenario_options:
    integrator: semi-implicit-euler
hyperparams:
  learning_rate: lin_3e-4
