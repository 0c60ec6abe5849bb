"""Gymnasium UVMS environment (shoal.envs.uvms_env)."""

from __future__ import annotations

import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from shoal.envs.uvms_env import UVMSSubRegionEnv

FAST = {"env_dt": 0.005}  # 10 substeps of 0.5 ms per env step, to keep the test short


@pytest.mark.filterwarnings("ignore:.*Box observation space.*")
@pytest.mark.parametrize("mode", ["residual", "force"])
def test_check_env(mode):
    env = UVMSSubRegionEnv("uvms-sim1", action_mode=mode, duration=0.05, scenario_options=FAST)
    check_env(env, skip_render_check=True)


def test_zero_residual_is_the_analytic_law():
    env = UVMSSubRegionEnv("uvms-sim1", duration=0.1, scenario_options=FAST)
    obs, _ = env.reset(seed=0)
    assert obs.shape == env.observation_space.shape == (23,)
    total = 0.0
    for _ in range(20):
        obs, r, term, trunc, _ = env.step(np.zeros(9, dtype=np.float32))
        total += r
        assert not term
    assert trunc
    assert np.all(np.isfinite(obs))
    assert total <= 0.0


def test_bad_action_mode():
    with pytest.raises(ValueError, match="action_mode"):
        UVMSSubRegionEnv(action_mode="torque")


@pytest.mark.filterwarnings("ignore:.*Box observation space.*")
@pytest.mark.parametrize("env_id", ["shoal/UVMSSubRegion-v0", "shoal/UVMSSubRegionResidual-v0"])
def test_registered_ids_pass_gymnasium_and_sb3_checkers(env_id):
    import gymnasium as gym
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    import shoal.envs  # noqa: F401 - registers the ids

    env = gym.make(env_id, duration=0.05, scenario_options=FAST)
    check_env(env.unwrapped, skip_render_check=True)
    sb3_check_env(env.unwrapped, warn=True)
    obs, _ = env.reset(seed=1)
    assert env.observation_space.contains(obs)
