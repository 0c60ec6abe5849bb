"""Gymnasium envs: registration, both env checkers (warnings as errors), overrides."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from stable_baselines3.common.env_checker import check_env as sb3_check_env

import shoal.envs
from shoal.envs import registration
from shoal.envs.gym_envs import RegionTrackingGymEnv, UnionBoundaryGymEnv, single_vehicle_scenario
from shoal.envs.tasks.scenarios import get_scenario

IDS = list(shoal.envs.ENV_IDS)
UVMS_ENV_IDS = list(registration.UVMS_ENV_IDS)
#: Every registered id, multi-AUV and UVMS: one conformance test over all of them.
ALL_IDS = [*IDS, *UVMS_ENV_IDS]
#: Short episodes for the checkers (a UVMS env step is 100 control periods of the full model).
CHECK_KWARGS = {**{i: {"duration": 2.0} for i in IDS}, **{i: {"duration": 0.5} for i in UVMS_ENV_IDS}}


def test_all_ids_registered():
    assert set(IDS) == {
        "shoal/UnionBoundary-v0",
        "shoal/UnionBoundaryResidual-v0",
        "shoal/RegionTracking-v0",
        "shoal/RegionTrackingResidual-v0",
    }
    for env_id in IDS:
        assert gym.spec(env_id).max_episode_steps == get_scenario("ismail2012").max_steps == 1200
    assert shoal.envs.register_envs() == [*IDS, *UVMS_ENV_IDS]  # idempotent, UVMS ids included


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_gymnasium_env_checker(env_id):
    env = gym.make(env_id, render_mode="rgb_array", **CHECK_KWARGS[env_id])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
    env.close()


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_passive_checker_with_rgb_array(env_id):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env = gym.make(env_id, render_mode="rgb_array", **CHECK_KWARGS[env_id])  # passive checker on
        obs, _ = env.reset(seed=0)
        assert env.observation_space.contains(obs)
        obs, reward, *_, info = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs)
        assert sum(info["reward_terms"].values()) == pytest.approx(reward, abs=1e-12)
        frame = env.render()
    assert frame.ndim == 3 and frame.shape[-1] == 3 and frame.dtype == np.uint8
    env.close()


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_sb3_env_checker(env_id):
    env = gym.make(env_id, **CHECK_KWARGS[env_id])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sb3_check_env(env.unwrapped, warn=True)
    env.close()


def test_make_with_overrides():
    env = gym.make("shoal/UnionBoundary-v0", scenario="ismail2012", duration=3.0, model_mismatch=0.2)
    core = env.unwrapped.core
    assert core.scenario.duration == 3.0 and core.scenario.model_mismatch == 0.2
    assert env.observation_space.shape == (4 * core.obs_dim,)
    assert env.action_space.shape == (24,)
    env = gym.make("shoal/UnionBoundaryResidual-v0", scenario="pipeline-inspection", reward="dense")
    assert env.unwrapped.core.residual and env.unwrapped.core.reward_kind == "dense"
    assert env.unwrapped.core.n_vehicles == 3
    with pytest.raises(ValueError):
        gym.make("shoal/UnionBoundary-v0", not_a_field=1)


def test_region_tracking_is_vehicle_3_alone():
    base = get_scenario("ismail2012")
    env = gym.make("shoal/RegionTracking-v0", duration=1.0)
    sc = env.unwrapped.core.scenario
    assert sc.n_vehicles == 1
    assert sc.slots == (base.slots[3],) and sc.initial_positions == (base.initial_positions[3],)
    assert sc.boundaries == base.boundaries
    assert env.observation_space.shape == (34,) and env.action_space.shape == (6,)
    assert single_vehicle_scenario("ismail2012", 0).slots == (base.slots[0],)
    with pytest.raises(ValueError):
        single_vehicle_scenario("ismail2012", 4)


def test_episode_truncates_and_terms_add_up():
    env = UnionBoundaryGymEnv(duration=1.0, team_reward=False)
    obs, _ = env.reset(seed=0)
    rng = np.random.default_rng(0)
    n, done = 0, False
    while not done:
        obs, reward, terminated, truncated, info = env.step(rng.uniform(-1, 1, 24).astype(np.float32))
        assert sum(info["reward_terms"].values()) == pytest.approx(reward, abs=1e-12)
        assert env.observation_space.contains(obs)
        done = terminated or truncated
        n += 1
    assert n == 20 and truncated and not terminated


def test_centralised_matches_parallel_env():
    from shoal.envs import union_boundary_v0

    genv = UnionBoundaryGymEnv(duration=1.0, residual=True)
    penv = union_boundary_v0.parallel_env(duration=1.0, residual=True)
    g_obs, _ = genv.reset(seed=7)
    p_obs, _ = penv.reset(seed=7)
    rng = np.random.default_rng(1)
    for _ in range(10):
        assert np.array_equal(g_obs, np.concatenate([p_obs[a] for a in penv.possible_agents]))
        act = rng.uniform(-1, 1, 24).astype(np.float32)
        g_obs, g_rew, *_ = genv.step(act)
        p_obs, p_rew, *_ = penv.step({a: act[6 * i : 6 * i + 6] for i, a in enumerate(penv.possible_agents)})
        assert g_rew == pytest.approx(np.mean(list(p_rew.values())), abs=1e-12)


def test_gym_bad_inputs():
    env = RegionTrackingGymEnv(duration=1.0)
    with pytest.raises(RuntimeError):
        env.step(np.zeros(6))
    env.reset(seed=0)
    with pytest.raises(ValueError, match=r"non-finite values at indices \[0\]"):
        env.step(np.array([np.nan, 0, 0, 0, 0, 0]))
    with pytest.raises(ValueError):
        env.step(np.zeros(7))
    _, _, _, _, info = env.step(np.array([3.0, 0, 0, 0, 0, -2.0]))
    assert info["clipped_actions"] == 2
