"""Vehicle rigid-body and hydrodynamic model, written once and linear in ``theta``.

The left-hand side of [A 2], [B 14] with the ocean current acting on the hydrodynamic
terms through the relative velocity ([B 95], ``MATH.md`` section 2)::

    lhs = M_RB a + C_RB(nu) v + M_A a_h + C_A(nu_h) v_h + D(nu_h) v_h + g(eta)

The *plant* evaluates it at ``(nu, v, a) = (nu, nu, nu_dot)`` and
``(nu_h, v_h, a_h) = (nu_r, nu_r, nu_r_dot)`` with ``nu_r = nu - nu_c``; a *controller*
evaluates the regressor form of [A 22] at ``(nu, nu_ref, nu_ref_dot)`` for both groups
(it does not know the current). Coriolis matrices come from the mass matrices with the
standard parametrisation ``C(M, nu) = [[0, -S(a)], [-S(a), -S(b)]]``, ``[a; b] = M nu``,
skew-symmetric for any symmetric ``M`` [A Property 2]. Damping is
``D(nu) = diag(d_lin) + diag(d_quad) diag(|nu|)`` [A Property 3]. Restoring forces are
``g = -[(W - B) k; (W r_g - B r_b) x k]`` with ``k = R^T e_z`` the down axis in the
body frame.

Every term is linear in the parameter vector ``theta`` (``THETA_LAYOUT``, 58 entries,
"full" structure)::

    theta = [vech(M_RB) (21), vech(M_A) (21), d_lin (6), d_quad (6), W - B, W r_g - B r_b (3)]

``vech`` lists the upper triangle row by row. :func:`lhs_cf` is the one implementation;
the regressor ``Y`` is the same function evaluated at the unit parameter vectors
(``Y[..., k] = lhs(theta = e_k)``), so ``Y @ theta == lhs`` holds by construction and is
tested. The "paper" structure (20 entries, [B 89]: the six diagonal entries of
``M = M_RB + M_A``, six linear and six quadratic damping coefficients, ``W - B`` and
``z_g W - z_b B``) is a linear map ``theta_full = P theta_paper`` onto the full vector,
exact for models with diagonal ``M`` and ``r_b`` on the z-axis and no current.

Layout. The hot kernels work on *component-first* arrays: a batch of ``M`` 6-vectors is
``(6, M)``, so every arithmetic operation runs over a contiguous row of length ``M``
(fast for ``M = 4`` and ``M = 4096`` alike). The public functions take the usual
batch-last arrays ``(..., 6)`` and convert.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from .rotations import cross_cf, down_axis_cf, skew

Array = NDArray[np.float64]

_TRIU = np.triu_indices(6)
#: Number of entries of ``vech`` of a symmetric 6x6 matrix.
N_VECH = 21
#: Slices of the full parameter vector.
THETA_LAYOUT: dict[str, slice] = {
    "rigid_body_mass": slice(0, 21),
    "added_mass": slice(21, 42),
    "damping_linear": slice(42, 48),
    "damping_quadratic": slice(48, 54),
    "net_weight": slice(54, 55),
    "restoring_moment_arm": slice(55, 58),
}
THETA_SIZE = 58
#: The paper structure of [B 89]. ``MATH.md`` counts 19 but lists 20 entries
#: (6 inertia, 6 + 6 damping, ``W - B``, ``z_g W - z_b B``); all 20 are kept.
PAPER_THETA_SIZE = 20
STRUCTURES = ("full", "paper")


class ModelTerms(NamedTuple):
    """The model's parameters arranged for :func:`lhs_cf`; every field is linear in ``theta``.

    Component-first with one singleton "sample" axis, then optional parameter-batch axes
    ``P`` (e.g. the ``K`` unit vectors that build the regressor): ``m_rb, m_a (6, 6, *P)``
    (``(6, 6)`` for one model), ``d_lin, d_quad (6, 1, *P)`` and the restoring matrix
    ``restoring (6, 3, *P)`` (``(6, 3)`` for one model) with ``g = restoring @ k``:
    ``-[(W - B) I3; S(W r_g - B r_b)]`` (N, N m).
    """

    m_rb: Array
    m_a: Array
    d_lin: Array
    d_quad: Array
    restoring: Array


def vech(a: Array) -> Array:
    """Upper triangle of symmetric ``(..., 6, 6)`` matrices, row by row -> ``(..., 21)``."""
    return a[..., _TRIU[0], _TRIU[1]]


def unvech(v: Array) -> Array:
    """Inverse of :func:`vech`: ``(..., 21)`` -> symmetric ``(..., 6, 6)``."""
    out = np.zeros((*v.shape[:-1], 6, 6))
    out[..., _TRIU[0], _TRIU[1]] = v
    out[..., _TRIU[1], _TRIU[0]] = v
    return out


def unpack_theta(theta: Array) -> ModelTerms:
    """Full parameter vector(s) ``(*P, 58)`` -> :class:`ModelTerms` with batch axes ``P``."""
    theta = np.asarray(theta, dtype=float)
    if theta.shape[-1] != THETA_SIZE:
        raise ValueError(f"theta: expected last axis {THETA_SIZE}, got shape {theta.shape}")
    lay = THETA_LAYOUT

    def first(a: Array, sample_axis: bool = True) -> Array:
        a = np.moveaxis(a, -1, 0)
        return a[:, None] if sample_axis else a

    def mat(a: Array) -> Array:
        m = np.moveaxis(np.moveaxis(unvech(a), -1, 0), -1, 0)  # (6, 6, *P)
        return m if m.ndim == 2 else m[:, :, None]

    net = theta[..., 54]
    arm = theta[..., lay["restoring_moment_arm"]]
    g = np.zeros((*theta.shape[:-1], 6, 3))
    g[..., [0, 1, 2], [0, 1, 2]] = -net[..., None]
    g[..., 3:, :] = skew(-arm)
    g = np.moveaxis(np.moveaxis(g, -1, 0), -1, 0)  # (6, 3, *P)
    return ModelTerms(
        m_rb=mat(theta[..., lay["rigid_body_mass"]]),
        m_a=mat(theta[..., lay["added_mass"]]),
        d_lin=first(theta[..., lay["damping_linear"]]),
        d_quad=first(theta[..., lay["damping_quadratic"]]),
        restoring=g if g.ndim == 2 else g[:, :, None],
    )


def model_terms(params) -> ModelTerms:  # params: VehicleParams (import cycle avoided)
    """The true :class:`ModelTerms` of a :class:`~shoal.envs.physics.params.VehicleParams`."""
    return unpack_theta(theta_from_params(params, "full"))


def theta_from_params(params, structure: str = "full") -> Array:
    """True parameter vector of a vehicle in ``structure``'s layout."""
    structure_map(structure)
    if structure == "full":
        return np.concatenate(
            (
                vech(np.asarray(params.rigid_body_mass)),
                vech(np.asarray(params.added_mass)),
                params.damping_linear,
                params.damping_quadratic,
                [params.weight - params.buoyancy],
                params.weight * params.r_g - params.buoyancy * params.r_b,
            )
        )
    if not params.is_paper_structure:
        raise ValueError(
            f"vehicle {params.name!r}: the paper's parameter structure needs a diagonal "
            "mass matrix, r_g = 0 and r_b on the z-axis; use structure='full'"
        )
    return np.concatenate(
        (
            np.diag(params.mass_matrix),
            params.damping_linear,
            params.damping_quadratic,
            [
                params.weight - params.buoyancy,
                params.weight * params.r_g[2] - params.buoyancy * params.r_b[2],
            ],
        )
    )


