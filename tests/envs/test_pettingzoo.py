"""PettingZoo env ``union_boundary_v0``: API conformance, rewards, bad input, seeding."""

from __future__ import annotations

import pickle
import warnings

import numpy as np
import pytest
from pettingzoo import AECEnv
from pettingzoo.test import api_test, parallel_api_test, parallel_seed_test
from pettingzoo.utils.conversions import parallel_to_aec

from shoal.envs import union_boundary_v0
from shoal.envs.physics.state import VehicleState
from shoal.envs.tasks.scenarios import get_scenario

CONFIGS = {
    "default": {},
    "dense": {"reward": "dense"},
    "team_reward": {"team_reward": True},
    "residual": {"residual": True},
    "pipeline-inspection": {"scenario": "pipeline-inspection"},
}
SHORT = {"duration": 2.0}


def make(**kwargs):
    return union_boundary_v0.parallel_env(**{**SHORT, **kwargs})


def random_actions(env, rng, scale=1.0):
    return {a: (scale * rng.uniform(-1, 1, 6)).astype(np.float32) for a in env.agents}


@pytest.fixture(params=list(CONFIGS), ids=list(CONFIGS))
def config(request):
    return {**SHORT, **CONFIGS[request.param]}


def test_parallel_api(config):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        parallel_api_test(union_boundary_v0.parallel_env(**config), num_cycles=60)


def test_parallel_seed(config):
    parallel_seed_test(lambda: union_boundary_v0.parallel_env(**config), num_cycles=50)


def test_aec_api(config):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        api_test(parallel_to_aec(union_boundary_v0.parallel_env(**config)), num_cycles=50)
        api_test(union_boundary_v0.env(**config), num_cycles=50)


def test_metadata_and_spaces():
    env = make()
    assert env.metadata["name"] == "union_boundary_v0"
    assert env.metadata["is_parallelizable"] is True
    assert set(env.metadata["render_modes"]) == {"human", "rgb_array"}
    raw = union_boundary_v0.raw_env(duration=1.0)  # an AECEnv without wrappers, as PettingZoo's own raw_env
    assert isinstance(raw, AECEnv) and isinstance(raw.unwrapped, union_boundary_v0.UnionBoundaryEnv)
    api_test(raw, num_cycles=5)
    assert env.possible_agents == ["auv_0", "auv_1", "auv_2", "auv_3"]
    space = env.observation_space("auv_0")
    assert space is env.observation_space("auv_0")
    assert space.dtype == np.float32 and space.shape == (env.core.obs_dim,)
    # 3 + L(2) + 3 + 1 + 6 + 3 + 3 + 12 + 1
    assert env.core.obs_dim == 34
    assert make(residual=True).core.obs_dim == 40
    act = env.action_space("auv_1")
    assert act.dtype == np.float32 and np.all(act.low == -1) and np.all(act.high == 1)
    obs, _ = env.reset(seed=0)
    state = env.state()
    assert state.shape == env.state_space.shape == (4 * 34,)
    assert env.state_space.contains(state)
    assert np.array_equal(state, np.concatenate([obs[a] for a in env.possible_agents]))
    with pytest.raises(ValueError, match="auv_7"):
        env.observation_space("auv_7")


def test_observation_fields():
    env = make(residual=True)
    obs, _ = env.reset(seed=1)
    core, world = env.core, env.world
    s = core.obs_slices
    ref = world.reference().position[0, 0]
    for i, agent in enumerate(env.possible_agents):
        o = obs[agent]
        want = world.state.position[0, i] - (ref + np.array(world.scenario.slots[i]))
        np.testing.assert_allclose(o[s["slot_offset"]], want, rtol=1e-6, atol=1e-6)
        direction = o[s["descent_dir"]]
        assert np.isclose(np.linalg.norm(direction), 1.0, atol=1e-5) or not direction.any()
        assert o[s["time_fraction"]][0] == 0.0
        np.testing.assert_allclose(o[s["target_velocity"]], world.scenario.reference_velocity, atol=1e-7)
        np.testing.assert_allclose(
            o[s["controller_force"]], core.controller_force[0, i] / core.tau_max, rtol=1e-5, atol=1e-6
        )
    obs, *_ = env.step({a: np.zeros(6, np.float32) for a in env.agents})
    assert obs["auv_0"][s["time_fraction"]][0] == pytest.approx(1 / core.horizon)


def test_single_neighbour_padding():
    # pipeline-inspection has 3 vehicles: 2 neighbours; one vehicle: all zero.
    from shoal.envs.gym_envs import RegionTrackingGymEnv

    env = RegionTrackingGymEnv(duration=1.0)
    obs, _ = env.reset(seed=0)
    assert not obs[env.core.obs_slices["neighbours"]].any()


