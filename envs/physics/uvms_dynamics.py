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

Compiled: the model is the numba kernels of :mod:`.uvms_kernels` (one environment at a time,
looped over the batch, so an environment of a batch is bit-identical to a lone one); this
module validates and converts the inputs (float64, C-contiguous, batch flattened), builds the
per-body parameter arrays from the layout of :mod:`.dynamics` and reshapes the outputs.
:func:`lhs` and :func:`regressor` both call the single body kernel
:func:`.uvms_kernels.body_wrench`, the regressor at the unit parameter vectors of each body, so
``regressor(...) @ theta == lhs(...)`` by construction (tested). Units: SI (N, N m). Every
function is batched over leading axes.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import dynamics as dyn
from . import uvms_batch_kernels as K
from .kernel_arrays import kernel_array
from .uvms_params import UVMSParams, _body_theta_full, state_size, theta_from_params
from .uvms_state import STATE_LAYOUT, UVMSState
from .validation import real_array

Array = NDArray[np.float64]

__all__ = [
    "coriolis_matrix",
    "forward_dynamics",
    "lhs",
    "lhs_per_model",
    "mass_matrix",
    "regressor",
    "regressor_blockdiag",
    "stacked_terms",
]

#: Per-body parameter arrays for the kernels: ``(m_rb, m_a (nb, P, 6, 6), d_lin, d_quad (nb, P, 6),
#: restoring (nb, P, 6, 3))``.
Terms = tuple[Array, Array, Array, Array, Array]


def _terms(full: Array) -> Terms:
    """Full per-body parameter vectors ``(nb, P, 58)`` -> the kernels' arrays (layout of :func:`dyn.unpack_theta`)."""
    t = dyn.unpack_theta(full)
    return (
        kernel_array(t.m_rb[:, :, 0].transpose(2, 3, 0, 1)),
        kernel_array(t.m_a[:, :, 0].transpose(2, 3, 0, 1)),
        kernel_array(t.d_lin[:, 0].transpose(1, 2, 0)),
        kernel_array(t.d_quad[:, 0].transpose(1, 2, 0)),
        kernel_array(t.restoring[:, :, 0].transpose(2, 3, 0, 1)),
    )


def _cache(params: UVMSParams) -> dict:
    return params.__dict__.setdefault("_kernel_cache", {})


def geometry(params: UVMSParams) -> Array:
    """``[L, base_x, base_y, base_z]`` of the arm (the kernels' ``geom``)."""
    cache = _cache(params)
    if "geom" not in cache:
        cache["geom"] = np.array([params.link_length, *params.base_position], dtype=np.float64)
    return cache["geom"]


def layout(params: UVMSParams) -> Array:
    """Starts of position, quaternion, velocity, ``q``, ``q_dot`` in the state (the kernels' ``lay``)."""
    cache = _cache(params)
    if "layout" not in cache:
        lay = STATE_LAYOUT(params.n_links)
        cache["layout"] = np.array([lay[k].start for k in ("position", "quaternion", "velocity", "q", "q_dot")])
    return cache["layout"]


def true_terms(params: UVMSParams) -> Terms:
    """The model's own parameters per body, ``P = 1`` (cached on ``params``)."""
    cache = _cache(params)
    if "terms" not in cache:
        full = _body_theta_full(theta_from_params(params, "full"), params.n_bodies, "full")
        cache["terms"] = _terms(full[:, None, :])
    return cache["terms"]


def body_mass(params: UVMSParams) -> Array:
    """``(nb, 6, 6)``: ``M_RB + M_A`` of every body (C-contiguous copy of ``params.body_mass_matrices``)."""
    cache = _cache(params)
    if "mass" not in cache:
        cache["mass"] = kernel_array(params.body_mass_matrices)
    return cache["mass"]


_UNIT: dict[tuple[str, int], Terms] = {}


def unit_terms(structure: str, n_bodies: int) -> Terms:
    """Unit parameter vectors of the ``structure`` for every body, ``P = K``."""
    key = (structure, n_bodies)
    if key not in _UNIT:
        p = dyn.structure_map(structure)
        eye = np.eye(dyn.THETA_SIZE) if p is None else p.T
        _UNIT[key] = _terms(np.broadcast_to(eye, (n_bodies, *eye.shape)))
    return _UNIT[key]


def flat_states(params: UVMSParams, state: ArrayLike) -> tuple[Array, tuple[int, ...]]:
    """``(..., 13 + 2 n)`` -> C-contiguous float64 ``(B, 13 + 2 n)`` and the batch shape."""
    x = np.asarray(state)
    size = state_size(params.n_links)
    if x.ndim < 1 or x.shape[-1] != size:
        raise ValueError(f"state: expected last axis {size}, got shape {x.shape}")
    batch = x.shape[:-1]
    return kernel_array(x).reshape(-1, size), batch


