"""Reference trajectories ``eta_d1(t)`` with analytic first and second derivatives.

Every trajectory maps time ``t`` (s; a float or an array of any shape ``(...)``) to
position ``(..., 3)`` (m), velocity ``(..., 3)`` (m/s) and acceleration ``(..., 3)``
(m/s^2) in the inertial NED frame. The controllers need ``eta_d_dot`` and
``eta_d_ddot`` [A 19], [A 23] and ``p_d_dot`` [B 21]-[B 22], so no derivative is taken
numerically.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from .region_base import _array, _as_tuple, _axes_pair, _flag, _positive, _real

__all__ = [
    "RAMP_HOLDS_AFTER_T_F",
    "Circle",
    "Constant",
    "Line",
    "Polyline",
    "SmoothRamp",
    "Trajectory",
    "smooth_ramp",
]

_TWO_PI = 2.0 * np.pi


#: **Choice** (``MATH.md`` section 6): the printed ramp ``s(t) = (2 pi t / t_f -
#: sin(2 pi t / t_f)) / (2 pi)`` keeps rising after ``t_f`` (``s(60) = 1.05`` for
#: ``t_f = 50``); shoal holds ``s = 1`` from ``t_f`` on (a rest-to-rest move), which is what
#: the papers' "move to the end point" describes. ``hold=False`` gives the printed formula.
RAMP_HOLDS_AFTER_T_F = True


def _ramp(
    t: np.ndarray, t_f: np.ndarray | float, hold: bool = RAMP_HOLDS_AFTER_T_F
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unvalidated :func:`smooth_ramp` (``t_f`` may be an array broadcasting with ``t``)."""
    t = np.asarray(t, dtype=float)
    if not hold:  # the printed formula for t >= 0 (still 0 before the start)
        w = _TWO_PI * np.maximum(t, 0.0) / t_f
        started = t > 0.0
        return ((w - np.sin(w)) / _TWO_PI, np.where(started, (1.0 - np.cos(w)) / t_f, 0.0),
                np.where(started, _TWO_PI * np.sin(w) / (np.asarray(t_f) ** 2), 0.0))  # fmt: skip
    tau = np.clip(t / t_f, 0.0, 1.0)
    active = (t > 0.0) & (t < t_f)
    w = _TWO_PI * tau
    s = np.where(tau >= 1.0, 1.0, (w - np.sin(w)) / _TWO_PI)  # exactly 1 from t_f on
    s_dot = np.where(active, (1.0 - np.cos(w)) / t_f, 0.0)
    s_ddot = np.where(active, _TWO_PI * np.sin(w) / (np.asarray(t_f) ** 2), 0.0)
    return s, s_dot, s_ddot


def smooth_ramp(t: Any, t_f: Any, hold: bool = RAMP_HOLDS_AFTER_T_F) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Smooth 0 -> 1 ramp of the UVMS scenarios (``MATH.md`` section 6, [B section 7]).

    ``s(t) = (2 pi t / t_f - sin(2 pi t / t_f)) / (2 pi)`` for ``0 <= t <= t_f``, with
    ``s(0) = 0``, ``s(t_f) = 1`` and ``s_dot = s_ddot = 0`` at both ends (so a reference
    built on it has continuous velocity and acceleration). Before 0 the ramp holds at 0.
    After ``t_f`` it holds at 1 (``hold=True``, the default :data:`RAMP_HOLDS_AFTER_T_F`,
    a documented choice) or follows the printed formula (``hold=False``: ``s(1.2 t_f) =
    1.0486``, still rising with mean slope ``1 / t_f``).

    Args:
        t: time (s), float or array ``(...)``.
        t_f: ramp duration (s), > 0; a float or an array broadcasting with ``t``.
        hold: hold ``s = 1`` after ``t_f`` (default) or continue the printed formula.

    Returns:
        ``(s, s_dot, s_ddot)``: dimensionless, 1/s, 1/s^2, each of the broadcast shape.
    """
    t_f_arr = np.asarray(t_f, dtype=float)
    if not np.all(np.isfinite(t_f_arr) & (t_f_arr > 0.0)):
        raise ValueError(f"smooth_ramp: t_f must be finite and > 0; got {t_f!r}")
    return _ramp(np.asarray(t, dtype=float), t_f_arr, _flag("smooth_ramp", "hold", hold))


def _time(t: Any) -> np.ndarray:
    return np.asarray(t, dtype=float)


class Trajectory(ABC):
    """A reference point moving in the NED frame; see the module docstring for units."""

    @abstractmethod
    def position(self, t: Any) -> np.ndarray:
        """Position ``(..., 3)`` (m) at time ``t`` ``(...)`` (s)."""

    @abstractmethod
    def velocity(self, t: Any) -> np.ndarray:
        """Velocity ``(..., 3)`` (m/s)."""

    @abstractmethod
    def acceleration(self, t: Any) -> np.ndarray:
        """Acceleration ``(..., 3)`` (m/s^2)."""

    def sample(self, t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(position, velocity, acceleration)`` at ``t``."""
        return self.position(t), self.velocity(t), self.acceleration(t)


