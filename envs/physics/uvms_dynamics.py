"""Coupled UVMS dynamics, written once: inverse dynamics, regressor, mass matrix, forward dynamics.

Composite rigid body via body Jacobians (spatial-velocity formulation). Each body ``b``
(vehicle, links) has a body-frame spatial velocity ``V_b = J_b(q) zeta``
(:func:`.uvms_jacobians.body_jacobians`; ``J_vehicle = [I6, 0]``) and obeys Kirchhoff's
equations in its own frame with the vehicle model of :mod:`.dynamics` (rigid body plus added
mass, the Fossen Coriolis parametrisation, linear plus quadratic damping, restoring forces).
The generalised equations are their projection by virtual power (Kane)::

    tau = sum_b J_b^T f_b,
    f_b = M_RB,b a_b + C_RB(V_b) v_b + M_A,b a_h,b + C_A(V_h,b) v_h,b + D_b(V_h,b) v_h,b + g_b,
    v_b = J_b v,   a_b = J_b a + J_b_dot(q, q_dot) v,

evaluated by :func:`lhs` at generalised "velocity" ``v`` and "acceleration" ``a``
(``v = zeta, a = zeta_dot`` for the plant; ``v = zeta_r, a = zeta_r_dot`` for the
regressor of [B 29]). This is ``M(q) a + C(q, zeta) v + D v + g`` with
``M = sum_b J_b^T (M_RB,b + M_A,b) J_b`` and ``C = sum_b J_b^T (M_b J_b_dot + C_b(V_b) J_b)``,
for which ``M_dot - 2 C`` is skew-symmetric [B Property 2] (``J^T M J_dot`` terms pair
into ``A^T - A`` and each ``C_b`` is skew). Ocean current: the hydrodynamic terms of
every body act on its relative velocity ``V_h,b = V_b - [R_wb^T v_c; 0]`` [B 95] (``R_wb``
body -> NED); the controller never sees it.

:func:`lhs` and :func:`regressor` both call the single kernel
:func:`shoal.envs.physics.dynamics.lhs_cf` (through :func:`_body_forces`), the regressor at
the unit parameter vectors of each body, so ``regressor(...) @ theta == lhs(...)`` by
construction (tested). Units: SI (N, N m). Every function is batched over leading axes.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import dynamics as dyn
from .rotations import rot_cf
from .uvms_jacobians import body_jacobians, link_jacobians
from .uvms_params import UVMSParams, UVMSState, _body_theta_full, state_size, theta_from_params

Array = NDArray[np.float64]

__all__ = [
    "coriolis_matrix",
    "forward_dynamics",
    "lhs",
    "mass_matrix",
    "regressor",
    "regressor_blockdiag",
    "rotate_cf",
]


def _terms_true(params: UVMSParams, structure: str = "full") -> dyn.ModelTerms:
    """Per-body :class:`ModelTerms` with parameter axes ``(1 + n, 1)`` (cached on ``params``)."""
    cache = params.__dict__.setdefault("_terms_cache", {})
    if structure not in cache:
        full = _body_theta_full(theta_from_params(params, structure), params.n_bodies, structure)
        cache[structure] = dyn.unpack_theta(full[:, None, :])
    return cache[structure]


def _terms_theta(params: UVMSParams, theta: Array, structure: str) -> dyn.ModelTerms:
    full = _body_theta_full(theta, params.n_bodies, structure)
    if full.ndim != 2:
        raise ValueError("theta: lhs takes one parameter vector (use regressor for batches)")
    return dyn.unpack_theta(full[:, None, :])


_UNIT_TERMS: dict[str, dyn.ModelTerms] = {}


def _terms_unit(structure: str) -> dyn.ModelTerms:
    """Unit parameter vectors of one body, parameter axes ``(1, K)`` (broadcast over bodies)."""
    if structure not in _UNIT_TERMS:
        p = dyn.structure_map(structure)
        eye = np.eye(dyn.THETA_SIZE) if p is None else p.T
        _UNIT_TERMS[structure] = dyn.unpack_theta(eye[None])
    return _UNIT_TERMS[structure]


class _Geometry(NamedTuple):
    """Flattened state pieces and the kinematics shared by one model evaluation."""

    batch: tuple[int, ...]
    e: Array  # (B, 4)
    zeta: Array  # (B, 6 + n)
    cos: Array  # (B, n) cos theta_i
    sin: Array  # (B, n) sin theta_i
    rot: Array  # (3, 3, B) R(e), vehicle -> NED, component-first
    jac: Array  # (B, nb, 6, 6 + n)
    jdot: Array
    vel: Array  # (B, nb, 6) body velocities
    k: Array  # (B, nb, 3) inertial down axis in body frames


def _to_bodies(jac: Array, vec: Array) -> Array:
    """A vehicle-frame vector ``(B, 3)`` in every body frame ``(B, nb, 3)``: ``[vec, R_i^T vec]``.

    ``R_b^T`` is the angular block ``J_b[3:6, 3:6]`` of the body Jacobians (identity for the vehicle).
    """
    return (jac[:, :, 3:6, 3:6] @ vec[:, None, :, None])[..., 0]


#: One-entry cache of the last geometry: ``(params, still, shape, state bytes, geometry)``.
_GEO_CACHE: list = [None]


def _geometry(params: UVMSParams, state: Array, still: bool = False) -> _Geometry:
    """Shared kinematics; ``still=True`` evaluates it with the vehicle velocity ``nu`` set to 0.

    The last result is kept (keyed on ``params`` identity and the exact state bytes), so a
    controller and the plant's first RK4 stage evaluated at the same state share one
    Jacobian computation. Callers must not modify the returned arrays.
    """
    state = np.asarray(state, dtype=float)
    key = state.tobytes()
    hit = _GEO_CACHE[0]
    if hit is not None and hit[0] is params and hit[1] == still and hit[2] == state.shape and hit[3] == key:
        return hit[4]
    n = params.n_links
    if state.shape[-1] != state_size(n):
        raise ValueError(f"state: expected last axis {state_size(n)}, got shape {state.shape}")
    batch = state.shape[:-1]
    flat = int(np.prod(batch, dtype=int))
    xs = state.reshape(flat, -1)
    view = UVMSState(xs, n)
    e, q = view.quaternion, view.q
    zeta = view.zeta
    if still:
        zeta[:, :6] = 0.0
    jac, jdot, c, s = link_jacobians(params, q, zeta[:, 6:])
    vel = (jac @ zeta[:, None, :, None])[..., 0]
    rot = rot_cf(e.T)  # (3, 3, B)
    k = _to_bodies(jac, rot[2].T)  # R^T e_z in every body frame
    geo = _Geometry(batch, e, zeta, c, s, rot, jac, jdot, vel, k)
    _GEO_CACHE[0] = (params, still, state.shape, key, geo)
    return geo


def rotate_cf(rot: Array, v: Array, transpose: bool = False) -> Array:
    """``R v`` (or ``R^T v``) ``(B, 3)`` for a component-first ``rot (3, 3, B)`` and ``v (B, 3)``.

    Summed element by element (not ``matmul``, whose BLAS path depends on the strides and hence on
    the batch size), so an environment of a batch follows a lone one bit for bit.
    """
    if transpose:
        return np.add.reduce(rot * v.T[:, None, :], axis=0).T
    return np.add.reduce(rot * v.T[None, :, :], axis=1).T


def _flat_vec(x: ArrayLike, batch: tuple[int, ...], flat: int, size: int) -> Array:
    x = np.asarray(x, dtype=float)
    if x.size == flat * size:
        return x.reshape(flat, size)
    return np.broadcast_to(x, (*batch, size)).reshape(flat, size)


def _cf(x: Array) -> Array:
    """``(B, nb, c)`` batch-last -> component-first ``(c, B, nb, 1)``."""
    return x.transpose(2, 0, 1)[..., None]


def _body_forces(
    params: UVMSParams,
    terms: dyn.ModelTerms,
    geo: _Geometry,
    vv: Array,
    acc: Array,
    current: tuple[ArrayLike, ArrayLike] | None,
    vel: Array | None = None,
    current_bodies: Array | None = None,
) -> Array:
    """Per-body wrenches ``f_b`` component-first ``(6, B, nb, P)`` in the bodies' frames.

    The one place where the UVMS model is written: :func:`shoal.envs.physics.dynamics.lhs_cf`
    per body at the body velocities ``vel`` (default the state's, ``J_b zeta``), the
    velocities ``vv = J_b v`` it multiplies and the accelerations ``acc = J_b a + J_b_dot v``
    (all ``(B, nb, 6)``). ``current_bodies`` (``(nb,)`` of 0/1, default all ones) masks the
    bodies whose hydrodynamic terms see the current.
    """
    flat = geo.zeta.shape[0]
    vel = geo.vel if vel is None else vel
    nu_cf, v_cf, a_cf, k_cf = _cf(vel), _cf(vv), _cf(acc), _cf(geo.k)
    if current is None:
        f = dyn.lhs_cf(terms, k_cf, nu_cf, v_cf, a_cf, nu_cf, v_cf, a_cf)
    else:
        v_c = _flat_vec(current[0], geo.batch, flat, 3)
        v_c_dot = _flat_vec(current[1], geo.batch, flat, 3)
        cb = _to_bodies(geo.jac, rotate_cf(geo.rot, v_c, transpose=True))  # R_wb^T v_c
        cb_dot = _to_bodies(geo.jac, rotate_cf(geo.rot, v_c_dot, transpose=True)) - np.cross(vel[..., 3:], cb)
        if current_bodies is not None:
            mask = np.asarray(current_bodies, dtype=float)[None, :, None]
            cb, cb_dot = cb * mask, cb_dot * mask
        zeros = np.zeros_like(cb)
        c6 = np.concatenate((cb, zeros), axis=-1)
        nu_h, v_h = vel - c6, vv - c6
        a_h = acc - np.concatenate((cb_dot, zeros), axis=-1)
        f = dyn.lhs_cf(terms, k_cf, nu_cf, v_cf, a_cf, _cf(nu_h), _cf(v_h), _cf(a_h))
    shape = (6, flat, params.n_bodies, f.shape[-1])
    return f if f.shape == shape else np.broadcast_to(f, shape)


def _body_motion(geo: _Geometry, v: Array, a: Array) -> tuple[Array, Array]:
    """``(J_b v, J_b a + J_b_dot v)`` ``(B, nb, 6)`` for flat ``v, a (B, 6 + n)``."""
    vc = v[:, None, :, None]
    return (geo.jac @ vc)[..., 0], (geo.jac @ a[:, None, :, None] + geo.jdot @ vc)[..., 0]


def _project(geo: _Geometry, f: Array) -> Array:
    """``sum_b J_b^T f_b`` for one parameter column: ``f (6, B, nb, 1)`` -> ``(B, 6 + n)``."""
    flat, nb, _, nd = geo.jac.shape
    fb = f[..., 0].transpose(1, 2, 0).reshape(flat, 1, nb * 6)
    return (fb @ geo.jac.reshape(flat, nb * 6, nd))[:, 0]


def lhs(
    params: UVMSParams,
    state: Array,
    v: Array | None = None,
    a: Array | None = None,
    current: tuple[ArrayLike, ArrayLike] | None = None,
    theta: Array | None = None,
    structure: str = "full",
    _geo: _Geometry | None = None,
) -> Array:
    """Inverse dynamics ``M(q) a + C(q, zeta) v + D v + g`` ``(..., 6 + n)`` (N, N m).

    ``v`` defaults to the state's ``zeta``, ``a`` to zero. ``current = (v_c, v_c_dot)``
    (NED, m/s, m/s^2) puts the hydrodynamic terms on relative velocities [B 95].
    ``theta`` (``theta_size(params, structure)``) replaces the true parameters; the
    result is linear in it: ``lhs(theta) == regressor(...) @ theta``.
    """
    geo = _geometry(params, state) if _geo is None else _geo
    nd = params.n_dof
    flat = geo.zeta.shape[0]
    v = geo.zeta if v is None else _flat_vec(v, geo.batch, flat, nd)
    terms = _terms_true(params, "full") if theta is None else _terms_theta(params, theta, structure)
    if a is None:  # forward dynamics: acc = J_dot v only
        vv = (geo.jac @ v[:, None, :, None])[..., 0]
        acc = (geo.jdot @ v[:, None, :, None])[..., 0]
    else:
        vv, acc = _body_motion(geo, v, _flat_vec(a, geo.batch, flat, nd))
    f = _body_forces(params, terms, geo, vv, acc, current)
    return _project(geo, f).reshape(*geo.batch, nd)


def regressor(
    params: UVMSParams,
    state: Array,
    v: Array,
    a: Array,
    structure: str = "full",
    current: tuple[ArrayLike, ArrayLike] | None = None,
    still: bool = False,
) -> Array:
    """``Y (..., 6 + n, (1 + n) K)`` with ``Y @ theta == lhs(params, state, v, a, theta=theta)``.

    Column ``b K + k`` is body ``b``'s unit parameter vector ``e_k`` pushed through the
    same kernel as :func:`lhs`, projected by ``J_b^T``: the regressor is never derived
    separately. A controller calls it at ``(v, a) = (zeta_r, zeta_r_dot)`` without
    current ([B 29]). ``still=True`` evaluates it as if the vehicle velocity in ``state``
    were zero (used for the paper's block-diagonal arm regressor).
    """
    geo = _geometry(params, state, still)
    nd = params.n_dof
    flat = geo.zeta.shape[0]
    v, a = (_flat_vec(x, geo.batch, flat, nd) for x in (v, a))
    vv, acc = _body_motion(geo, v, a)
    f = _body_forces(params, _terms_unit(structure), geo, vv, acc, current)  # (6, B, nb, K)
    y = np.swapaxes(geo.jac, -1, -2) @ f.transpose(1, 2, 0, 3)  # (B, nb, N, K)
    return y.transpose(0, 2, 1, 3).reshape(*geo.batch, nd, -1)


def regressor_blockdiag(
    params: UVMSParams,
    state: Array,
    v: Array,
    a: Array,
    structure: str = "paper",
    current: tuple[ArrayLike, ArrayLike] | None = None,
) -> Array:
    """The paper's block-diagonal regressor ``blockdiag(Y_v, Y_m)`` [B 89] ``(..., 6 + n, (1 + n) K)``.

    ``Y_v`` (rows 0-5, body-0 columns) is the vehicle alone at the state's ``nu`` and the
    vehicle parts of ``(v, a)``; ``Y_m`` (rows ``6:``, link columns) is the arm's
    joint-torque regressor with the vehicle held still (``nu = 0`` and the vehicle parts of
    ``v, a`` zero), gravity still seen through the vehicle attitude. Equal to assembling
    those blocks from :func:`regressor` (``still=False`` and ``still=True``), but one kernel
    call: every body gets its own inputs in the same batch. ``current = (v_c, v_c_dot)``
    (NED) puts the vehicle block's hydrodynamic terms on relative velocities ([B 95]-[B 96],
    "only the vehicle motion is largely affected"); the arm block never sees it.
    """
    geo = _geometry(params, state)
    nd, n = params.n_dof, params.n_links
    flat = geo.zeta.shape[0]
    v, a = (_flat_vec(x, geo.batch, flat, nd) for x in (v, a))
    jm = geo.jac[:, 1:, :, 6:]  # (B, n, 6, n) joint columns of the link Jacobians
    vm = v[:, None, 6:, None]
    vel = np.concatenate((geo.zeta[:, None, :6], (jm @ geo.zeta[:, None, 6:, None])[..., 0]), axis=1)
    vv = np.concatenate((v[:, None, :6], (jm @ vm)[..., 0]), axis=1)
    acc = np.concatenate((a[:, None, :6], (jm @ a[:, None, 6:, None] + geo.jdot[:, 1:, :, 6:] @ vm)[..., 0]), axis=1)
    mask = None if current is None else np.eye(1 + n)[0]
    f = _body_forces(params, _terms_unit(structure), geo, vv, acc, current, vel=vel, current_bodies=mask)
    kk = f.shape[-1]
    out = np.zeros((flat, nd, 1 + n, kk))
    out[:, :6, 0, :] = f[:, :, 0, :].transpose(1, 0, 2)  # J_vehicle = [I6 0]
    out[:, 6:, 1:, :] = (np.swapaxes(jm, -1, -2) @ f[:, :, 1:, :].transpose(1, 2, 0, 3)).transpose(0, 2, 1, 3)
    return out.reshape(*geo.batch, nd, -1)


def _mass(params: UVMSParams, jac: Array) -> Array:
    """``sum_b J_b^T M_b J_b`` for flat ``jac (B, nb, 6, N)`` -> ``(B, N, N)``."""
    flat, nb, _, nd = jac.shape
    mj = params.body_mass_matrices @ jac
    return np.swapaxes(jac.reshape(flat, nb * 6, nd), -1, -2) @ mj.reshape(flat, nb * 6, nd)


def mass_matrix(params: UVMSParams, q: ArrayLike) -> Array:
    """``M(q) = sum_b J_b^T (M_RB,b + M_A,b) J_b`` ``(..., 6 + n, 6 + n)``, symmetric positive definite."""
    q = np.asarray(q, dtype=float)
    jac, _ = body_jacobians(params, q)
    nd = params.n_dof
    return _mass(params, jac.reshape(-1, params.n_bodies, 6, nd)).reshape(*q.shape[:-1], nd, nd)


def coriolis_matrix(params: UVMSParams, state: Array) -> Array:
    """``C(q, zeta)`` ``(..., 6 + n, 6 + n)``: column ``j`` is ``lhs(v = e_j, a = 0)``.

    Evaluated by the same kernel with the damping and restoring parameters set to zero
    (so only ``C(q, zeta) v`` remains, linear in ``v``); used by the ``M_dot - 2 C`` test.
    """
    state = np.asarray(state, dtype=float)
    nd = params.n_dof
    theta = theta_from_params(params, "full").reshape(params.n_bodies, dyn.THETA_SIZE).copy()
    theta[:, dyn.THETA_LAYOUT["damping_linear"].start :] = 0.0  # damping and restoring off
    theta = theta.reshape(-1)
    cols = [lhs(params, state, v=np.eye(nd)[j], a=np.zeros(nd), theta=theta) for j in range(nd)]
    return np.stack(cols, axis=-1)


def _forward(params: UVMSParams, geo: _Geometry, tau: ArrayLike, current: tuple[ArrayLike, ArrayLike] | None) -> Array:
    """Flat ``zeta_dot (B, 6 + n)`` on a computed geometry."""
    flat, nd = geo.zeta.shape
    h = lhs(params, None, current=current, _geo=geo).reshape(flat, nd)
    rhs = _flat_vec(tau, geo.batch, flat, nd) - h
    m = _mass(params, geo.jac)
    # one solver for every batch size (scipy's and numpy's LAPACK builds differ in the last bit), so an
    # environment of a batch follows the trajectory of a lone one bit for bit
    return np.linalg.solve(m, rhs[..., None])[..., 0]


def forward_dynamics(
    params: UVMSParams,
    state: Array,
    tau: ArrayLike,
    current: tuple[ArrayLike, ArrayLike] | None = None,
) -> Array:
    """``zeta_dot = M(q)^-1 (tau - lhs(zeta, a=0))`` ``(..., 6 + n)``."""
    geo = _geometry(params, state)
    return _forward(params, geo, tau, current).reshape(*geo.batch, params.n_dof)