def flat_vectors(x: ArrayLike | None, batch: tuple[int, ...], size: int, name: str) -> Array:
    """``x`` broadcast to ``batch + (size,)`` as C-contiguous float64 ``(B, size)`` (zeros for ``None``)."""
    flat = int(np.prod(batch, dtype=int))
    if x is None:
        return np.zeros((flat, size))
    a = np.asarray(x, dtype=np.float64)
    if a.ndim < 1 or a.shape[-1] != size:
        raise ValueError(f"{name}: expected last axis {size}, got shape {a.shape}")
    if a.size != flat * size:
        try:
            a = np.broadcast_to(a, (*batch, size))
        except ValueError as exc:
            raise ValueError(f"{name}: shape {a.shape} does not broadcast to {(*batch, size)}") from exc
    return kernel_array(a).reshape(flat, size)


def flat_current(current: tuple[ArrayLike, ArrayLike] | None, batch: tuple[int, ...]) -> tuple[Array, Array, bool]:
    """``(v_c, v_c_dot)`` (NED) as two ``(B, 3)`` arrays and whether there is a current."""
    if current is None:
        z = flat_vectors(None, batch, 3, "current")
        return z, z, False
    v_c = flat_vectors(current[0], batch, 3, "current v_c")
    return v_c, flat_vectors(current[1], batch, 3, "current v_c_dot"), True


def lhs(
    params: UVMSParams,
    state: Array,
    v: Array | None = None,
    a: Array | None = None,
    current: tuple[ArrayLike, ArrayLike] | None = None,
    theta: Array | None = None,
    structure: str = "full",
) -> Array:
    """Inverse dynamics ``M(q) a + C(q, zeta) v + D v + g`` ``(..., 6 + n)`` (N, N m).

    ``v`` defaults to the state's ``zeta``, ``a`` to zero. ``current = (v_c, v_c_dot)``
    (NED, m/s, m/s^2) puts the hydrodynamic terms on relative velocities [B 95].
    ``theta`` (``theta_size(params, structure)``) replaces the true parameters; the
    result is linear in it: ``lhs(theta) == regressor(...) @ theta``.
    """
    xs, batch = flat_states(params, state)
    nd, n = params.n_dof, params.n_links
    vs = kernel_array(UVMSState(xs, n).zeta) if v is None else flat_vectors(v, batch, nd, "v")
    acc = flat_vectors(a, batch, nd, "a")
    if theta is None:
        terms = true_terms(params)
    else:
        full = _body_theta_full(theta, params.n_bodies, structure)
        if full.ndim != 2:
            raise ValueError("theta: lhs takes one parameter vector (use regressor for batches)")
        terms = _terms(full[:, None, :])
    vc, vcd, has_c = flat_current(current, batch)
    out = np.empty((xs.shape[0], nd))
    K.lhs_batch(xs, n, layout(params), geometry(params), vs, acc, a is not None, vc, vcd, has_c, terms, out)
    return out.reshape(*batch, nd)


def lhs_per_model(models: list[UVMSParams], state: ArrayLike, v: ArrayLike, a: ArrayLike,
                  sets: ArrayLike | None = None, terms: Terms | None = None) -> Array:  # fmt: skip
    """:func:`lhs` without current of every row ``b`` of ``state (B, 13 + 2 n)``, ``v, a (B, 6 + n)``
    with the model ``models[sets[b]]`` (default ``sets = arange(B)``, one model per row), in one kernel
    call. The models differ in their parameters, not their geometry (a ``ValueError`` otherwise);
    ``terms`` (:func:`stacked_terms` of ``models``) saves restacking them."""
    if not models:
        raise ValueError("lhs_per_model: expected at least one model")
    first = models[0]
    xs, batch = flat_states(first, state)
    rows = np.arange(xs.shape[0]) if sets is None else np.asarray(sets)
    if len(batch) != 1 or rows.shape != (xs.shape[0],) or rows.dtype.kind not in "iu":
        raise ValueError(f"lhs_per_model: expected a (B, S) state and B integer model indices, got {batch}, {rows}")
    if rows.size and (rows.min() < 0 or rows.max() >= len(models)):
        raise ValueError(f"lhs_per_model: model indices must be in [0, {len(models)}), got {rows}")
    nd = first.n_dof
    vs, acc = flat_vectors(v, batch, nd, "v"), flat_vectors(a, batch, nd, "a")
    terms = stacked_terms(models) if terms is None else terms
    out = np.empty((xs.shape[0], nd))
    K.lhs_sets_batch(xs, first.n_links, layout(first), geometry(first), vs, acc, kernel_array(rows, dtype=np.int64),
                     terms, out)  # fmt: skip
    return out


