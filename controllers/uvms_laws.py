"""The UVMS Lyapunov function [B 33]-[B 42], [B 58], and how the printed adaptive-robust law behaves.

The laws themselves are compiled, one named function per equation group, in
:mod:`shoal.controllers.uvms_kernels` (signs and conventions in :mod:`shoal.controllers.uvms`);
this module holds what evaluation needs. Batched over leading axes; frames: ``R`` vehicle -> NED,
body-frame velocities, end-effector quantities in the vehicle x-z plane. Units: SI.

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
from numpy.typing import NDArray

Array = NDArray[np.float64]

__all__ = ["lyapunov_terms"]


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
