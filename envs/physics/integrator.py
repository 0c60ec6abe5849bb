"""Forward dynamics and the fixed-step RK4 integrator (one code path for any batch shape).

``x = [p, e, nu]`` per vehicle (see :mod:`.state`). The state derivative is::

    p_dot  = R(e) nu1                         [A 1]
    e_dot  = 1/2 E(e) nu2                     [B 4]
    nu_dot = M^-1 (tau - lhs(nu, nu, 0; nu_r, nu_r, -nu_c_dot))   [A 2], [B 95]

with ``lhs`` the single model implementation of :mod:`.dynamics` and ``M^-1`` computed
once per vehicle model. The generalised force ``tau`` (body frame, N and N m) is held
over the step; the quaternion is renormalised after each step.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from .dynamics import body_current_cf, lhs_cf
from .params import VehicleParams
from .rotations import gravity_direction_body, matvec_cf, quat_derivative_cf, rot_cf
from .state import ANGULAR_VELOCITY, POSITION, QUATERNION, VELOCITY, VehicleState

Array = NDArray[np.float64]
CurrentFn = Callable[[float], tuple[Array, Array]]


def _derivative_cf(
    params: VehicleParams,
    x: Array,
    tau: Array,
    current: CurrentFn | None,
    t: float,
) -> Array:
    """Component-first state derivative: ``x (13, M)``, ``tau (6, M)`` -> ``(13, M)``;
    ``current`` already returns component-first ``(3, M)`` values (see :func:`_current_cf`)."""
    q = x[QUATERNION]
    nu = x[VELOCITY]
    rot = rot_cf(q)
    k = rot[2]  # R^T e_z is the third row of R
    if current is None:
        nu_r, a_h = nu, None
    else:
        v_c, v_c_dot = current(t)
        vc_b, vcd_b = body_current_cf(q, x[ANGULAR_VELOCITY], v_c, v_c_dot, rot)
        zeros = np.zeros_like(vc_b)
        nu_r = nu - np.concatenate((vc_b, zeros))
        a_h = -np.concatenate((vcd_b, zeros))
    bias = lhs_cf(params.terms, k, nu, nu, None, nu_r, nu_r, a_h)
    out = np.empty_like(x)
    out[POSITION] = matvec_cf(rot, nu[:3])
    out[QUATERNION] = quat_derivative_cf(q, nu[3:])
    np.subtract(tau, bias, out=bias)
    out[VELOCITY] = params.mass_matrix_inverse @ bias
    return out


def _current_cf(current: CurrentFn | None, shape: tuple[int, ...]) -> CurrentFn | None:
    """Wrap a batch-last current (values broadcastable to ``(*shape, 3)``) as component-first."""
    if current is None:
        return None

    def wrapped(t: float) -> tuple[Array, Array]:
        v_c, v_c_dot = current(t)
        return tuple(
            np.broadcast_to(np.asarray(v, dtype=float), (*shape, 3)).reshape(-1, 3).T
            for v in (v_c, v_c_dot)
        )

    return wrapped


def acceleration(
    params: VehicleParams,
    x: Array,
    tau: Array,
    current: CurrentFn | None = None,
    t: float = 0.0,
) -> Array:
    """Body acceleration ``nu_dot (..., 6)`` of the plant for packed states ``x (..., 13)``."""
    return state_derivative(params, x, tau, current, t)[..., VELOCITY]


def state_derivative(
    params: VehicleParams,
    x: Array,
    tau: Array,
    current: CurrentFn | None = None,
    t: float = 0.0,
) -> Array:
    """``x_dot (..., 13)`` for packed states ``x (..., 13)`` and forces ``tau (..., 6)``."""
    shape = x.shape[:-1]
    xf = x.reshape(-1, 13).T
    tf = np.broadcast_to(tau, (*shape, 6)).reshape(-1, 6).T
    return _derivative_cf(params, xf, tf, _current_cf(current, shape), t).T.reshape(*shape, 13)


def rk4_step(
    params: VehicleParams,
    x: Array,
    tau: Array,
    dt: float,
    current: CurrentFn | None = None,
    t: float = 0.0,
) -> Array:
    """One classical RK4 step of ``dt`` seconds on packed states ``x (..., 13)``, quaternion
    renormalised; ``tau (..., 6)`` held over the step."""
    shape = x.shape[:-1]
    xf = np.ascontiguousarray(x.reshape(-1, 13).T)
    tf = np.ascontiguousarray(np.broadcast_to(tau, (*shape, 6)).reshape(-1, 6).T)
    xf = _rk4_cf(params, xf, tf, dt, _current_cf(current, shape), t)
    return xf.T.reshape(*shape, 13)


def _rk4_cf(
    params: VehicleParams,
    x: Array,
    tau: Array,
    dt: float,
    current: CurrentFn | None,
    t: float,
) -> Array:
    h = 0.5 * dt
    k1 = _derivative_cf(params, x, tau, current, t)
    k2 = _derivative_cf(params, x + h * k1, tau, current, t + h)
    acc = k1 + 2.0 * k2
    k3 = _derivative_cf(params, x + h * k2, tau, current, t + h)
    acc += 2.0 * k3
    k4 = _derivative_cf(params, x + dt * k3, tau, current, t + dt)
    acc += k4
    acc *= dt / 6.0
    out = x + acc
    q = out[QUATERNION]
    q /= np.sqrt(np.sum(q * q, axis=0))
    return out


def check_force(tau: Array, batch_shape: tuple[int, ...]) -> Array:
    """Validate a generalised force against the state's batch shape; clear errors."""
    tau = np.asarray(tau, dtype=float)
    try:
        tau = np.broadcast_to(tau, (*batch_shape, 6))
    except ValueError:
        raise ValueError(
            f"tau: expected shape {(*batch_shape, 6)} (or broadcastable), got {tau.shape}"
        ) from None
    if not np.all(np.isfinite(tau)):
        raise ValueError("tau: contains non-finite values")
    return tau