def stacked_terms(models: list[UVMSParams]) -> Terms:
    """The kernels' parameter arrays of several models, model ``i`` as parameter set ``i``."""
    geom = geometry(models[0])
    for m in models:
        if m.n_links != models[0].n_links or not np.array_equal(geometry(m), geom):
            raise ValueError("lhs_per_model: the models must share the arm's geometry and number of links")
    parts = [true_terms(m) for m in models]
    return tuple(kernel_array(np.concatenate([t[k] for t in parts], axis=1)) for k in range(5))  # type: ignore[return-value]


def _regressor(params, state, v, a, structure, current, still, blockdiag) -> Array:
    xs, batch = flat_states(params, state)
    nd, n = params.n_dof, params.n_links
    vs, acc = flat_vectors(v, batch, nd, "v"), flat_vectors(a, batch, nd, "a")
    vc, vcd, has_c = flat_current(current, batch)
    unit = unit_terms(structure, params.n_bodies)
    out = np.empty((xs.shape[0], nd, params.n_bodies * unit[0].shape[1]))
    K.regressor_batch(xs, n, layout(params), geometry(params), vs, acc, still, blockdiag, vc, vcd, has_c, unit, out)
    return out.reshape(*batch, nd, out.shape[-1])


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
    return _regressor(params, state, v, a, structure, current, bool(still), False)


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
    those blocks from :func:`regressor` (``still=False`` and ``still=True``), in one kernel
    call. ``current = (v_c, v_c_dot)`` (NED) puts the vehicle block's hydrodynamic terms on
    relative velocities ([B 95]-[B 96], "only the vehicle motion is largely affected"); the arm
    block never sees it.
    """
    return _regressor(params, state, v, a, structure, current, False, True)


def mass_matrix(params: UVMSParams, q: ArrayLike) -> Array:
    """``M(q) = sum_b J_b^T (M_RB,b + M_A,b) J_b`` ``(..., 6 + n, 6 + n)``, symmetric positive definite."""
    q = np.asarray(q)
    n, nd = params.n_links, params.n_dof
    if q.ndim < 1 or q.shape[-1] != n:
        raise ValueError(f"q: expected last axis {n}, got shape {q.shape}")
    qs = kernel_array(q).reshape(-1, n)
    out = np.empty((qs.shape[0], nd, nd))
    K.mass_batch(qs, geometry(params), body_mass(params), out)
    return out.reshape(*q.shape[:-1], nd, nd)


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


def check_inputs(params: UVMSParams, state: ArrayLike, tau: ArrayLike) -> None:
    """The public entry points' checks (before the shapes, which ``flat_states`` checks): real, finite
    states and forces, and a quaternion of non-zero norm (any other norm is normalised)."""
    x, f = real_array(state, "state"), real_array(tau, "tau")
    if not np.isfinite(x).all():
        raise ValueError("state: contains non-finite values")
    if not np.isfinite(f).all():
        raise ValueError("tau: contains non-finite values")
    fits = x.ndim >= 1 and x.shape[-1] == state_size(params.n_links)  # else flat_states names the shape
    if fits and np.any(np.sum(UVMSState.of(params, x).quaternion ** 2, axis=-1) < 1e-12):
        raise ValueError("state: a quaternion of zero norm is no attitude")


def forward_dynamics(
    params: UVMSParams,
    state: Array,
    tau: ArrayLike,
    current: tuple[ArrayLike, ArrayLike] | None = None,
) -> Array:
    """``zeta_dot = M(q)^-1 (tau - lhs(zeta, a=0))`` ``(..., 6 + n)`` (Cholesky solve in the kernel; inputs
    checked as :func:`check_inputs` says)."""
    check_inputs(params, state, tau)
    deriv, batch = state_rates(params, state, tau, current)
    return UVMSState(deriv, params.n_links).zeta.reshape(*batch, params.n_dof)


def state_rates(
    params: UVMSParams, state: ArrayLike, tau: ArrayLike, current: tuple[ArrayLike, ArrayLike] | None
) -> tuple[Array, tuple[int, ...]]:
    """Flat ``d state/dt (B, 13 + 2 n)`` (forward dynamics plus kinematics) and the batch shape."""
    xs, batch = flat_states(params, state)
    taus = flat_vectors(tau, batch, params.n_dof, "tau")
    vc, vcd, has_c = flat_current(current, batch)
    out = np.empty_like(xs)
    K.derivative_batch(xs, params.n_links, layout(params), geometry(params), taus, vc, vcd, has_c,
                       true_terms(params), body_mass(params), out)  # fmt: skip
    return out, batch
