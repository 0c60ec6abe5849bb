"""The units of the union-boundary core (observation, rewards, episode end) and a
fixed-seed golden run that pins the core's results bit for bit.

The golden run below pins the core's results to those of the core before it was split into
these units (commit aacb37e): discrete values exactly, floats to 1e-9.
"""

from __future__ import annotations

from pathlib import Path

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


def golden_record(**core_kwargs) -> dict[str, np.ndarray]:
    """Observations, rewards, terms, ends and reset observations of 40 steps of every config, with
    random (partly out-of-range) actions, automatic and partial resets; one array per config and kind."""
    rec: dict[str, list] = {}

    def put(key: str, arr) -> None:
        rec.setdefault(key, []).append(np.array(arr))

    for i, (name, n_envs, kwargs) in enumerate(GOLDEN_CONFIGS):
        core = UnionBoundaryCore(name, n_envs, **kwargs, **core_kwargs)
        rng = np.random.default_rng(100 + i)
        put(f"{i}/reset", core.reset([10 * i + b for b in range(n_envs)]))
        for k in range(40):
            out = core.step(rng.uniform(-1.2, 1.2, (n_envs, core.n_vehicles, 6)))
            for field in ("obs", "reward", "terminated", "truncated", "union_potential", "collisions"):
                put(f"{i}/{field}", getattr(out, field))
            for key in sorted(out.reward_terms):
                put(f"{i}/term/{key}", out.reward_terms[key])
            put(f"{i}/reason", np.array(out.termination_reason, dtype=str))
            done = np.flatnonzero(out.terminated | out.truncated).tolist()
            if done:
                put(f"{i}/reset_envs", core.reset_envs(done))
            if k == 20 and n_envs > 1:
                put(f"{i}/reset_envs_seeded", core.reset_envs([0], [999]))
    return {key: np.concatenate([np.atleast_1d(a).ravel() for a in arrs]) for key, arrs in rec.items()}


#: Written by ``python tests/envs/test_core_units.py`` (session 10) from code whose sha256 digest of the
#: same run equalled the one the unsplit core of commit aacb37e produced (4f0d9e26...), on the machine
#: that had made it. Arrays instead of a digest: the last bits of numpy's and numba's SIMD paths depend on
#: the CPU (the digest changed on a machine without AVX-512 with no line of the core changed).
GOLDEN = Path(__file__).parent / "data" / "core_golden.npz"


def test_core_results_are_bit_identical_to_the_unsplit_core() -> None:
    """Same keys, shapes and discrete values; floats within 1e-9 (a CPU's rounding, not a change)."""
    now, ref = golden_record(), np.load(GOLDEN)
    assert sorted(now) == sorted(ref.files)
    for key, arr in now.items():
        assert arr.shape == ref[key].shape, key
        if arr.dtype.kind == "f":
            np.testing.assert_allclose(arr, ref[key], rtol=1e-9, atol=1e-9, err_msg=key)
        else:
            assert np.array_equal(arr, ref[key]), key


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


if __name__ == "__main__":
    GOLDEN.parent.mkdir(exist_ok=True)
    np.savez_compressed(GOLDEN, **golden_record())


def test_world_measure_scales_each_state_component_by_its_noise_std() -> None:
    import copy

    from shoal.envs.world import SENSOR_NOISE_STD

    world = MultiAUVWorld(get_scenario("ismail2012-disturbed"), 3)
    world.reset([5, 6, 7])
    rngs = [copy.deepcopy(r) for r in world.rngs]
    measured = world.measure().data
    s = world.scenario.sensor_noise
    for b in range(3):
        noise = rngs[b].standard_normal((world.n_vehicles, 13))
        want = world.state.data[b].copy()
        for name, cols in (("position", slice(0, 3)), ("attitude", slice(3, 7)), ("linear", slice(7, 10)),
                           ("angular", slice(10, 13))):  # fmt: skip
            want[:, cols] += s * SENSOR_NOISE_STD[name] * noise[:, cols]
        want[:, 3:7] /= np.linalg.norm(want[:, 3:7], axis=-1, keepdims=True)
        np.testing.assert_array_equal(measured[b], want)