def _build_paper_map() -> Array:
    """``P (58, 20)`` with ``theta_full = P theta_paper`` (mass entries mapped onto ``M_RB``)."""
    p = np.zeros((THETA_SIZE, PAPER_THETA_SIZE))
    for i in range(6):
        pos = int(np.flatnonzero((_TRIU[0] == i) & (_TRIU[1] == i))[0])
        p[pos, i] = 1.0
        p[42 + i, 6 + i] = 1.0
        p[48 + i, 12 + i] = 1.0
    p[54, 18] = 1.0
    p[57, 19] = 1.0
    return p


_PAPER_MAP = _build_paper_map()

#: Paper structure: entries of the paper vector ([B 89]) in order.
PAPER_THETA_NAMES = (
    *(f"M_{i}{i}" for i in range(6)),
    *(f"d_lin_{i}" for i in range(6)),
    *(f"d_quad_{i}" for i in range(6)),
    "W-B",
    "z_gW-z_bB",
)


def structure_map(structure: str) -> Array | None:
    """``P`` with ``theta_full = P theta_structure``; ``None`` for the full structure."""
    if structure == "full":
        return None
    if structure == "paper":
        return _PAPER_MAP
    raise ValueError(f"structure: expected one of {STRUCTURES}, got {structure!r}")


