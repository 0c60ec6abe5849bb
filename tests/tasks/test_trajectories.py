"""Reference trajectories: analytic derivatives against finite differences, ramp, shapes."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from shoal.envs.tasks.trajectories import (
    Circle,
    Constant,
    Line,
    Polyline,
    SmoothRamp,
    Trajectory,
    smooth_ramp,
)

SETTINGS = settings(max_examples=40, deadline=None)
DT = 1e-5  # central-difference step (s)

WAYPOINTS = np.array([[0.0, 0.0, 0.0], [3.0, 0.0, 0.0], [3.0, 4.0, 1.0], [0.0, 4.0, 2.0]])
TRAJECTORIES: list[Trajectory] = [
    Constant((1.0, -2.0, 3.0)),
    Line((1.45, 0.0, 0.0), (0.1, 0.05, 0.0)),
    SmoothRamp((2.2, 0.0, -1.6), (-0.22, 0.0, 0.01), 50.0),
    SmoothRamp((0.0, 0.0, 0.0), (1.0, 2.0, -3.0), 7.0),
    Circle((1.0, 2.0, 3.0), 0.8, 0.4, plane_axes=(0, 1), phase=0.3),
    Circle((0.0, 0.0, 0.0), 2.0, -1.5, plane_axes=(2, 0)),
    Polyline(WAYPOINTS, speed=0.5),
    Polyline(WAYPOINTS, speed=1.0, time_factor=2.0),
]


def breakpoints(traj: Trajectory) -> np.ndarray:
    """Times where the jerk jumps (acceleration differences are only first-order there)."""
    if isinstance(traj, SmoothRamp):
        return np.array([0.0, traj.t_f])
    if isinstance(traj, Polyline):
        return np.append(traj.segment_start_times, traj.duration)
    return np.zeros(0)


def away(t: np.ndarray, knots: np.ndarray) -> np.ndarray:
    if knots.size == 0:
        return np.ones(t.shape, dtype=bool)
    return np.min(np.abs(t[..., None] - knots), axis=-1) > 2 * DT


def times() -> st.SearchStrategy[np.ndarray]:
    return hnp.arrays(np.float64, (6,), elements=st.floats(-5.0, 60.0, width=64))


@pytest.mark.parametrize("traj", TRAJECTORIES, ids=lambda tr: type(tr).__name__)
@SETTINGS
@given(t=times())
def test_derivatives_match_finite_differences(traj: Trajectory, t: np.ndarray) -> None:
    p, v, a = traj.sample(t)
    assert p.shape == v.shape == a.shape == (6, 3)
    v_fd = (traj.position(t + DT) - traj.position(t - DT)) / (2 * DT)
    a_fd = (traj.velocity(t + DT) - traj.velocity(t - DT)) / (2 * DT)
    np.testing.assert_allclose(v, v_fd, rtol=1e-6, atol=1e-8)
    ok = away(t, breakpoints(traj))
    np.testing.assert_allclose(a[ok], a_fd[ok], rtol=1e-6, atol=1e-8)
    np.testing.assert_array_equal(traj.position(t), p)
    np.testing.assert_array_equal(traj.velocity(t), v)
    np.testing.assert_array_equal(traj.acceleration(t), a)


def test_smooth_ramp_end_conditions() -> None:
    t_f = 50.0
    s, s_dot, s_ddot = smooth_ramp(np.array([0.0, t_f]), t_f)
    np.testing.assert_array_equal(s, [0.0, 1.0])
    np.testing.assert_allclose(s_dot, [0.0, 0.0], atol=1e-15)
    np.testing.assert_allclose(s_ddot, [0.0, 0.0], atol=1e-15)
    mid = smooth_ramp(t_f / 2, t_f)
    np.testing.assert_allclose(mid, (0.5, 2.0 / t_f, 0.0), atol=1e-15)
    # the printed formula, inside the ramp
    t = np.linspace(0.0, t_f, 11)
    w = 2 * np.pi * t / t_f
    np.testing.assert_allclose(smooth_ramp(t, t_f)[0], (w - np.sin(w)) / (2 * np.pi), atol=1e-15)
    # held outside [0, t_f]
    s, s_dot, s_ddot = smooth_ramp(np.array([-3.0, 80.0]), t_f)
    np.testing.assert_array_equal(s, [0.0, 1.0])
    np.testing.assert_array_equal(s_dot, 0.0)
    np.testing.assert_array_equal(s_ddot, 0.0)


@SETTINGS
@given(t=times(), t_f=st.floats(0.5, 60.0))
def test_smooth_ramp_derivatives_and_monotone(t: np.ndarray, t_f: float) -> None:
    s, s_dot, s_ddot = smooth_ramp(t, t_f)
    assert np.all((s >= 0) & (s <= 1)) and np.all(s_dot >= 0)
    s_fd = (smooth_ramp(t + DT, t_f)[0] - smooth_ramp(t - DT, t_f)[0]) / (2 * DT)
    sd_fd = (smooth_ramp(t + DT, t_f)[1] - smooth_ramp(t - DT, t_f)[1]) / (2 * DT)
    np.testing.assert_allclose(s_dot, s_fd, atol=1e-7)
    ok = away(t, np.array([0.0, t_f]))  # the jerk jumps at both ends
    np.testing.assert_allclose(s_ddot[ok], sd_fd[ok], atol=1e-7)
    order = np.argsort(t)
    assert np.all(np.diff(s[order]) >= -1e-15)


def test_smooth_ramp_trajectory_holds_after_t_f() -> None:
    tr = SmoothRamp((2.2, 0.0, -1.6), (-0.22, 0.0, 0.01), 50.0)
    p, v, a = tr.sample(np.array([0.0, 50.0, 70.0]))
    np.testing.assert_allclose(p[0], (2.2, 0.0, -1.6))
    np.testing.assert_allclose(p[1:], [[1.98, 0.0, -1.59]] * 2)
    np.testing.assert_allclose(v[[0, 2]], 0.0)
    np.testing.assert_allclose(a[[0, 2]], 0.0)


def test_polyline_visits_waypoints_at_rest() -> None:
    tr = Polyline(WAYPOINTS, speed=0.5)
    lengths = np.linalg.norm(np.diff(WAYPOINTS, axis=0), axis=-1)
    np.testing.assert_allclose(tr.duration, lengths.sum() / 0.5)
    t_wp = np.append(tr.segment_start_times, tr.duration)
    np.testing.assert_allclose(t_wp[1:-1], np.cumsum(lengths)[:-1] / 0.5)
    p, v, a = tr.sample(t_wp)
    np.testing.assert_allclose(p, WAYPOINTS, atol=1e-12)
    np.testing.assert_allclose(v, 0.0, atol=1e-12)
    np.testing.assert_allclose(a, 0.0, atol=1e-12)
    # mean speed along each segment is `speed`; the peak (mid-segment) is twice it
    mid = tr.segment_start_times + 0.5 * lengths / 0.5
    np.testing.assert_allclose(np.linalg.norm(tr.velocity(mid), axis=-1), 1.0)
    # stays on the straight segments
    t = np.linspace(0.0, tr.duration, 301)
    p = tr.position(t)
    k = np.clip(np.searchsorted(tr.segment_start_times, t, side="right") - 1, 0, 2)
    seg = WAYPOINTS[k + 1] - WAYPOINTS[k]
    rel = p - WAYPOINTS[k]
    np.testing.assert_allclose(np.cross(rel, seg), 0.0, atol=1e-12)
    # holds before the start and after the end
    np.testing.assert_allclose(tr.position(-1.0), WAYPOINTS[0])
    np.testing.assert_allclose(tr.position(tr.duration + 5.0), WAYPOINTS[-1])
    # time_factor = 2 makes `speed` the peak speed
    slow = Polyline(WAYPOINTS, speed=0.5, time_factor=2.0)
    peak = slow.segment_start_times + 0.5 * 2.0 * lengths / 0.5
    np.testing.assert_allclose(np.linalg.norm(slow.velocity(peak), axis=-1), 0.5)


def test_circle_geometry() -> None:
    tr = Circle((1.0, 2.0, 3.0), 0.8, 0.4, plane_axes=(0, 1), phase=0.3)
    t = np.linspace(0.0, 20.0, 50)
    p, v, a = tr.sample(t)
    np.testing.assert_allclose(np.linalg.norm(p[:, :2] - (1.0, 2.0), axis=-1), 0.8)
    np.testing.assert_allclose(p[:, 2], 3.0)
    np.testing.assert_allclose(np.linalg.norm(v, axis=-1), 0.32)
    np.testing.assert_allclose(np.linalg.norm(a, axis=-1), 0.8 * 0.16)
    start = (1.0 + 0.8 * np.cos(0.3), 2.0 + 0.8 * np.sin(0.3), 3.0)
    np.testing.assert_allclose(tr.position(0.0), start)


@pytest.mark.parametrize("traj", TRAJECTORIES, ids=lambda tr: type(tr).__name__)
def test_time_shapes(traj: Trajectory) -> None:
    assert traj.position(1.5).shape == (3,)
    t = np.linspace(0.0, 30.0, 10).reshape(2, 5)
    p, v, a = traj.sample(t)
    assert p.shape == v.shape == a.shape == (2, 5, 3)
    for i in range(2):
        for j in range(5):
            np.testing.assert_allclose(traj.position(t[i, j]), p[i, j], rtol=1e-14)
            np.testing.assert_allclose(traj.velocity(t[i, j]), v[i, j], rtol=1e-14)
            np.testing.assert_allclose(traj.acceleration(t[i, j]), a[i, j], rtol=1e-14)


@pytest.mark.parametrize(
    ("build", "field"),
    [
        (lambda: Constant((1.0, 2.0)), "Constant.point"),
        (lambda: Constant((1.0, np.nan, 2.0)), "Constant.point"),
        (lambda: Line((0.0, 0.0, 0.0), (1.0, 0.0)), "Line.velocity_vector"),
        (lambda: Line((0.0, 0.0, np.inf), (1.0, 0.0, 0.0)), "Line.start"),
        (lambda: SmoothRamp((0, 0, 0), (1, 0, 0), 0.0), "SmoothRamp.t_f"),
        (lambda: SmoothRamp((0, 0, 0), (1, 0), 1.0), "SmoothRamp.delta"),
        (lambda: Circle((0, 0, 0), 0.0, 1.0), "Circle.radius"),
        (lambda: Circle((0, 0, 0), 1.0, np.nan), "Circle.angular_speed"),
        (lambda: Circle((0, 0, 0), 1.0, 1.0, plane_axes=(1, 1)), "Circle.plane_axes"),
        (lambda: Polyline(WAYPOINTS[:1], 1.0), "Polyline.waypoints"),
        (lambda: Polyline(WAYPOINTS[:, :2], 1.0), "Polyline.waypoints"),
        (lambda: Polyline(WAYPOINTS[[0, 0, 1]], 1.0), "Polyline.waypoints"),
        (lambda: Polyline(WAYPOINTS, 0.0), "Polyline.speed"),
        (lambda: Polyline(WAYPOINTS, 1.0, time_factor=-1.0), "Polyline.time_factor"),
        (lambda: smooth_ramp(1.0, 0.0), "t_f"),
        (lambda: smooth_ramp(1.0, np.nan), "t_f"),
        (lambda: SmoothRamp((0, 0, 0), (1, 0, 0), 1.0, hold="no"), "SmoothRamp.hold"),  # truthy string
        (lambda: SmoothRamp((0, 0, 0), (1, 0, 0), 1.0, hold=np.nan), "SmoothRamp.hold"),
        (lambda: smooth_ramp(1.0, 2.0, hold=0), "smooth_ramp.hold"),
    ],
)
def test_invalid_parameters_raise(build, field: str) -> None:
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        build()
