"""The units of the union-boundary core (observation, rewards, episode end) and a
fixed-seed golden run that pins the core's results bit for bit.

The digest below was produced by the core before it was split into these units
(commit aacb37e); any change of a result, however small, changes it.
"""

from __future__ import annotations

import hashlib

import numpy as np
import pytest

from shoal.controllers import make_controller
from shoal.envs.episode_end import EpisodeEnd
from shoal.envs.observation import ObservationLayout
from shoal.envs.rewards import RewardTerms
from shoal.envs.tasks.scenarios import get_scenario
from shoal.envs.union_boundary_core import UnionBoundaryCore
from shoal.envs.world import MultiAUVWorld

GOLDEN_CONFIGS = [
    ("ismail2012", 1, {}),
    ("ismail2012-disturbed", 3, {"residual": True}),
    ("ismail2012-disturbed", 2, {"residual": True, "reward": "dense", "team_reward": True, "max_cycles": 17}),
    ("ismail2012-noise", 3, {"residual": True, "residual_controller": "pd", "terminate_on_collision": True}),
]


def golden_digest(**core_kwargs) -> str:
    """sha256 of observations, rewards, terms and ends of 40 steps of every config, with
    random (partly out-of-range) actions, automatic and partial resets."""
    h = hashlib.sha256()
    for i, (name, n_envs, kwargs) in enumerate(GOLDEN_CONFIGS):
        core = UnionBoundaryCore(name, n_envs, **kwargs, **core_kwargs)
        rng = np.random.default_rng(100 + i)
        h.update(core.reset([10 * i + b for b in range(n_envs)]).tobytes())
        for k in range(40):
            out = core.step(rng.uniform(-1.2, 1.2, (n_envs, core.n_vehicles, 6)))
            for arr in (out.obs, out.reward, out.terminated, out.truncated, out.union_potential, out.collisions):
                h.update(np.ascontiguousarray(arr).tobytes())
            for key in sorted(out.reward_terms):
                h.update(key.encode() + out.reward_terms[key].tobytes())
            h.update(",".join(out.termination_reason).encode())
            done = np.flatnonzero(out.terminated | out.truncated).tolist()
            if done:
                h.update(core.reset_envs(done).tobytes())
            if k == 20 and n_envs > 1:
                h.update(core.reset_envs([0], [999]).tobytes())
    return h.hexdigest()


GOLDEN = "4f0d9e26d377994b0442f441c274a1830f5a7f8d63b26d0612ad6b17d9915d95"


def test_core_results_are_bit_identical_to_the_unsplit_core() -> None:
    assert golden_digest() == GOLDEN


def test_reward_terms_sum_and_validate() -> None:
    r = RewardTerms("shaped", team=True)
    phi = r.potential(np.array([[0.0, 1.0]]))
    terms = r.terms(phi, np.zeros((1, 2)), np.array([[True, False]]), np.ones((1, 2, 6)), np.array([[0, 2]]))
    np.testing.assert_allclose(terms["shaping"], [[0.99 * -np.log(2) / 2] * 2])
    np.testing.assert_allclose(RewardTerms.total(terms), sum(terms.values()))
    np.testing.assert_allclose(terms["collision"], [[-1.0, -1.0]])
    for bad, match in (({"kind": "sparse"}, "reward"), ({"gamma": 0.0}, "gamma"), ({"p0": -1.0}, "p0"),
                       ({"effort_weight": float("nan")}, "effort_weight")):  # fmt: skip
        with pytest.raises(ValueError, match=match):
            RewardTerms(**bad)


def test_episode_end_reasons_in_priority_order() -> None:
    end = EpisodeEnd(max_offset=1.0, terminate_on_collision=True)
    offset = np.zeros((4, 2, 3))
    offset[1, 0, 0] = 2.0
    offset[0, 0, 0] = 2.0
    collisions = np.array([[1, 0], [1, 0], [1, 0], [0, 0]])
    term, trunc, reasons = end.evaluate(np.array([True, False, False, False]), offset, collisions, np.full(4, 5), 5)
    assert reasons == ["non_finite_state", "out_of_bounds", "collision", ""]
    assert term.tolist() == [True, True, True, False] and trunc.tolist() == [False, False, False, True]
    with pytest.raises(ValueError, match="max_offset"):
        EpisodeEnd(max_offset=0.0)


def test_observation_layout_matches_the_core() -> None:
    core = UnionBoundaryCore("ismail2012", residual=True)
    layout = ObservationLayout(2, 2, True, False, 50.0, 1.6)
    assert layout.dim == core.obs_dim and layout.fields == core.obs_fields
    low, high = layout.bounds()
    assert np.array_equal(low, core.obs_low) and np.array_equal(high, core.obs_high)
    assert ObservationLayout(2, 2, False, True, 50.0, 1.6).fields[-1] == ("obstacle_offset", 3)


def test_controller_restore_envs_keeps_other_environments() -> None:
    sc = get_scenario("ismail2012-mismatch")
    world = MultiAUVWorld(sc, 2)
    world.reset([0, 1])
    ctrl = make_controller("adaptive", sc, world.plant)
    ctrl.reset(world.batch_shape, nominal=world.nominal)
    saved = ctrl.batched_arrays()
    assert "theta_hat" in saved
    ctrl(world.measure(), world.reference(), world.time)
    changed = ctrl.theta_hat.copy()
    ctrl.restore_envs(saved, np.array([True, False]))
    assert np.array_equal(ctrl.theta_hat[0], saved["theta_hat"][0])
    assert np.array_equal(ctrl.theta_hat[1], changed[1])


def test_world_measure_of_some_environments_advances_only_their_generators() -> None:
    world = MultiAUVWorld(get_scenario("ismail2012-noise"), 2)
    world.reset([3, 4])
    part = world.measure([1])
    assert np.array_equal(part.data[0], world.state.data[0])
    whole = MultiAUVWorld(get_scenario("ismail2012-noise"), 2)
    whole.reset([3, 4])
    assert np.array_equal(whole.measure().data[1], part.data[1])
    # environment 0's generator did not move: its next draw is a fresh world's first one
    fresh = MultiAUVWorld(get_scenario("ismail2012-noise"), 2)
    fresh.reset([3, 4])
    assert np.array_equal(world.measure([0]).data[0], fresh.measure().data[0])
