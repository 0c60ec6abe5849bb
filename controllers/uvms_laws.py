"""The equations of the UVMS sub-region laws [B 11]-[B 56], one named function each.

Used by :class:`shoal.controllers.uvms.UVMSSubRegionController` (signs and conventions in
that module's docstring). Batched over leading axes; frames: ``R`` vehicle -> NED, body-frame
velocities, end-effector quantities in the vehicle x-z plane. Units: SI.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from shoal.envs.physics.rotations import quat_conjugate, quat_multiply

Array = NDArray[np.float64]

__all__ = [
    "adaptive_update",
    "attitude_error",
    "attitude_reference_velocity",
    "control_torque",
    "joint_reference_velocity",
    "mv",
    "null_space_term",
    "regressor_transpose_times",
    "robust_epsilon",
    "robust_parameter_estimate",
    "vehicle_reference_velocity",
]


def mv(m: Array, x: Array) -> Array:
    """Batched matrix-vector product ``m @ x``, summed element by element along the rows.

    Not ``matmul``: whether it takes its BLAS path depends on the strides of ``m`` (e.g. a
    rotation built component-first), which change with the batch size, and the two paths round
    differently; an environment of a batch must follow a lone one bit for bit.
    """
    return np.sum(m * x[..., None, :], axis=-1)


def regressor_transpose_times(y: Array, r: Array) -> Array:
    """``Y^T r`` ``(..., K)`` for ``Y (..., N, K)``, ``r (..., N)``, summed row by row.

    Not ``matmul``: for the near-zero columns of ``Y`` (parameters the motion barely excites)
    its BLAS and non-BLAS paths round differently with the batch layout, and an environment of a
    batch must follow a lone one bit for bit.
    """
    return np.sum(y * r[..., :, None], axis=-2)


def attitude_error(e: ArrayLike, e_d: ArrayLike) -> Array:
    """``e~ = e^* (x) e_d`` ``(..., 4)`` with ``e~0 >= 0``: ``R(e~) = R^T R_d`` (see the module docstring)."""
    e = np.asarray(e, dtype=float)
    e_d = np.asarray(e_d, dtype=float)
    if e.shape == e_d.shape == (4,):  # hot path: Hamilton product of [w, -v] and [w_d, v_d] written out
        w, x, y, z = e
        wd, xd, yd, zd = e_d
        et = np.array(
            (
                w * wd + x * xd + y * yd + z * zd,
                w * xd - wd * x - (y * zd - z * yd),
                w * yd - wd * y - (z * xd - x * zd),
                w * zd - wd * z - (x * yd - y * xd),
            )
        )
    else:
        et = quat_multiply(quat_conjugate(e), e_d)
    return np.where(et[..., :1] < 0.0, -et, et)


def vehicle_reference_velocity(rt: Array, p_d_dot: Array, e_pv: Array, lambda_v1: float) -> Array:
    """Linear part of ``zeta_r``: ``R^T (p_vd_dot + lambda_v1 e_pv)`` [B 21] (body frame, m/s)."""
    return mv(rt, p_d_dot + lambda_v1 * e_pv)


def attitude_reference_velocity(w_db: Array, e1: Array, lambda_v2: float) -> Array:
    """Angular part of ``zeta_r``: ``R~ omega_d + lambda_v2 e~1`` [B 25] (body frame, rad/s)."""
    return w_db + lambda_v2 * e1


def null_space_term(null: Array, z: Array) -> Array:
    """Sub-task joint velocity projected into the null space of ``J_M``: ``(I - J^+ J) z`` [B 11], [B 13], [B 26]."""
    return mv(null, z)


def joint_reference_velocity(
    pinv: Array, null: Array, p_md_dot: Array, e_pm: Array, lambda_m1: float, z: Array
) -> Array:
    """Joint part of ``zeta_r``: ``J^+ (p_md_dot + lambda_m1 e_pm) + (I - J^+ J) z`` [B 22], [B 26] (rad/s)."""
    return mv(pinv, p_md_dot + lambda_m1 * e_pm) + null_space_term(null, z)


def adaptive_update(phi_hat: Array, y: Array, r: Array, gamma_inv: Array, dt: float) -> Array:
    """``Phi_hat + dt Gamma^-1 Y^T r``: [B 31] by explicit Euler over one control period ``dt`` (s)."""
    return phi_hat + dt * gamma_inv * regressor_transpose_times(y, r)


def robust_parameter_estimate(ytr: Array, t: float, sigma_r: float, phi_lower: Array, sign: float = -1.0) -> Array:
    """``Phi_hat = sign (2 / sigma_r) e^{-sigma_r t} Y^T r + Phi_lower`` [B 54] (printed: ``sign = -1``)."""
    return sign * (2.0 / sigma_r) * np.exp(-sigma_r * t) * ytr + np.broadcast_to(phi_lower, ytr.shape)


def robust_epsilon(ytr: Array, t: float, sigma_r: float, rho: float, delta: float) -> Array:
    """``eps(t) = rho e^{-(sigma_r / 2) t} Y^T r / (|Y^T r| + delta)`` [B 56] (direction: module docstring (ii))."""
    return (rho * np.exp(-0.5 * sigma_r * t)) * ytr / (np.linalg.norm(ytr, axis=-1, keepdims=True) + delta)


def control_torque(tau_p: Array, kr: Array, r: Array, tau_ff: Array, v_r: Array) -> Array:
    """``tau = K0 Kp e + K_r r + Y Phi_hat + v_R`` [B 30], [B 51] (N, N m; ``v_R = 0`` for the adaptive law)."""
    return tau_p + kr * r + tau_ff + v_r
