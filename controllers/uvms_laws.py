"""The equations of the UVMS sub-region laws [B 11]-[B 56], one named function each.

Used by :class:`shoal.controllers.uvms.UVMSSubRegionController` (signs and conventions in
that module's docstring). Batched over leading axes; frames: ``R`` vehicle -> NED, body-frame
velocities, end-effector quantities in the vehicle x-z plane. Units: SI.

Adaptive-robust law [B 49]-[B 56], implemented as printed::

    tau = K0 Kp e + K_r r + Y Phi_hat + v_R,    v_R = Y eps(t),
    Phi_hat = -(2 / sigma_r) e^{-sigma_r t} Y^T r + Phi_lower                 [B 54]
    eps(t) = rho e^{-(sigma_r / 2) t}                                         [B 56]

Notes on the printed form: (i) its gains **decay with time**: ``Phi_hat -> Phi_lower`` and
``eps -> 0`` as ``e^{-sigma_r t}`` (with ``sigma_r = 0.01`` the time constants are 100 s and
200 s), so after a few hundred seconds only ``K0 Kp e + K_r r + Y Phi_lower`` remains;
(ii) ``eps`` is printed as a scalar while ``Y eps`` needs a parameter-sized vector: here
``eps = rho e^{-sigma_r t / 2} Y^T r / (|Y^T r| + delta)`` (``delta = robust_delta``), the
direction for which ``-r^T v_R <= 0`` in the closed loop [B 55]; (iii) with ``r = zeta_r - zeta``
the printed minus sign of [B 54] makes ``Y Phi_hat`` contribute ``-(2/sigma_r) e^{-sigma_r t} Y Y^T r``,
i.e. ``+r^T (2/sigma_r) e^{-sigma_r t} Y Y^T r >= 0`` in ``V_dot`` (destabilising);
``robust_sign=+1`` flips it. As in [B section 7] the robust part applies to the vehicle
parameters only (``robust_block="vehicle"``); the arm's parameters follow [B 31].
(iv) ``Y`` is evaluated at the reference velocities (``zeta_r``, ``zeta_r_dot``): for a
vehicle whose sub-region moves slowly they are about zero, so ``Y^T r``, ``Phi_hat`` and
``v_R`` act through the restoring columns only (heave, roll, pitch) and never in surge;
inside the intersection ``e_pv = 0``, so at rest no surge force is produced at all and a
steady current cannot be balanced there (measured in the README: the vehicle leaves the
sphere intersection under the current of [B 98] and does not return).
``current=`` (a measured current, the dynamic compensation of [B 96]) puts the current
into the regressor's hydrodynamic terms (vehicle block only with the block-diagonal
regressor); with ``phi_lower="nominal"`` and the coupled regressor this is the
``uvms-robust-current-ff`` variant of :mod:`shoal.baselines.uvms_eval`.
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
    "lyapunov_terms",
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
    return np.add.reduce(m * x[..., None, :], axis=-1)


def regressor_transpose_times(y: Array, r: Array) -> Array:
    """``Y^T r`` ``(..., K)`` for ``Y (..., N, K)``, ``r (..., N)``, summed row by row.

    Not ``matmul``: for the near-zero columns of ``Y`` (parameters the motion barely excites)
    its BLAS and non-BLAS paths round differently with the batch layout, and an environment of a
    batch must follow a lone one bit for bit.
    """
    return np.add.reduce(y * r[..., :, None], axis=-2)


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


def lyapunov_terms(
    mass: Array,
    r: Array,
    pot_v: Array,
    pot_m: Array,
    e0: Array,
    kp: Array,
    phi_tilde: Array | None = None,
    gamma_inv: Array | None = None,
) -> dict[str, Array]:
    """The terms of the UVMS Lyapunov function [B 33]-[B 42] (adaptive law) and [B 58] (robust law).

    ``V = 1/2 r^T M(q) r + k_v1 P_v + k_m1 P_m + 2 k_v2 (1 - e~0) + 1/2 Phi~^T Gamma Phi~``:
    ``kinetic`` (``M`` the plant's true mass matrix ``(..., 6 + n, 6 + n)``, ``r = zeta_r - zeta``
    [B 27]), ``region`` (the sub-region potentials ``P = sum_j b_j/2 max(0, f_j)^2`` whose
    gradients are ``e_pv``, ``e_pm`` [B 45]-[B 46], weighted by ``k_v1 = kp[0]``, ``k_m1 = kp[6]``),
    ``attitude`` (``2 k_v2 (1 - e~0) = k_v2 ((1 - e~0)^2 + |e~1|^2)``, ``k_v2 = kp[3]``; the
    potential of the moment ``k_v2 e~1`` exactly when the three attitude gains are equal) and
    ``parameters`` (``Phi~ = Phi_hat - Phi`` over the adapted entries, ``Gamma^-1 > 0``; absent for
    the robust law's decaying estimate, whose [B 58] has no parameter term). Units: J.
    """
    kin = 0.5 * np.sum(r * np.sum(mass * r[..., None, :], axis=-1), axis=-1)
    out = {
        "kinetic": kin,
        "region": kp[0] * pot_v + kp[6] * pot_m,
        "attitude": 2.0 * kp[3] * (1.0 - e0),
    }
    if phi_tilde is not None and gamma_inv is not None:
        g = np.broadcast_to(np.asarray(gamma_inv, dtype=float), phi_tilde.shape)
        on = g > 0
        out["parameters"] = 0.5 * np.sum(np.where(on, phi_tilde**2 / np.where(on, g, 1.0), 0.0), axis=-1)
    return out
