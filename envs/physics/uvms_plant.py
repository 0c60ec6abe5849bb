"""The UVMS plant: state derivative and the RK4 step that every UVMS simulation takes.

``d state/dt = [R(e) v, 1/2 E(e) omega, nu_dot, q_dot, q_ddot]`` with ``zeta_dot`` from
:func:`.uvms_dynamics.forward_dynamics` (the coupled model written once). Units: SI.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .rotations import quat_derivative_cf, quat_normalize
from .uvms_dynamics import _forward, _geometry, mass_matrix, rotate_cf
from .uvms_params import UVMSParams
from .uvms_state import UVMSState, state_size

Array = NDArray[np.float64]

__all__ = ["kinetic_energy", "rk4_step", "state_derivative"]


def _quat_rate_tensor() -> Array:
    """``T (3, 16)`` with ``(omega @ T).reshape(4, 4) @ e == quat_derivative_cf(e, omega)``.

    Built once from :func:`.rotations.quat_derivative_cf` at unit vectors (bilinear in ``e, omega``),
    so the quaternion kinematics stay written once.
    """
    eye4, eye3 = np.eye(4), np.eye(3)
    t = np.empty((3, 4, 4))
    for k in range(3):
        t[k] = quat_derivative_cf(eye4, np.repeat(eye3[:, k : k + 1], 4, axis=1))  # column j: E(e_j) omega_k
    return t.reshape(3, 16)


_QUAT_RATE = _quat_rate_tensor()


def state_derivative(
    params: UVMSParams,
    state: Array,
    tau: ArrayLike,
    current: tuple[ArrayLike, ArrayLike] | None = None,
) -> Array:
    """``d state/dt``: ``[R(e) v, 1/2 E(e) omega, nu_dot, q_dot, q_ddot]``."""
    geo = _geometry(params, state)
    n = params.n_links
    zd = _forward(params, geo, tau, current)
    flat = zd.shape[0]
    nu = geo.zeta[:, :6]
    p_dot = rotate_cf(geo.rot, nu[:, :3])  # R(e) v
    e_dot = ((nu[:, 3:] @ _QUAT_RATE).reshape(flat, 4, 4) @ geo.e[..., None])[..., 0]  # 1/2 E(e) omega
    out = np.concatenate((p_dot, e_dot, zd[:, :6], geo.zeta[:, 6:], zd[:, 6:]), axis=-1)
    return out.reshape(*geo.batch, state_size(n))


def rk4_step(
    params: UVMSParams,
    state: Array,
    tau: ArrayLike,
    dt: float,
    t: float = 0.0,
    current=None,
) -> Array:
    """One RK4 step of length ``dt`` with ``tau`` held; quaternion renormalised.

    ``current`` is ``None`` or a callable ``current(t) -> (v_c, v_c_dot)`` (e.g.
    :class:`~shoal.envs.physics.current.SinusoidalCurrent`), sampled at the RK4 stages.
    """
    state = np.asarray(state, dtype=float)

    def f(x: Array, tt: float) -> Array:
        return state_derivative(params, x, tau, None if current is None else current(tt))

    h = 0.5 * dt
    k1 = f(state, t)
    k2 = f(state + h * k1, t + h)
    k3 = f(state + h * k2, t + h)
    k4 = f(state + dt * k3, t + dt)
    out = state + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    view = UVMSState.of(params, out)
    view.quaternion = quat_normalize(view.quaternion)
    return out


def kinetic_energy(params: UVMSParams, state: Array) -> Array:
    """``1/2 zeta^T M(q) zeta`` ``(...)`` (J)."""
    view = UVMSState.of(params, state)
    q, z = view.q, view.zeta
    return 0.5 * np.einsum("...i,...ij,...j->...", z, mass_matrix(params, q), z)