@dataclass(frozen=True)
class Constant(Trajectory):
    """A fixed point ``point`` (m)."""

    point: tuple[float, float, float]

    def __post_init__(self) -> None:
        object.__setattr__(self, "point", _as_tuple(_array("Constant", "point", self.point, (3,))))

    def position(self, t: Any) -> np.ndarray:
        return np.broadcast_to(np.asarray(self.point), (*_time(t).shape, 3)).copy()

    def velocity(self, t: Any) -> np.ndarray:
        return np.zeros((*_time(t).shape, 3))

    def acceleration(self, t: Any) -> np.ndarray:
        return np.zeros((*_time(t).shape, 3))


@dataclass(frozen=True)
class Line(Trajectory):
    """Straight line at constant velocity: ``p(t) = start + velocity_vector * t``.

    ``start`` (m) is the position at ``t = 0``; ``velocity_vector`` (m/s), named so
    to leave ``velocity(t)`` to the method; valid for all ``t``.
    """

    start: tuple[float, float, float]
    velocity_vector: tuple[float, float, float]

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", _as_tuple(_array("Line", "start", self.start, (3,))))
        v = _array("Line", "velocity_vector", self.velocity_vector, (3,))
        object.__setattr__(self, "velocity_vector", _as_tuple(v))

    @cached_property
    def _start(self) -> np.ndarray:
        return np.asarray(self.start)

    @cached_property
    def _velocity(self) -> np.ndarray:
        return np.asarray(self.velocity_vector)

    def position(self, t: Any) -> np.ndarray:
        return self._start + self._velocity * _time(t)[..., None]

    def velocity(self, t: Any) -> np.ndarray:
        return np.zeros((*_time(t).shape, 3)) + self._velocity

    def acceleration(self, t: Any) -> np.ndarray:
        return np.zeros((*_time(t).shape, 3))


