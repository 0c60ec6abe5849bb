"""Reference velocity and filtered error shared by the passivity-based laws ([A 19]-[A 23]).

For a potential ``P(eta, t)`` with gradient ``Delta_xi`` (6) and Hessian ``H`` (6 x 6), the
reference velocity in the body frame is [A 19]::

    nu_r = J^-1(eta) (eta_d_dot - sigma(alpha Delta_xi))

with ``J = blockdiag(R, T_zyx)`` ([A 1]) and ``sigma`` a smooth *radial* bound applied
separately to the translational and rotational parts,
``sigma(x) = x / sqrt(1 + |x|^2 / v_max^2)`` (``v_max = inf``: identity, the paper's law).
Because ``Delta_xi^T sigma(alpha Delta_xi) >= 0``, the bound keeps the Lyapunov
decrease of [A 29]. Its time derivative [A 23] is analytic::

    nu_r_dot = d/dt(J^-1) u + J^-1 u_dot,   u = eta_d_dot - sigma(alpha Delta_xi),
    u_dot = eta_d_ddot - Dsigma alpha (H (J nu - eta_d_dot) + d/dt|_eta Delta_xi)

using ``d/dt R^T = -S(omega) R^T`` and the analytic ``d/dt T_zyx^-1``.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from shoal.envs.physics.rotations import (
    cross,
    euler_rate_matrix,
    euler_rate_matrix_inverse,
    euler_rate_matrix_inverse_dot,
)
from shoal.envs.physics.state import VehicleState

Array = NDArray[np.float64]


class ReferenceVelocity(NamedTuple):
    """``nu_r``, ``nu_r_dot`` (``(..., 6)``, body frame) and ``J^T Delta_xi`` (``(..., 6)``)."""

    nu_r: Array
    nu_r_dot: Array
    jt_grad: Array


def _bound(x: Array, x_dot: Array, v_max: float) -> tuple[Array, Array]:
    """Radial bound ``sigma(x)`` of ``(..., 3)`` vectors and its time derivative."""
    if not np.isfinite(v_max):
        return x, x_dot
    c = 1.0 / np.sqrt(1.0 + np.sum(x * x, axis=-1, keepdims=True) / v_max**2)
    xdx = np.sum(x * x_dot, axis=-1, keepdims=True)
    return c * x, c * x_dot - c**3 * x * xdx / v_max**2


def _matvec(m: Array, v: Array) -> Array:
    return (m @ v[..., None])[..., 0]


def reference_velocity(
    state: VehicleState,
    grad: Array,
    hessian: Array,
    eta_d_dot: Array,
    eta_d_ddot: Array,
    alpha: float,
    v_max: float = np.inf,
    grad_t: Array | None = None,
) -> ReferenceVelocity:
    """``nu_r`` and ``nu_r_dot`` of [A 19], [A 23] for the batched ``state``.

    ``grad (..., 6)`` and ``hessian (..., 6, 6)`` are the potential's derivatives with
    respect to ``eta``; ``eta_d_dot, eta_d_ddot`` broadcast to ``(..., 6)``; ``grad_t``
    ``(..., 6)`` is the explicit time derivative of ``Delta_xi`` of a time-varying (scaled)
    potential, added to ``H (eta_dot - eta_d_dot)`` in [A 23].
    """
    rot = state.rotation
    euler = state.euler
    nu = state.velocity
    t_mat = euler_rate_matrix(euler)
    t_inv = euler_rate_matrix_inverse(euler)
    eta_dot = np.concatenate((_matvec(rot, nu[..., :3]), _matvec(t_mat, nu[..., 3:])), axis=-1)
    eta_d_dot = np.broadcast_to(eta_d_dot, eta_dot.shape)
    grad_dot = _matvec(hessian, eta_dot - eta_d_dot)
    if grad_t is not None:
        grad_dot = grad_dot + grad_t
    w1, w1_dot = _bound(alpha * grad[..., :3], alpha * grad_dot[..., :3], v_max)
    w2, w2_dot = _bound(alpha * grad[..., 3:], alpha * grad_dot[..., 3:], v_max)
    u1 = eta_d_dot[..., :3] - w1
    u2 = eta_d_dot[..., 3:] - w2
    u1_dot = np.broadcast_to(eta_d_ddot, eta_dot.shape)[..., :3] - w1_dot
    u2_dot = np.broadcast_to(eta_d_ddot, eta_dot.shape)[..., 3:] - w2_dot
    rt_u1 = _matvec(np.swapaxes(rot, -1, -2), u1)
    nu_r = np.concatenate((rt_u1, _matvec(t_inv, u2)), axis=-1)
    omega = nu[..., 3:]
    t_inv_dot = euler_rate_matrix_inverse_dot(euler, eta_dot[..., 3:])
    nu_r_dot = np.concatenate(
        (
            -cross(omega, rt_u1) + _matvec(np.swapaxes(rot, -1, -2), u1_dot),
            _matvec(t_inv_dot, u2) + _matvec(t_inv, u2_dot),
        ),
        axis=-1,
    )
    jt_grad = np.concatenate(
        (
            _matvec(np.swapaxes(rot, -1, -2), grad[..., :3]),
            _matvec(np.swapaxes(t_mat, -1, -2), grad[..., 3:]),
        ),
        axis=-1,
    )
    return ReferenceVelocity(nu_r, nu_r_dot, jt_grad)