def step(
    params: VehicleParams,
    state: VehicleState,
    tau: Array,
    dt: float,
    current: CurrentFn | None = None,
    t: float = 0.0,
    n_substeps: int = 1,
) -> VehicleState:
    """Advance ``state`` by ``dt`` seconds with ``tau`` held, in ``n_substeps`` RK4 steps.

    Args:
        params: plant model.
        state: batched state ``(..., 13)``.
        tau: body-frame generalised force ``(..., 6)`` (N, N m), held over ``dt``.
        dt: control period (s), ``> 0``.
        current: ``current(t) -> (v_c, v_c_dot)`` in NED, or ``None`` for still water.
        t: time at the start of the step (s), passed to ``current``.
        n_substeps: physics substeps per control period.
    """
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt: must be positive and finite, got {dt}")
    if n_substeps < 1:
        raise ValueError(f"n_substeps: must be >= 1, got {n_substeps}")
    tau = check_force(tau, state.batch_shape)
    shape = state.batch_shape
    xf = np.ascontiguousarray(state.data.reshape(-1, 13).T)
    tf = np.ascontiguousarray(tau.reshape(-1, 6).T)
    h = dt / n_substeps
    current_cf = _current_cf(current, shape)
    for i in range(n_substeps):
        xf = _rk4_cf(params, xf, tf, h, current_cf, t + i * h)
    return VehicleState(xf.T.reshape(*shape, 13))


def kinetic_energy(params: VehicleParams, state: VehicleState) -> Array:
    """``1/2 nu^T M nu`` (J)."""
    nu = state.velocity
    return 0.5 * np.sum(nu * (nu @ params.mass_matrix.T), axis=-1)


def potential_energy(params: VehicleParams, state: VehicleState) -> Array:
    """Restoring potential ``U = -(W - B) z - (W r_g - B r_b) . (R^T e_z)`` (J), so that
    ``dU/dt = g(eta)^T nu``."""
    k = gravity_direction_body(state.quaternion)
    arm = params.weight * params.r_g - params.buoyancy * params.r_b
    net = params.weight - params.buoyancy
    return -net * state.position[..., 2] - np.sum(arm * k, axis=-1)


def mechanical_energy(params: VehicleParams, state: VehicleState) -> Array:
    """Kinetic plus restoring potential energy (J); non-increasing with damping and ``tau = 0``."""
    return kinetic_energy(params, state) + potential_energy(params, state)
