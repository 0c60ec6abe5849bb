"""The UVMS plant: state derivative and the RK4 step that every UVMS simulation takes.

``d state/dt = [R(e) v, 1/2 E(e) omega, nu_dot, q_dot, q_ddot]`` with ``zeta_dot`` the forward
dynamics of the coupled model (written once, compiled: :mod:`.uvms_kernels`). The RK4 step runs
entirely in the kernel (four model evaluations per environment, the quaternion renormalised);
this module validates the inputs and samples the current at the stage times. Units: SI.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import uvms_batch_kernels as K
from .uvms_dynamics import (
    body_mass,
    check_inputs,
    flat_current,
    flat_states,
    flat_vectors,
    geometry,
    layout,
    mass_matrix,
    state_rates,
    true_terms,
)
from .uvms_params import UVMSParams
from .uvms_state import UVMSState, state_size
from .validation import real_array, real_number

Array = NDArray[np.float64]

__all__ = ["kinetic_energy", "rk4_step", "state_derivative"]


def state_derivative(
    params: UVMSParams,
    state: Array,
    tau: ArrayLike,
    current: tuple[ArrayLike, ArrayLike] | None = None,
) -> Array:
    """``d state/dt``: ``[R(e) v, 1/2 E(e) omega, nu_dot, q_dot, q_ddot]`` (state and force real and
    finite, the quaternion of non-zero norm; ``ValueError`` otherwise)."""
    check_inputs(params, state, tau)
    out, batch = state_rates(params, state, tau, current)
    return out.reshape(*batch, state_size(params.n_links))


def rk4_step(
    params: UVMSParams,
    state: Array,
    tau: ArrayLike,
    dt: float,
    t: float = 0.0,
    current=None,
) -> Array:
    """One RK4 step of length ``dt`` (s, finite; negative steps backwards) with ``tau`` held; quaternion renormalised.

    ``current`` is ``None`` or a callable ``current(t) -> (v_c, v_c_dot)`` (e.g.
    :class:`~shoal.envs.physics.current.SinusoidalCurrent`), sampled at the RK4 stage times
    ``t, t + dt/2, t + dt`` (``t`` a float or one time per environment, shape ``state.shape[:-1]``).
    The order is ``t`` then ``current`` (the multi-AUV ``rk4_step`` has them the other way round):
    a current given as ``t`` is an error, not ignored.
    """
    check_inputs(params, state, tau)
    xs, batch = flat_states(params, state)
    taus = flat_vectors(tau, batch, params.n_dof, "tau")
    dt = real_number("", "dt", dt)
    if callable(t):
        raise TypeError("t: got a callable; the current goes in current= (the UVMS order: params, state, tau, "
                        "dt, t, current)")
    t = real_array(t, "t")
    if not np.isfinite(t).all():
        raise ValueError(f"t: must be finite, got {t}")
    if current is not None and not callable(current):
        raise TypeError(f"current: expected None or a callable current(t) -> (v_c, v_c_dot), got {current!r}")
    if t.ndim:  # one time per environment: against the xyz axis of what the current returns
        t = t.reshape(*t.shape, 1)
    flat = xs.shape[0]
    vcs = np.zeros((flat, 3, 3))  # (environment, stage, xyz)
    vcds = np.zeros((flat, 3, 3))
    if current is not None:
        for i, tt in enumerate((t, t + 0.5 * dt, t + dt)):
            vcs[:, i], vcds[:, i], _ = flat_current(current(tt), batch)
    out = np.empty_like(xs)
    K.rk4_batch(xs, params.n_links, layout(params), geometry(params), taus, dt, vcs, vcds, current is not None,
                true_terms(params), body_mass(params), out)  # fmt: skip
    return out.reshape(*batch, state_size(params.n_links))


def kinetic_energy(params: UVMSParams, state: Array) -> Array:
    """``1/2 zeta^T M(q) zeta`` ``(...)`` (J)."""
    view = UVMSState.of(params, state)
    q, z = view.q, view.zeta
    return 0.5 * np.einsum("...i,...ij,...j->...", z, mass_matrix(params, q), z)
