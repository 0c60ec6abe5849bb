"""Scaling of a potential's region [A 30]-[A 31]: ``d_S = S(t) d`` with
``S = diag(s_x, s_y, s_z)``, constant or a smooth ramp, and the potential of the scaled
offset with its explicit time derivative."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np

from .hinges import PotentialFn, PotentialTriple, ScaleFn
from .region_base import _array, _as_tuple, _positive, check_offset
from .trajectories import _ramp

# --------------------------------------------------------------------------- scaling


@dataclass(frozen=True)
class ConstantScale:
    """Time-invariant scaling ``s`` (3,), every entry non-zero: ``(s, 0)`` for any ``t``."""

    s: tuple[float, float, float]

    def __post_init__(self) -> None:
        s = _array("ConstantScale", "s", self.s, (3,))
        if np.any(s == 0):
            raise ValueError(f"ConstantScale.s must be non-zero (S nonsingular); got {self.s!r}")
        object.__setattr__(self, "s", _as_tuple(s))

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        return np.asarray(self.s), np.zeros(3)


@dataclass(frozen=True)
class SmoothScale:
    """Scaling that moves from ``start`` to ``end`` (3,) over ``t_f`` s [A 30].

    ``s(t) = start + (end - start) * ramp(t)`` with the smooth ramp of
    :func:`~.trajectories.smooth_ramp` (held outside ``[0, t_f]``). ``start`` and ``end``
    must be non-zero with the same sign per axis, so ``S(t)`` stays nonsingular.
    ``s > 1`` shrinks the region along that axis (the region is ``f(S d) <= 0``).
    """

    start: tuple[float, float, float]
    end: tuple[float, float, float]
    t_f: float

    def __post_init__(self) -> None:
        a = _array("SmoothScale", "start", self.start, (3,))
        b = _array("SmoothScale", "end", self.end, (3,))
        if np.any(a * b <= 0):
            raise ValueError(
                "SmoothScale.start and SmoothScale.end must be non-zero with the same sign "
                f"on every axis; got start={self.start!r}, end={self.end!r}"
            )
        object.__setattr__(self, "start", _as_tuple(a))
        object.__setattr__(self, "end", _as_tuple(b))
        object.__setattr__(self, "t_f", _positive("SmoothScale", "t_f", self.t_f))

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        r, r_dot, _ = _ramp(np.asarray(t, dtype=float), self.t_f)
        a, b = np.asarray(self.start), np.asarray(self.end)
        return a + (b - a) * r[..., None], (b - a) * r_dot[..., None]


@dataclass(frozen=True)
class ScaleSchedule:
    """Scaling through a sequence of knots ``((t_0, s_0), (t_1, s_1), ...)`` [A 30]: holds
    ``s_0`` until ``t_0``, moves from ``s_k`` to ``s_{k+1}`` over ``[t_k, t_{k+1}]`` with the
    smooth rest-to-rest ramp of :func:`~.trajectories.smooth_ramp` (``s_dot = 0`` at every
    knot, so the reference velocity stays continuous), and holds the last value.

    ``s(t) = s_0 + sum_k (s_{k+1} - s_k) ramp((t - t_k), t_{k+1} - t_k)``. Times strictly
    increasing (s); every ``s_k`` (3,) non-zero with one sign per axis over all knots
    (``S(t)`` nonsingular). ``s < 1`` enlarges the region along that axis, ``s > 1`` shrinks it.
    ``t`` may be an array of per-environment times (``(B, 1)``): ``s`` is then ``(B, 1, 3)``.
    """

    knots: tuple[tuple[float, tuple[float, float, float]], ...]

    def __post_init__(self) -> None:
        try:
            times = [float(t) for t, _ in self.knots]
        except (TypeError, ValueError) as exc:
            raise ValueError(f"ScaleSchedule.knots: expected ((t, (s_x, s_y, s_z)), ...); got {self.knots!r}") from exc
        if len(times) < 2 or not np.all(np.isfinite(times)) or np.any(np.diff(times) <= 0):
            raise ValueError(f"ScaleSchedule.knots: need >= 2 knots at strictly increasing finite times; got {times}")
        values = np.stack([_array("ScaleSchedule", f"knots[{k}].s", s, (3,)) for k, (_, s) in enumerate(self.knots)])
        if np.any(values * values[:1] <= 0):
            raise ValueError(f"ScaleSchedule.knots: every s must be non-zero with one sign per axis; got {values}")
        object.__setattr__(self, "knots", tuple((t, _as_tuple(v)) for t, v in zip(times, values, strict=True)))

    def __call__(self, t) -> tuple[np.ndarray, np.ndarray]:
        t = np.asarray(t, dtype=float)
        times = np.array([k[0] for k in self.knots])
        values = np.array([k[1] for k in self.knots])
        r, r_dot, _ = _ramp(t[..., None] - times[:-1], np.diff(times))  # (..., K - 1)
        steps = np.diff(values, axis=0)  # (K - 1, 3)
        return values[0] + r @ steps, r_dot @ steps


class ScaledEvaluation(NamedTuple):
    """Scaled potential and its partial time derivatives at fixed ``d``."""

    P: np.ndarray
    grad: np.ndarray
    hess: np.ndarray
    P_t: np.ndarray
    grad_t: np.ndarray


@dataclass(frozen=True)
class ScaledPotential:
    """Potential of a scaled offset ``d_S = S(t) d``, ``S = diag(s(t))`` [A 30]-[A 31].

    ``base`` maps an offset ``(..., 3)`` (or ``(..., N, 3)``) to ``(P, grad, hess)``
    (e.g. ``UnionPotential(...).potential``); ``scale(t) -> (s, s_dot)`` gives the
    diagonal of ``S`` (3,) and its time derivative (1/s), nonsingular (every ``s_k``
    non-zero; the caller's responsibility, :class:`SmoothScale` guarantees it). With
    ``(P0, g0, H0) = base(S d)``:

    * ``P = P0``, ``grad = S^T g0`` [A 31], ``hess = S^T H0 S``;
    * at fixed ``d``: ``dP/dt = g0 . (S_dot d)`` and
      ``d/dt grad = S_dot^T g0 + S^T H0 S_dot d``, the explicit term that
      ``Delta_xi_dot`` [A 23] needs on top of ``hess (eta1_dot - eta_d1_dot)``.

    ``t`` is one time (s) for the whole batch.
    """

    base: PotentialFn
    scale: ScaleFn

    def __post_init__(self) -> None:
        if not callable(self.base):
            raise ValueError(f"ScaledPotential.base must be callable; got {self.base!r}")
        if not callable(self.scale):
            raise ValueError(f"ScaledPotential.scale must be callable; got {self.scale!r}")

    def evaluate(self, d: np.ndarray, t: float) -> ScaledEvaluation:
        """All of ``P, grad, hess, P_t, grad_t`` from one ``base`` call."""
        d = check_offset(d)
        s, s_dot = (np.asarray(x, dtype=float) for x in self.scale(t))
        if s.shape[-1:] != (3,) or s_dot.shape[-1:] != (3,):
            raise ValueError(
                f"ScaledPotential.scale(t) must return (s, s_dot) of shape (3,); got {s.shape} and {s_dot.shape}"
            )
        p0, g0, h0 = self.base(s * d)
        rate = s_dot * d
        grad = s * g0
        hess = s[..., :, None] * h0 * s[..., None, :]
        p_t = np.sum(g0 * rate, axis=-1)
        grad_t = s_dot * g0 + s * np.einsum("...ij,...j->...i", h0, rate)
        return ScaledEvaluation(p0, grad, hess, p_t, grad_t)

    def potential(self, d: np.ndarray, t: float) -> PotentialTriple:
        """``(P, grad, hess)`` with respect to ``d`` at time ``t``."""
        e = self.evaluate(d, t)
        return e.P, e.grad, e.hess

    def time_derivatives(self, d: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
        """``(dP/dt, d grad/dt)`` at fixed ``d``."""
        e = self.evaluate(d, t)
        return e.P_t, e.grad_t


def scaled(base: Any, scale: ScaleFn) -> ScaledPotential:
    """Wrap ``base`` (a callable, or an object with a ``potential(d)`` method) in a
    :class:`ScaledPotential` with ``scale(t) -> (s, s_dot)``."""
    fn = base.potential if hasattr(base, "potential") else base
    return ScaledPotential(fn, scale)
