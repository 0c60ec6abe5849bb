"""Safety filter, obstacles, slot assignment and acoustic links in the world and the RL
fronts: validation, observations, infos, API conformance, seeding."""

from __future__ import annotations

import itertools

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pettingzoo.test import parallel_api_test

from shoal.baselines.metrics import safety_metrics
from shoal.envs import union_boundary_v0
from shoal.envs.tasks.scenarios import get_scenario
from shoal.envs.vec_env import UnionBoundaryVecEnv
from shoal.envs.world import MultiAUVWorld

LINKS = {"link_rate": 1.0, "link_latency": 1.0, "link_drop": 0.2}
PILE = '[{"shape": "cylinder", "radius": 0.1, "center": [1.45, -0.5, 0.0]}]'


@pytest.mark.parametrize(
    ("override", "match"),
    [
        ({"safety_margin": -0.1}, "safety_margin"),
        ({"safety_filter": "qp"}, "safety_filter"),
        ({"cbf_solver": "cvxpy"}, "cbf_solver"),
        ({"cbf_k1": 0.0}, "cbf_k1"),
        ({"slot_assignment": "greedy"}, "slot_assignment"),
        ({"link_drop": 1.0}, "link_drop"),
        ({"link_rate": -1.0}, "link_rate"),
        ({"link_latency": float("nan")}, "link_latency"),
        ({"obstacles": '[{"shape": "sphere", "radius": 0.3, "center": [1.45, 0.0, 0.5]}]'}, r"obstacles\[0\]: slot 1"),
        ({"obstacles": '[{"shape": "cube", "radius": 0.3, "center": [9, 9, 9]}]'}, "obstacle.shape"),
        ({"obstacles": '[{"shape": "sphere", "radius": -1, "center": [9, 9, 9]}]'}, "obstacle.radius"),
        ({"obstacles": '[{"shape": "sphere", "radius": 0.2, "centre": [9, 9, 9]}]'}, r"obstacles\[0\]"),
        ({"obstacles": '[{"shape": "sphere", "radius": 0.2, "center": [1.35, -1.0, -1.0]}]'}, "starts inside"),
        ({"start_clearance": -0.1}, "start_clearance"),
        ({"start_clearance": float("inf")}, "start_clearance"),
        ({"start_clearance": 1.5}, "start_clearance: vehicles"),
        ({"obstacles": PILE, "start_clearance": 0.2}, r"obstacles\[0\]: vehicle 0 starts inside"),
    ],
)
def test_new_fields_are_validated(override: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        get_scenario("ismail2012", **override)


def test_start_clearance_draws_starts_clear_of_contact_reproducibly() -> None:
    sc = get_scenario("ismail2012-obstacles-disturbed")
    assert sc.start_clearance == 0.1 and sc.initial_position_noise == 0.1
    world = MultiAUVWorld(sc, 40)
    world.reset(list(range(3000, 3040)))
    pos = world.state.position
    gaps = np.linalg.norm(pos[:, :, None] - pos[:, None], axis=-1) + np.eye(4) * 9
    assert gaps.min() >= sc.safety_distance + 0.1
    assert world.obstacle_geometry().distance.min() >= sc.safety_distance / 2 + 0.1
    # without the clearance some of the same draws start within 0.1 m of contact (the pile)
    plain = MultiAUVWorld(sc.with_overrides(start_clearance=None), 40)
    plain.reset(list(range(3000, 3040)))
    assert plain.obstacle_geometry().distance.min() < sc.safety_distance / 2 + 0.1
    # ... and a first draw that is clear is kept: the same start with or without the field
    p0 = plain.state.position
    plain_gaps = (np.linalg.norm(p0[:, :, None] - p0[:, None], axis=-1) + np.eye(4) * 9).min(axis=(1, 2))
    clear = (plain.obstacle_geometry().distance.min(axis=(1, 2)) >= 0.4) & (plain_gaps >= 0.7)
    assert 0 < clear.sum() < 40
    assert np.array_equal(pos[clear], p0[clear]) and not np.array_equal(pos[~clear], p0[~clear])
    again = MultiAUVWorld(sc, 2)
    again.reset([3000, 3001])
    assert np.array_equal(again.state.position, pos[:2])


def test_start_clearance_none_keeps_the_single_draw() -> None:
    sc = get_scenario("ismail2012", initial_position_noise=0.1)
    world = MultiAUVWorld(sc, 1)
    world.reset([5])
    expected = np.asarray(sc.initial_positions) + 0.1 * np.random.default_rng(5).standard_normal((4, 3))
    assert np.array_equal(world.state.position[0], expected)


def test_start_clearance_fails_clearly_when_no_draw_fits(monkeypatch) -> None:
    from shoal.envs import world as world_module

    monkeypatch.setattr(world_module, "MAX_START_DRAWS", 0)
    sc = get_scenario("ismail2012", initial_position_noise=0.1, start_clearance=0.1)
    with pytest.raises(RuntimeError, match=r"no start with start_clearance = 0\.1 m in 0 draws"):
        MultiAUVWorld(sc, 1).reset([0])


def test_optimal_slot_assignment_minimises_the_summed_squared_distance() -> None:
    sc = get_scenario("ismail2012-disturbed", slot_assignment="optimal")
    world = MultiAUVWorld(sc, 1)
    slots = np.asarray(sc.reference_start) + np.asarray(sc.slots)
    for seed in range(5):
        world.reset([seed])
        cost = ((world.state.position[0] - slots) ** 2).sum()
        fixed = MultiAUVWorld(get_scenario("ismail2012-disturbed"), 1)
        fixed.reset([seed])
        starts = fixed.state.position[0]
        best = min(((starts[list(p)] - slots) ** 2).sum() for p in itertools.permutations(range(4)))
        assert cost == pytest.approx(best)
        assert sorted(map(tuple, world.state.position[0])) == sorted(map(tuple, starts))


def test_links_deliver_stale_lossy_packets_reproducibly() -> None:
    sc = get_scenario("ismail2012", **LINKS)
    ages = []
    for _ in range(2):
        world = MultiAUVWorld(sc, 2)
        world.reset([4, 5])
        run = []
        for _ in range(200):
            world.step(np.zeros((2, 4, 6)))
            run.append(world.neighbours().age.copy())
        ages.append(np.array(run))
    assert np.array_equal(ages[0], ages[1])  # seeded per episode
    off = ~np.eye(4, dtype=bool)
    a = ages[0][:, :, off]
    assert a[0].max() == pytest.approx(0.05)  # the initial knowledge, one step old
    assert a[20:].min() >= 1.0 - 1e-9  # 1 s latency: nothing is fresher
    assert a.max() > 2.0  # a lost packet leaves an older value
    perfect = MultiAUVWorld(get_scenario("ismail2012"), 1)
    assert perfect.links is None


def test_links_do_not_change_the_other_random_streams() -> None:
    a = MultiAUVWorld(get_scenario("ismail2012-disturbed"), 1)
    b = MultiAUVWorld(get_scenario("ismail2012-disturbed", **LINKS), 1)
    for w in (a, b):
        w.reset([9])
    assert np.array_equal(a.state.data, b.state.data)
    assert np.array_equal(a.measure().data, b.measure().data)


def test_observation_fields_only_with_obstacles_and_links() -> None:
    plain = union_boundary_v0.parallel_env(residual=True)
    assert "obstacle_offset" not in plain.core.obs_slices and plain.core.obs_dim == 40
    env = union_boundary_v0.parallel_env(scenario="ismail2012-obstacles", residual=True, **LINKS)
    obs, _ = env.reset(seed=0)
    s = env.core.obs_slices
    assert "obstacle_offset" in s and "neighbour_age" in s
    geo = env.world.obstacle_geometry()
    i = np.argmin(geo.distance[0, 0])
    np.testing.assert_allclose(obs["auv_0"][s["obstacle_offset"]], geo.offset[0, 0, i], atol=1e-6)
    assert (obs["auv_0"][s["neighbour_age"]] == 0).all()


def test_filter_in_every_front_and_infos_report_it() -> None:
    kw = {"scenario": "ismail2012-obstacles", "safety_filter": "cbf", "duration": 2.0, **LINKS}
    env = union_boundary_v0.parallel_env(**kw)
    parallel_api_test(env, num_cycles=30)
    env.reset(seed=0)
    _, _, _, _, infos = env.step({a: np.ones(6, np.float32) for a in env.agents})
    assert {"filter_active", "filter_change"} <= set(infos["auv_0"])
    genv = gym.make("shoal/UnionBoundary-v0", **kw)
    check_env(genv.unwrapped, skip_render_check=True)
    genv.reset(seed=0)
    _, _, _, _, info = genv.step(genv.action_space.sample())
    assert info["filter_active"].shape == (4,)
    venv = UnionBoundaryVecEnv(3, **kw, info_level="numeric")
    venv.seed(0)
    venv.reset()
    _, _, _, vinfos = venv.step(np.ones((12, 6)))
    assert "filter_change" in vinfos[0]


def test_safety_metrics() -> None:
    rec = {"obstacle_distance": np.array([0.5, 0.2, 0.25, 0.4]), "filter_active": np.array([[1, 0], [0, 0]]),
           "filter_change": np.array([[3.0, 0.0], [1.0, 0.0]])}  # fmt: skip
    m = safety_metrics(rec, 0.3)
    assert m["obstacle_collision_steps"] == 2 and m["min_obstacle_distance"] == 0.2
    assert m["filter_active_fraction"] == 0.25 and m["filter_change_mean"] == 1.0 and m["filter_change_max"] == 3.0
    assert np.isnan(safety_metrics({}, 0.3)["filter_active_fraction"])