@dataclass(frozen=True)
class SmoothRamp(Trajectory):
    """Rest-to-rest move ``p(t) = start + delta * s(t)`` with :func:`smooth_ramp`.

    ``start`` (m), displacement ``delta`` (m), duration ``t_f`` (s, > 0). Holds
    ``start`` for ``t < 0`` and ``start + delta`` for ``t > t_f`` (zero velocity and
    acceleration; ``hold=False``: the printed formula continues, see :func:`smooth_ramp`).
    E.g. the moving sphere centre of UVMS simulation 2:
    ``SmoothRamp((2.2, 0, -1.6), (-0.22, 0, 0.01), 50)``.
    """

    start: tuple[float, float, float]
    delta: tuple[float, float, float]
    t_f: float
    hold: bool = RAMP_HOLDS_AFTER_T_F

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "start", _as_tuple(_array("SmoothRamp", "start", self.start, (3,)))
        )
        object.__setattr__(
            self, "delta", _as_tuple(_array("SmoothRamp", "delta", self.delta, (3,)))
        )
        object.__setattr__(self, "t_f", _positive("SmoothRamp", "t_f", self.t_f))
        object.__setattr__(self, "hold", _flag("SmoothRamp", "hold", self.hold))

    def sample(self, t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s, s_dot, s_ddot = _ramp(_time(t), self.t_f, self.hold)
        delta = np.asarray(self.delta)
        return (
            np.asarray(self.start) + delta * s[..., None],
            delta * s_dot[..., None],
            delta * s_ddot[..., None],
        )

    def position(self, t: Any) -> np.ndarray:
        return self.sample(t)[0]

    def velocity(self, t: Any) -> np.ndarray:
        return self.sample(t)[1]

    def acceleration(self, t: Any) -> np.ndarray:
        return self.sample(t)[2]


@dataclass(frozen=True)
class Circle(Trajectory):
    """Uniform circular motion in the plane of two coordinate axes.

    With ``(i, j) = plane_axes`` (default ``(0, 1)``, the horizontal x-y plane in NED)
    and ``phi = angular_speed * t + phase``: ``p_i = c_i + r cos(phi)``,
    ``p_j = c_j + r sin(phi)``, the third coordinate stays at ``center``.
    ``center`` (m), ``radius`` (m, > 0), ``angular_speed`` (rad/s, any sign; positive
    turns from axis ``i`` towards axis ``j``), ``phase`` (rad) at ``t = 0``.
    """

    center: tuple[float, float, float]
    radius: float
    angular_speed: float
    plane_axes: tuple[int, int] = (0, 1)
    phase: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", _as_tuple(_array("Circle", "center", self.center, (3,))))
        object.__setattr__(self, "radius", _positive("Circle", "radius", self.radius))
        object.__setattr__(
            self, "angular_speed", _real("Circle", "angular_speed", self.angular_speed)
        )
        object.__setattr__(self, "plane_axes", _axes_pair("Circle", "plane_axes", self.plane_axes))
        object.__setattr__(self, "phase", _real("Circle", "phase", self.phase))

    def _unit(self, t: Any) -> tuple[np.ndarray, np.ndarray]:
        """``(cos(phi), sin(phi))`` embedded as vectors ``(..., 3)`` in the plane."""
        phi = self.angular_speed * _time(t) + self.phase
        i, j = self.plane_axes
        c = np.zeros((*phi.shape, 3))
        s = np.zeros((*phi.shape, 3))
        c[..., i], c[..., j] = np.cos(phi), np.sin(phi)
        s[..., i], s[..., j] = -np.sin(phi), np.cos(phi)
        return c, s

    def position(self, t: Any) -> np.ndarray:
        return np.asarray(self.center) + self.radius * self._unit(t)[0]

    def velocity(self, t: Any) -> np.ndarray:
        return self.radius * self.angular_speed * self._unit(t)[1]

    def acceleration(self, t: Any) -> np.ndarray:
        return -self.radius * self.angular_speed**2 * self._unit(t)[0]


@dataclass(frozen=True)
class Polyline(Trajectory):
    """Route through ``waypoints`` ``(K, 3)`` (m), ``K >= 2``, stopping at each waypoint.

    Choice (documented): each segment ``k`` is a rest-to-rest :func:`smooth_ramp` move
    of duration ``T_k = time_factor * L_k / speed`` (``L_k`` the segment length, m;
    ``speed`` in m/s). Velocity is zero at every waypoint, so the path's corners need
    no rounding and velocity and acceleration are continuous everywhere. With the
    default ``time_factor = 1`` the *mean* speed on every segment is ``speed`` (the
    route takes ``total_length / speed``) and the peak speed, at mid-segment, is
    ``2 * speed``; ``time_factor = 2`` makes ``speed`` the peak instead. Holds the
    first waypoint for ``t < 0`` and the last after :attr:`duration`.
    Consecutive waypoints must differ.
    """

    waypoints: tuple[tuple[float, float, float], ...]
    speed: float
    time_factor: float = 1.0

    def __post_init__(self) -> None:
        w = _array("Polyline", "waypoints", self.waypoints, (None, 3))
        if w.shape[0] < 2:
            raise ValueError(f"Polyline.waypoints needs at least 2 points; got {w.shape[0]}")
        if np.any(np.linalg.norm(np.diff(w, axis=0), axis=-1) < 1e-12):
            raise ValueError("Polyline.waypoints: consecutive waypoints must differ")
        object.__setattr__(self, "waypoints", _as_tuple(w))
        object.__setattr__(self, "speed", _positive("Polyline", "speed", self.speed))
        object.__setattr__(
            self, "time_factor", _positive("Polyline", "time_factor", self.time_factor)
        )

    @cached_property
    def _tables(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        w = np.asarray(self.waypoints)
        seg = np.diff(w, axis=0)
        durations = self.time_factor * np.linalg.norm(seg, axis=-1) / self.speed
        t0 = np.concatenate([[0.0], np.cumsum(durations)[:-1]])
        return w[:-1], seg, durations, t0

    @property
    def duration(self) -> float:
        """Time (s) to reach the last waypoint."""
        _, _, durations, _ = self._tables
        return float(np.sum(durations))

    @property
    def segment_start_times(self) -> np.ndarray:
        """Time (s) at which each segment starts, ``(K-1,)``."""
        return self._tables[3].copy()

    def sample(self, t: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        origin, seg, durations, t0 = self._tables
        t = _time(t)
        k = np.clip(np.searchsorted(t0, t, side="right") - 1, 0, len(t0) - 1)
        s, s_dot, s_ddot = _ramp(t - t0[k], durations[k])
        return (
            origin[k] + seg[k] * s[..., None],
            seg[k] * s_dot[..., None],
            seg[k] * s_ddot[..., None],
        )

    def position(self, t: Any) -> np.ndarray:
        return self.sample(t)[0]

    def velocity(self, t: Any) -> np.ndarray:
        return self.sample(t)[1]

    def acceleration(self, t: Any) -> np.ndarray:
        return self.sample(t)[2]
