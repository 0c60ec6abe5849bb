# Residual PPO on the vehicle-manipulator (issue 12), session 9: the shipped config
# (ppo_uvms-residual.yaml) plus a slope inside the vehicle's sphere (vehicle_margin, margin_weight:
# the flat inside bonus lets a policy hover at the edge) and every checkpoint kept, for selection
# after the run by the acceptance metric (README, "A slope inside the sphere"; shipped as
# uvms-residual-margin-ppo from the snapshot step-2105344 of this config resumed to 2.6 M steps).
#   shoal-train --config ppo_uvms-residual-margin --out runs/uvms-margin
# Only what differs from the base config is written here (mappings merge, other values replace).
base: ppo_uvms-residual
n_timesteps: 2000000     # 100 000 simulated seconds; the session-9 run: 2.0 M steps in 69 min
env_kwargs:
  vehicle_margin: 0.05   # m (region-function units): 0 penalty at least this deep inside the sphere
  margin_weight: 10.0    # per metre of that depth missing: -0.5 per step at the boundary and outside
keep_checkpoints: true
