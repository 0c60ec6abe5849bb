"""Forward dynamics and the fixed-step RK4 integrator (one code path for any batch shape).

``x = [p, e, nu]`` per vehicle (see :mod:`.state`). The state derivative is::

    p_dot  = R(e) nu1                         [A 1]
    e_dot  = 1/2 E(e) nu2                     [B 4]
    nu_dot = M^-1 (tau - lhs(nu, nu, 0; nu_r, nu_r, -nu_c_dot))   [A 2], [B 95]

with ``lhs`` the single model implementation of :mod:`.dynamics` and ``M^-1`` computed
once per vehicle model, evaluated through :class:`.plant.PlantKernel` (linear maps read off
``lhs_cf``, applied to quadratic features of the state; see that module). The generalised
force ``tau`` (body frame, N and N m) is held over the step; the quaternion is renormalised
after each step.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from numpy.typing import NDArray

from .params import VehicleParams
from .rotations import gravity_direction_body
from .state import QUATERNION, VELOCITY, VehicleState
from .validation import integer_at_least, real_array

Array = NDArray[np.float64]
CurrentFn = Callable[[float], tuple[Array, Array]]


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
    """Body acceleration ``nu_dot (..., 6)`` of the plant for packed states ``x (..., 13)``
    (a new array that the caller owns). Unchecked: the internal callers (the safety filter) pass
    the world's own states, which may hold a diverged environment."""
    return np.ascontiguousarray(_derivative(params, x, tau, current, t)[..., VELOCITY])


def _checked(x: Array, tau: Array, dt: float | None = None) -> tuple[Array, Array]:
    """The public entry points' checks: packed states ``(..., 13)`` and forces of real, finite
    numbers (``ValueError`` naming what is wrong, before any work), and a finite ``dt``."""
    x = real_array(x, "x")
    if x.ndim == 0 or x.shape[-1] != 13:
        raise ValueError(f"x: expected packed states of shape (..., 13), got shape {x.shape}")
    if not np.isfinite(x).all():
        raise ValueError("x: contains non-finite values")
    if np.any(np.sum(x[..., QUATERNION] ** 2, axis=-1) < 1e-12):  # any other norm is normalised
        raise ValueError("x: a quaternion (entries 3:7) of zero norm is no attitude")
    numeric = isinstance(dt, int | float | np.floating | np.integer) and not isinstance(dt, bool | np.bool_)
    if dt is not None and not (numeric and math.isfinite(dt)):
        raise ValueError(f"dt: must be a finite number (s), got {dt!r}")
    return x, check_force(tau, x.shape[:-1])


def state_derivative(
    params: VehicleParams,
    x: Array,
    tau: Array,
    current: CurrentFn | None = None,
    t: float = 0.0,
) -> Array:
    """``x_dot (..., 13)`` for packed states ``x (..., 13)`` and forces ``tau (..., 6)`` (real and
    finite, checked: ``ValueError``).

    The result is a new array that the caller owns: the kernel computes into this
    thread's workspace, and the next call would overwrite a view of it."""
    x, tau = _checked(x, tau)
    return _derivative(params, x, tau, current, t)


def _derivative(params: VehicleParams, x: Array, tau: Array, current: CurrentFn | None, t: float) -> Array:
    shape = x.shape[:-1]
    xf = np.ascontiguousarray(x.reshape(-1, 13).T)
    tf = np.broadcast_to(tau, (*shape, 6)).reshape(-1, 6).T
    kernel = params.kernel
    current_cf = _current_cf(current, shape)
    ws = kernel.workspace(xf.shape[1], current_cf is not None)
    kernel.load(ws, xf, tf)
    out = kernel.derivative(ws, ws.x, ws.k[0], None if current_cf is None else current_cf(t))
    result = np.empty((*shape, 13))
    result.reshape(-1, 13)[...] = out[:, : ws.m].T
    return result


def rk4_step(
    params: VehicleParams,
    x: Array,
    tau: Array,
    dt: float,
    current: CurrentFn | None = None,
    t: float = 0.0,
) -> Array:
    """One classical RK4 step of ``dt`` seconds on packed states ``x (..., 13)``, quaternion
    renormalised; ``tau (..., 6)`` held over the step (states, forces and ``dt`` real and finite,
    checked: ``ValueError``)."""
    x, tau = _checked(x, tau, dt)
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
    """Classical RK4 on component-first ``x (13, M)``; stages live in the kernel's workspace
    and only the returned state is a new array."""
    kernel = params.kernel
    ws = kernel.workspace(x.shape[1], current is not None)
    kernel.load(ws, x, tau)
    x = ws.x
    h = 0.5 * dt
    ka, kb, xs, acc = ws.k[0], ws.k[1], ws.stage, ws.acc

    def f(xi: Array, ti: float, out: Array) -> Array:
        return kernel.derivative(ws, xi, out, None if current is None else current(ti))

    f(x, t, ka)  # k1
    np.multiply(ka, h, out=xs)
    xs += x
    f(xs, t + h, kb)  # k2
    np.multiply(kb, 2.0, out=acc)
    acc += ka
    np.multiply(kb, h, out=xs)
    xs += x
    f(xs, t + h, ka)  # k3
    acc += ka
    acc += ka
    np.multiply(ka, dt, out=xs)
    xs += x
    f(xs, t + dt, kb)  # k4
    acc += kb
    acc *= dt / 6.0
    m = ws.m
    out = x[:, :m] + acc[:, :m]
    q = out[QUATERNION]
    q /= np.sqrt(np.sum(q * q, axis=0))
    return out


def check_force(tau: Array, batch_shape: tuple[int, ...]) -> Array:
    """Validate a generalised force against the state's batch shape; clear errors (real numbers
    only: a complex force would lose its imaginary part in a float conversion)."""
    tau = real_array(tau, "tau")
    if tau.shape == (*batch_shape, 6):
        if not np.isfinite(tau).all():
            raise ValueError("tau: contains non-finite values")
        return tau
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
    _, tau = _checked(state.data, tau, dt)  # the checks of rk4_step, state included
    if not dt > 0:
        raise ValueError(f"dt: must be positive and finite, got {dt}")
    n_substeps = integer_at_least("", "n_substeps", n_substeps, 1)
    return advance(params, state, tau, dt, current, t, n_substeps)


def advance(
    params: VehicleParams,
    state: VehicleState,
    tau: Array,
    dt: float,
    current: CurrentFn | None = None,
    t: float = 0.0,
    n_substeps: int = 1,
) -> VehicleState:
    """:func:`step` for arguments already validated (``tau`` finite, of shape ``(..., 6)``
    matching the state; ``dt > 0``): the world's inner loop, which checks them once."""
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