def theta_size(structure: str) -> int:
    """Number of parameters of a structure."""
    p = structure_map(structure)
    return THETA_SIZE if p is None else p.shape[1]


# ------------------------------------------------------------------ kernels (component-first)
def matvec6_cf(m: Array, v: Array) -> Array:
    """``m v`` for ``m (n, n_in, *P)`` and component-first ``v (n_in, ...)``."""
    if m.ndim == 2:
        return (m @ v.reshape(v.shape[0], -1)).reshape(m.shape[0], *v.shape[1:])
    return np.einsum("ij...,j...->i...", m, v)


def spatial_cross_cf(v: Array, h: Array) -> Array:
    """``[v2 x h1; v1 x h1 + v2 x h2]``: with ``h = M nu`` this is ``C(M, nu) v``."""
    v0, v1, v2, v3, v4, v5 = v
    h0, h1, h2, h3, h4, h5 = h
    out = np.empty(np.broadcast_shapes(v.shape, h.shape))
    out[0] = v4 * h2 - v5 * h1
    out[1] = v5 * h0 - v3 * h2
    out[2] = v3 * h1 - v4 * h0
    out[3] = v1 * h2 - v2 * h1 + v4 * h5 - v5 * h4
    out[4] = v2 * h0 - v0 * h2 + v5 * h3 - v3 * h5
    out[5] = v0 * h1 - v1 * h0 + v3 * h4 - v4 * h3
    return out


def restoring_cf(terms: ModelTerms, k: Array) -> Array:
    """``g(eta) = -[(W - B) k; (W r_g - B r_b) x k]`` with ``k = R^T e_z`` ``(3, ...)``."""
    return matvec6_cf(terms.restoring, k)


def lhs_cf(
    terms: ModelTerms,
    k: Array,
    nu: Array,
    v: Array,
    a: Array | None,
    nu_h: Array,
    v_h: Array,
    a_h: Array | None,
) -> Array:
    """``M_RB a + C_RB(nu) v + M_A a_h + C_A(nu_h) v_h + D(nu_h) v_h + g`` (N, N m).

    Component-first: ``k (3, ...)`` is ``R^T e_z``, the inertial down axis in the body
    frame; ``nu, v, a`` are the body velocity in ``C_RB``, the velocity it multiplies and
    the acceleration multiplying ``M_RB`` (``None`` for zero); ``nu_h, v_h, a_h`` the same
    for the hydrodynamic (added-mass and damping) terms. Returns ``(6, ...)``.
    """
    if nu_h is nu and v_h is v:
        # C is linear in M: one Coriolis term for M_RB + M_A when both see the same velocity.
        out = spatial_cross_cf(v, matvec6_cf(terms.m_rb + terms.m_a, nu))
    else:
        out = spatial_cross_cf(v, matvec6_cf(terms.m_rb, nu))
        out += spatial_cross_cf(v_h, matvec6_cf(terms.m_a, nu_h))
    damping = terms.d_quad * np.abs(nu_h)
    damping += terms.d_lin
    damping *= v_h
    out += damping
    out += restoring_cf(terms, k)
    if a is not None:
        out += matvec6_cf(terms.m_rb, a)
    if a_h is not None:
        out += matvec6_cf(terms.m_a, a_h)
    return out


# ------------------------------------------------------------------ batch-last public API
def _flat_first(x: Array, size: int, name: str) -> Array:
    x = np.asarray(x, dtype=float)
    if x.shape[-1] != size:
        raise ValueError(f"{name}: expected last axis {size}, got shape {x.shape}")
    return x.reshape(-1, size).T


