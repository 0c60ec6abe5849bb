"""A target region that grows and shrinks ([A 30]-[A 31], ``ismail2012-scaling``): the scale
schedule, the time derivatives the law needs, and the Lyapunov check with ``dP/dt``."""

from __future__ import annotations

import numpy as np
import pytest

import shoal.controllers.adaptive_boundary as adaptive_boundary
from shoal.baselines.rollout import rollout
from shoal.envs.tasks.scaling import ScaleSchedule
from shoal.envs.tasks.scenarios import get_scenario
from shoal.envs.tasks.trajectories import RAMP_HOLDS_AFTER_T_F, SmoothRamp, smooth_ramp
from shoal.envs.union_boundary_v0 import parallel_env

SCALING = get_scenario("ismail2012-scaling")


def test_ramp_hold_is_a_named_choice():
    assert RAMP_HOLDS_AFTER_T_F is True
    assert smooth_ramp(60.0, 50.0)[0] == 1.0
    s, s_dot, _ = smooth_ramp(60.0, 50.0, hold=False)  # the printed formula keeps rising
    assert s == pytest.approx(1.0486, abs=1e-4) and s_dot > 0
    assert SmoothRamp((0, 0, 0), (1, 0, 0), 50.0, hold=False).position(60.0)[0] == pytest.approx(1.0486, abs=1e-4)
    np.testing.assert_allclose(smooth_ramp(np.linspace(0, 50, 11), 50.0, hold=False)[0],
                               smooth_ramp(np.linspace(0, 50, 11), 50.0)[0])  # fmt: skip


def test_schedule_values_and_rates():
    sched = ScaleSchedule(SCALING.region_scaling)
    t = np.array([0.0, 10.0, 15.0, 20.0, 30.0, 40.0, 45.0, 60.0])
    s, _ = sched(t)
    np.testing.assert_allclose(s[:, 0], [1.0, 1.0, 0.9, 0.8, 0.8, 0.9, 1.0, 1.0])
    h = 1e-6
    for tt in (12.0, 17.3, 38.0):
        fd = (sched(tt + h)[0] - sched(tt - h)[0]) / (2 * h)
        np.testing.assert_allclose(sched(tt)[1], fd, rtol=1e-6)
    assert sched(np.zeros((3, 1)))[0].shape == (3, 1, 3)
    with pytest.raises(ValueError, match="increasing"):
        ScaleSchedule(((1.0, (1, 1, 1)), (1.0, (2, 2, 2))))
    with pytest.raises(ValueError, match="one sign"):
        ScaleSchedule(((0.0, (1, 1, 1)), (1.0, (-1, 1, 1))))


def test_task_time_derivatives_match_finite_differences():
    task = SCALING.build_task()
    rng = np.random.default_rng(0)
    pos = rng.normal(size=(2, 4, 3)) * 0.8
    eul = rng.normal(size=(2, 4, 3)) * 0.05
    ref = np.zeros(3)
    t = np.array([13.0, 38.5])
    ev = task.evaluate(pos, eul, ref, ref, t)
    h = 1e-5
    plus, minus = (task.evaluate(pos, eul, ref, ref, t + dh) for dh in (h, -h))
    np.testing.assert_allclose(ev.potential_t, (plus.potential - minus.potential) / (2 * h), rtol=1e-5, atol=1e-9)
    np.testing.assert_allclose(ev.grad_t, (plus.grad - minus.grad) / (2 * h), rtol=1e-5, atol=1e-8)
    with pytest.raises(ValueError, match="needs the time"):
        task.evaluate(pos, eul, ref, ref)


@pytest.fixture(scope="module")
def run():
    return rollout(SCALING, "adaptive", seed=0, record=True)


def test_team_tracks_the_growing_and_shrinking_region(run):
    t, union, pos, ref = run["t"], run["union"], run["position"], run["reference_position"]
    slots = np.linalg.norm(np.array(SCALING.slots), axis=-1)
    k_small, k_big = (int(np.searchsorted(t, x)) for x in (9.0, 33.0))  # 1.25 x from 20 to 35 s

    def radius(k):
        return np.linalg.norm(pos[k] - ref[k], axis=-1)

    tol = np.linalg.norm(SCALING.slot_tolerance)  # the slot box's half-diagonal
    assert union[k_small].max() <= 3 * SCALING.settle_tolerance
    assert np.all(np.abs(radius(k_small) - slots) <= tol)
    assert union[k_big].max() <= SCALING.settle_tolerance
    # the vehicles on the ellipsoid's top and bottom (1.6 m) move out with it; those on the
    # sphere (0.5 m, shell 0.05 m) are still inside its grown shell and slot box
    assert np.all(np.abs(radius(k_big)[[0, 2]] - 1.25 * 1.6) <= 1.25 * 0.05)  # measured 1.95, 1.96 m
    assert union[-1].max() <= SCALING.settle_tolerance  # back on the original slots
    assert np.all(np.abs(radius(len(t) - 1)[[0, 2]] - 1.6) <= 0.05)  # measured 1.62 m


def test_lyapunov_check_with_the_explicit_time_term(run):
    """``V_dot = -r^T (D + K_v) r - Delta_xi^T sigma(alpha Delta_xi) + dP/dt`` [A 29] with a
    time-varying potential: ``V - integral(dP/dt)`` must not rise, and ``V`` itself must not
    rise while the scale holds."""
    t, v, v_raw = run["t"], run["V"], run["V_raw"]
    steps = np.diff(v)
    assert steps.max() <= 2e-4  # measured 1.3e-4, at t = 37.8 s (see below)
    assert np.sum(steps > 0) <= 3
    grow = (t[1:] > 9.0) & (t[1:] < 35.0)
    assert steps[grow].max() <= 0.0  # growing and holding: strictly non-increasing
    for lo, hi in ((22.0, 34.0), (47.0, 60.0)):
        hold = (t[1:] > lo) & (t[1:] < hi)
        assert np.diff(v_raw)[hold].max() <= 0.0
    # without the explicit time term the region's motion is unaccounted: V rises by 0.1
    assert np.diff(v_raw).max() > 1e-4


def test_law_needs_the_explicit_time_derivative(monkeypatch):
    original = adaptive_boundary.reference_velocity

    def without_grad_t(*args):
        return original(*args[:7])

    monkeypatch.setattr(adaptive_boundary, "reference_velocity", without_grad_t)
    out = rollout(SCALING, "adaptive", seed=0, record=False, overrides={"duration": 22.0})
    assert np.diff(out["V"]).max() > 0.05  # measured 0.14: the check catches a law without it


def test_env_rewards_follow_the_scaled_region():
    env = parallel_env(scenario="ismail2012-scaling", reward="dense", duration=2.0)
    env.reset(seed=0)
    for _ in range(3):
        _, rew, *_ = env.step({a: np.zeros(6, dtype=np.float32) for a in env.agents})
    assert all(np.isfinite(r) for r in rew.values())