@pytest.mark.parametrize("name", list(CONFIGS))
def test_reward_terms_add_up(name):
    env = make(**CONFIGS[name])
    rng = np.random.default_rng(0)
    env.reset(seed=3)
    while env.agents:
        _, rewards, _, _, infos = env.step(random_actions(env, rng, 1.3))
        for agent, r in rewards.items():
            terms = infos[agent]["reward_terms"]
            assert sum(terms.values()) == pytest.approx(r, abs=1e-12)
        if CONFIGS[name].get("team_reward"):
            assert len(set(rewards.values())) == 1


def test_shaped_reward_is_potential_difference():
    env = make(gamma=0.9)
    env.reset(seed=0)
    zero = {a: np.zeros(6, np.float32) for a in env.agents}
    _, _, _, _, prev = env.step(zero)
    for _ in range(5):
        _, _, _, _, infos = env.step(zero)
        for a in env.possible_agents:
            phi, phi_prev = -np.log1p(infos[a]["union_potential"]), -np.log1p(prev[a]["union_potential"])
            assert infos[a]["reward_terms"]["shaping"] == pytest.approx(0.9 * phi - phi_prev, abs=1e-12)
            assert infos[a]["reward_terms"]["effort"] == 0.0
        prev = infos


def test_dense_reward_and_bonus():
    env = make(reward="dense")
    env.reset(seed=0)
    _, _rewards, _, _, infos = env.step({a: np.full(6, 0.5, np.float32) for a in env.agents})
    for a in env.agents:
        t = infos[a]["reward_terms"]
        assert t["potential"] == pytest.approx(-np.log1p(infos[a]["union_potential"]))
        assert t["effort"] == pytest.approx(-0.01 * 0.25)
        assert t["on_boundary"] == (0.1 if infos[a]["union_potential"] <= 1e-3 else 0.0)


def test_collision_penalty_and_termination():
    sc = get_scenario("ismail2012")
    close = ((1.35, 2.0, -3.0), (1.35, 2.3, -3.0), *sc.initial_positions[2:])
    env = make(initial_positions=close)
    env.reset(seed=0)
    zero = {a: np.zeros(6, np.float32) for a in env.agents}
    _, _rewards, terms, _, infos = env.step(zero)
    assert infos["auv_0"]["collisions"] == 1 and infos["auv_1"]["collisions"] == 1
    assert infos["auv_0"]["reward_terms"]["collision"] == -1.0
    assert infos["auv_2"]["reward_terms"]["collision"] == 0.0
    assert not any(terms.values()) and env.agents
    env = make(initial_positions=close, terminate_on_collision=True)
    env.reset(seed=0)
    _, _, terms, truncs, infos = env.step(zero)
    assert all(terms.values()) and not any(truncs.values()) and not env.agents
    assert infos["auv_3"]["termination_reason"] == "collision"


def test_out_of_bounds_termination():
    env = make(max_offset=1.0)  # vehicle 1 starts 1.39 m from its slot
    env.reset(seed=0)
    _, _, terms, truncs, infos = env.step({a: np.zeros(6, np.float32) for a in env.agents})
    assert all(terms.values()) and not any(truncs.values())
    assert infos["auv_0"]["termination_reason"] == "out_of_bounds"


def test_non_finite_state_terminates_cleanly():
    env = make()
    env.reset(seed=0)
    data = env.world.state.data.copy()
    data[0, 2, 0] = np.nan
    env.world.state = VehicleState(data)
    obs, rewards, terms, _, infos = env.step({a: np.zeros(6, np.float32) for a in env.agents})
    assert all(terms.values())
    assert infos["auv_0"]["termination_reason"] == "non_finite_state"
    for a in env.possible_agents:
        assert env.observation_space(a).contains(obs[a])
        assert np.isfinite(rewards[a])


def test_truncation_at_horizon_and_max_cycles():
    env = make()  # 2 s at 0.05 s: 40 steps
    env.reset(seed=0)
    n = 0
    while env.agents:
        _, _, terms, truncs, _ = env.step({a: np.zeros(6, np.float32) for a in env.agents})
        n += 1
    assert n == 40 and all(truncs.values()) and not any(terms.values())
    env = make(max_cycles=7)
    env.reset(seed=0)
    n = 0
    while env.agents:
        env.step({a: np.zeros(6, np.float32) for a in env.agents})
        n += 1
    assert n == 7


