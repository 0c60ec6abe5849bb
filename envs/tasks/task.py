"""The multi-AUV union-of-boundaries task: potential, gradient ``Delta_xi`` and Hessian.

Combines the positional union potential ``P_T`` ([A 16]-[A 18], with per-vehicle edge
slots) and the attitude tolerance region ([A section 4]) into one potential on the
full pose ``eta = [eta1; eta2]``::

    P(eta, t) = psi(P_T(eta1 - eta_d1(t))) + P_att(wrap(eta2 - eta_d2(t)))
    psi(P) = P_0 log(1 + P / P_0)          (psi(P) = P when P_0 = inf, the paper's form)

**Choice:** ``psi`` (scale ``potential_scale = P_0``) is a monotone normalisation with
``psi(0) = 0`` and ``psi' > 0``: it keeps the zero set of ``P_T`` (the union of
boundaries) and every step of the Lyapunov argument of [A 27]-[A 29] (which holds for
any potential whose gradient the law uses), but bounds the growth of the
multiplicative union far from the target, where ``P_T`` is a product of squared
distances and its gradient grows like distance cubed (``MATH.md`` section 7).

**Choice:** the attitude region is *intersected* additively with the positional union
(a vehicle must satisfy its boundary and its attitude band); the paper states the
attitude tolerance but not how it enters ``P_T``. ``Delta_xi = dP/d eta`` (6) and its
Hessian (6 x 6, block diagonal) are what the controller of [A 19]-[A 25] and the
reward shaping use.

With a ``scale`` (``S(t)`` of [A 30]-[A 31], e.g. :class:`~.scaling.ScaleSchedule`) the
union is evaluated at the scaled offset, ``P_T(S(t) (eta1 - eta_d1))``: the boundaries and
the slots grow (``s < 1``) or shrink (``s > 1``) about the moving reference. The task is
then time-varying and the evaluation also returns the explicit time derivatives
``potential_t = dP/dt`` and ``grad_t = d Delta_xi/dt`` at fixed ``eta``: the law's
``nu_r_dot`` [A 23] needs ``grad_t``, and the Lyapunov derivative gains ``+ dP/dt``
(``V_dot = -r^T (D + K_v) r - Delta_xi^T sigma(alpha Delta_xi) + dP/dt``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from .potentials import AttitudeRegion, UnionPotential, wrap_angle
from .scaling import ScaledPotential

Array = NDArray[np.float64]


class TaskEvaluation(NamedTuple):
    """Per vehicle: ``potential (..., N)`` (``P = psi(P_T) + P_att``), ``union (..., N)`` (raw ``P_T``),
    ``attitude (..., N)`` (``P_att``), ``grad (..., N, 6)`` (``Delta_xi``) and
    ``hessian (..., N, 6, 6)``; for a scaled (time-varying) task also ``potential_t (..., N)``
    and ``grad_t (..., N, 6)``, the explicit time derivatives at fixed pose (else ``None``)."""

    potential: Array
    union: Array
    attitude: Array
    grad: Array
    hessian: Array
    potential_t: Array | None = None
    grad_t: Array | None = None


@dataclass(frozen=True)
class UnionBoundaryTask:
    """Positional union of boundaries with slots, plus an attitude tolerance region."""

    union: UnionPotential
    attitude: AttitudeRegion | None = None
    potential_scale: float = float("inf")
    #: ``scale(t) -> (s, s_dot)``: the diagonal of ``S(t)`` [A 30] (``None``: no scaling).
    scale: Any = None

    def __post_init__(self) -> None:
        if not self.potential_scale > 0:
            raise ValueError(
                f"UnionBoundaryTask.potential_scale: must be > 0, got {self.potential_scale}"
            )

    @property
    def n_vehicles(self) -> int:
        return 0 if self.union.slots is None else self.union.slots.n_vehicles

    def evaluate(
        self, position: Array, euler: Array, ref_position: Array, ref_euler: Array, t: Any = None
    ) -> TaskEvaluation:
        """Evaluate at vehicle poses ``position, euler (..., N, 3)`` for the reference pose
        ``ref_position, ref_euler`` broadcastable to ``(..., 1, 3)`` (m, rad, NED); ``t`` (s,
        broadcastable to ``(..., 1)``) is needed when the task is scaled."""
        d1 = position - ref_position
        p_t_dot = g_t = None
        if self.scale is None:
            p_t, g1, h1 = self.union.potential(d1)
        else:
            scaled = ScaledPotential(self.union.potential, self.scale).evaluate(d1, self._time(t))
            p_t, g1, h1, p_t_dot, g_t = scaled
        shape = p_t.shape
        grad = np.zeros((*shape, 6))
        hess = np.zeros((*shape, 6, 6))
        p0 = self.potential_scale
        if np.isfinite(p0):
            # psi(P) = P0 log(1 + P/P0): psi' = 1/(1 + P/P0), psi'' = -psi'^2 / P0.
            d_psi = 1.0 / (1.0 + p_t / p0)
            p_pos = p0 * np.log1p(p_t / p0)
            outer = g1[..., :, None] * g1[..., None, :]
            h1 = d_psi[..., None, None] * h1 - (d_psi**2 / p0)[..., None, None] * outer
            if g_t is not None:
                g_t = d_psi[..., None] * g_t - (d_psi**2 / p0 * p_t_dot)[..., None] * g1
                p_t_dot = d_psi * p_t_dot
            g1 = d_psi[..., None] * g1
        else:
            p_pos = p_t
        grad[..., :3] = g1
        hess[..., :3, :3] = h1
        if self.attitude is not None:
            d2 = wrap_angle(euler - ref_euler)
            p_a, g2, h2 = self.attitude.potential(d2)
            grad[..., 3:] = g2
            hess[..., 3:, 3:] = h2
        else:
            p_a = np.zeros(shape)
        grad_t = None
        if g_t is not None:
            grad_t = np.zeros((*shape, 6))
            grad_t[..., :3] = g_t
        return TaskEvaluation(p_pos + p_a, p_t, p_a, grad, hess, p_t_dot, grad_t)

    def _time(self, t: Any) -> Array:
        if t is None:
            raise ValueError("UnionBoundaryTask.evaluate: a scaled task needs the time t")
        t = np.asarray(t, dtype=float)
        return t[..., None] if t.ndim >= 1 else t  # per-environment times (B,) -> (B, 1)

    def union_terms(self, d: Array, t: Any = None) -> tuple[Array, Array, None, Array]:
        """``(P_T, dP_T/d d, None, factors P_l)`` of the union at offsets ``d (..., N, 3)``,
        scaled by ``S(t)`` when the task is (first order only: rewards, observations)."""
        if self.scale is None:
            return self.union.evaluate(d, hessian=False)
        s = np.asarray(self.scale(self._time(t))[0], dtype=float)
        p_t, g0, _, per = self.union.evaluate(s * d, hessian=False)
        return p_t, s * g0, None, per

    def on_boundary(self, position: Array, ref_position: Array, t: Any = None) -> Array:
        """Boolean ``(..., N)``: ``P_T == 0`` exactly (inside one shell and the own slot)."""
        return self.union_terms(position - ref_position, t)[0] == 0.0


class PoseReference(NamedTuple):
    """The common reference pose ``eta_d(t)`` and its first two time derivatives.

    ``position, velocity, acceleration`` (m, m/s, m/s^2, NED) and ``euler, euler_rate,
    euler_acceleration`` (rad, rad/s, rad/s^2), each broadcastable to the vehicles'
    ``(..., N, 3)`` (for one shared target: shape ``(3,)``).
    """

    position: Array
    velocity: Array
    acceleration: Array
    euler: Array
    euler_rate: Array
    euler_acceleration: Array

    @classmethod
    def from_trajectory(cls, trajectory, t: float) -> PoseReference:
        """Sample a translational trajectory at ``t``; the attitude reference is level and
        north-facing (zero Euler angles), as in [A section 4]."""
        zero = np.zeros(3)
        return cls(
            np.asarray(trajectory.position(t), dtype=float),
            np.asarray(trajectory.velocity(t), dtype=float),
            np.asarray(trajectory.acceleration(t), dtype=float),
            zero,
            zero,
            zero,
        )

    @property
    def pose_rate(self) -> Array:
        """``eta_d_dot = [velocity; euler_rate]`` ``(..., 6)``."""
        v, w = np.broadcast_arrays(self.velocity, self.euler_rate)
        return np.concatenate((v, w), axis=-1)

    @property
    def pose_acceleration(self) -> Array:
        """``eta_d_ddot`` ``(..., 6)``."""
        a, w = np.broadcast_arrays(self.acceleration, self.euler_acceleration)
        return np.concatenate((a, w), axis=-1)