def lhs(
    terms: ModelTerms,
    k: Array,
    nu: Array,
    v: Array,
    a: Array | None,
    nu_h: Array | None = None,
    v_h: Array | None = None,
    a_h: Array | None = None,
) -> Array:
    """Batch-last :func:`lhs_cf`: vectors ``(..., 6)``, ``k (..., 3)``; returns ``(..., 6)``.

    ``nu_h, v_h, a_h`` default to ``nu, v, a`` (no current), each on its own: with a current give
    ``a_h`` too (``-[v_c_dot_b; 0]``, or zeros for a steady one), or ``M_A a`` is what it adds.
    """
    shape = np.broadcast_shapes(*(np.shape(x)[:-1] for x in (k, nu, v)))
    kf = _flat_first(np.broadcast_to(k, (*shape, 3)), 3, "k")
    nuf = _flat_first(np.broadcast_to(nu, (*shape, 6)), 6, "nu")
    vf = _flat_first(np.broadcast_to(v, (*shape, 6)), 6, "v")
    af = None if a is None else _flat_first(np.broadcast_to(a, (*shape, 6)), 6, "a")
    nuhf = nuf if nu_h is None else _flat_first(np.broadcast_to(nu_h, (*shape, 6)), 6, "nu_h")
    vhf = vf if v_h is None else _flat_first(np.broadcast_to(v_h, (*shape, 6)), 6, "v_h")
    ahf = af if a_h is None else _flat_first(np.broadcast_to(a_h, (*shape, 6)), 6, "a_h")
    out = lhs_cf(terms, kf, nuf, vf, af, nuhf, vhf, ahf)
    return out.T.reshape(*shape, 6)


def _unit_terms(structure: str) -> ModelTerms:
    p = structure_map(structure)
    return unpack_theta(np.eye(THETA_SIZE) if p is None else p.T)


_UNIT_TERMS = {s: _unit_terms(s) for s in STRUCTURES}


def regressor_terms(k: Array, nu: Array, v: Array, a: Array, structure: str = "full") -> Array:
    """Regressor ``Y (..., 6, K)`` of [A 22]: ``Y theta = M a + C(nu) v + D(nu) v + g``.

    Evaluated by calling :func:`lhs_cf` at the unit parameter vectors, so it is never a
    second derivation of the model.
    """
    if structure not in _UNIT_TERMS:
        raise ValueError(f"structure: expected one of {STRUCTURES}, got {structure!r}")
    shape = np.broadcast_shapes(*(np.shape(x)[:-1] for x in (k, nu, v, a)))
    kf, nuf, vf, af = (
        _flat_first(np.broadcast_to(x, (*shape, n)), n, name)[..., None]
        for x, n, name in ((k, 3, "k"), (nu, 6, "nu"), (v, 6, "nu_ref"), (a, 6, "nu_ref_dot"))
    )
    y = lhs_cf(_UNIT_TERMS[structure], kf, nuf, vf, af, nuf, vf, af)  # (6, M, K)
    return np.moveaxis(y, 0, 1).reshape(*shape, 6, y.shape[-1])


def regressor(state, nu_ref: Array, nu_ref_dot: Array, structure: str = "full") -> Array:
    """``Y(eta, nu, nu_ref, nu_ref_dot) (..., 6, K)`` for a :class:`VehicleState`."""
    k = np.moveaxis(down_axis_cf(np.moveaxis(state.quaternion, -1, 0)), 0, -1)
    return regressor_terms(k, state.velocity, nu_ref, nu_ref_dot, structure)


def coriolis_matrix(m: Array, nu: Array) -> Array:
    """``C(M, nu) (..., 6, 6)`` for one symmetric ``M (6, 6)``; skew-symmetric [A Property 2].

    Built column by column from :func:`spatial_cross_cf` (``C e_j``), not derived again.
    """
    nu = np.asarray(nu, dtype=float)
    nuf = _flat_first(nu, 6, "nu")
    h = matvec6_cf(np.asarray(m, dtype=float), nuf)
    eye = np.eye(6)[:, :, None]  # (6 components, 6 columns, 1)
    cols = spatial_cross_cf(np.broadcast_to(eye, (6, 6, nuf.shape[1])), h[:, None, :])
    return np.moveaxis(cols, -1, 0).reshape(*nu.shape[:-1], 6, 6)


def body_current_cf(
    e: Array, omega: Array, v_c: Array, v_c_dot: Array, rot: Array
) -> tuple[Array, Array]:
    """Body-frame current ``R^T v_c`` and its derivative ``-omega x R^T v_c + R^T v_c_dot``.

    Component-first: ``rot (3, 3, ...)`` is ``R(e)``; ``v_c, v_c_dot (3, ...)`` in NED.
    """
    vc_b = np.stack(
        [rot[0, i] * v_c[0] + rot[1, i] * v_c[1] + rot[2, i] * v_c[2] for i in range(3)]
    )
    vcd_b = np.stack(
        [rot[0, i] * v_c_dot[0] + rot[1, i] * v_c_dot[1] + rot[2, i] * v_c_dot[2] for i in range(3)]
    )
    return vc_b, vcd_b - cross_cf(omega, vc_b)