def test_bad_inputs():
    env = make()
    env.reset(seed=0)
    good = {a: np.zeros(6, np.float32) for a in env.agents}
    with pytest.raises(ValueError, match="auv_1"):
        env.step({**good, "auv_1": np.array([0, np.nan, 0, 0, 0, 0])})
    with pytest.raises(ValueError, match="auv_2"):
        env.step({**good, "auv_2": np.array([0, 0, np.inf, 0, 0, 0])})
    with pytest.raises(ValueError, match="auv_0"):
        env.step({**good, "auv_0": np.zeros(5)})
    with pytest.raises(ValueError, match="auv_3"):
        env.step({a: v for a, v in good.items() if a != "auv_3"})
    with pytest.raises(ValueError, match="auv_9"):
        env.step({**good, "auv_9": np.zeros(6)})
    with pytest.raises(ValueError, match="auv_0"):
        env.step({**good, "auv_0": "forward"})
    with pytest.raises(ValueError):
        env.step([np.zeros(6)] * 4)
    # nothing was stepped by the rejected calls
    assert env.world.steps[0] == 0


def test_out_of_range_actions_are_clipped_and_counted():
    env1, env2 = make(), make()
    env1.reset(seed=0)
    env2.reset(seed=0)
    big = np.array([2.0, 0.0, -3.0, 0.5, 1.0, -1.0], np.float32)
    a1 = {a: big for a in env1.agents}
    a2 = {a: np.clip(big, -1, 1) for a in env2.agents}
    o1, r1, *_, i1 = env1.step(a1)
    o2, r2, *_, i2 = env2.step(a2)
    assert i1["auv_0"]["clipped_actions"] == 2 and i2["auv_0"]["clipped_actions"] == 0
    for a in env1.possible_agents:
        assert np.array_equal(o1[a], o2[a]) and r1[a] == r2[a]


def test_step_after_end_and_before_reset():
    env = make(max_cycles=2)
    with pytest.raises(RuntimeError):
        env.step({a: np.zeros(6) for a in env.possible_agents})
    env.reset(seed=0)
    for _ in range(2):
        env.step({a: np.zeros(6) for a in env.agents})
    assert env.agents == []
    with pytest.raises(RuntimeError, match="ended"):
        env.step({a: np.zeros(6) for a in env.possible_agents})
    env.reset()
    env.step({a: np.zeros(6) for a in env.agents})  # a new episode runs


@pytest.mark.parametrize(
    "kwargs",
    [{"bogus": 1}, {"reward": "sparse"}, {"render_mode": "ascii"}, {"scenario": "nope"}, {"duration": -1.0},
     {"max_cycles": 0}, {"residual": True, "residual_controller": "magic"}],
)  # fmt: skip
def test_bad_constructor_arguments(kwargs):
    with pytest.raises(ValueError):
        union_boundary_v0.parallel_env(**kwargs)


def test_scenario_overrides_apply():
    env = make(model_mismatch=0.2, current="sinusoid")
    assert env.scenario.model_mismatch == 0.2 and env.scenario.current == "sinusoid"
    assert env.scenario.max_steps == 40


def test_pickling_round_trip():
    env = make(scenario="ismail2012-disturbed", residual=True)
    rng = np.random.default_rng(0)
    env.reset(seed=5)
    for _ in range(5):
        env.step(random_actions(env, rng))
    clone = pickle.loads(pickle.dumps(env))
    for _ in range(10):
        act = random_actions(env, rng)
        o1, r1, *_ = env.step(act)
        o2, r2, *_ = clone.step(act)
        for a in env.possible_agents:
            assert np.array_equal(o1[a], o2[a]) and r1[a] == r2[a]


def run_episode(env, seed, steps=30):
    rng = np.random.default_rng(seed)
    obs, _ = env.reset(seed=seed)
    traj = [np.stack([obs[a] for a in env.possible_agents])]
    for _ in range(steps):
        if not env.agents:
            break
        obs, _rew, *_ = env.step(random_actions(env, rng))
        traj.append(np.stack([obs[a] for a in env.possible_agents]))
    return np.stack(traj)


def test_determinism_and_seed_sensitivity():
    kw = {"scenario": "ismail2012-disturbed"}
    a = run_episode(make(**kw), 11)
    b = run_episode(make(**kw), 11)
    c = run_episode(make(**kw), 12)
    assert np.array_equal(a, b)
    assert not np.array_equal(a[0], c[0])  # initial-position noise differs
    env = make(**kw)
    run_episode(env, 11)
    assert np.array_equal(run_episode(env, 11), a)  # reseeding restarts the stream


def test_unseeded_reset_continues_stream():
    env = make(scenario="ismail2012-disturbed")
    o1, _ = env.reset(seed=4)
    o2, _ = env.reset()
    assert not np.array_equal(o1["auv_0"], o2["auv_0"])
