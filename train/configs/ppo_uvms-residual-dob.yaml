# Residual PPO on the vehicle-manipulator (issue 12), session 15: the fast config
# (ppo_uvms-residual-fast.yaml) with the disturbance observer in the observation
# (disturbance_observer_time: the low-passed force that the controller's nominal model does not
# explain, shoal.envs.uvms_obs_features.DisturbanceObserver): what the current does to the vehicle,
# estimated from the measured velocities and the applied force, which the printed law never uses.
#   shoal-train --config ppo_uvms-residual-dob --max-minutes 30 --out runs/uvms-dob
# Only what differs from the base config is written here (mappings merge, other values replace).
base: ppo_uvms-residual-fast
env_kwargs:
  disturbance_observer_time: 1.0   # s, the observer's low-pass time constant
