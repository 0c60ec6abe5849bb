"""Body-frame spatial-velocity Jacobians of the UVMS bodies (vehicle and links) and their rates.

``V_b = J_b(q) zeta`` for every body ``b`` (``J_vehicle = [I6 0]``; link ``i`` at its centre
in its own frame, frames as in :mod:`.arm`), and ``J_b_dot``: the kinematics every model
evaluation of :mod:`.uvms_dynamics` starts from. Units: SI.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .uvms_params import UVMSParams

Array = NDArray[np.float64]

__all__ = ["body_jacobians", "link_jacobians"]


_COEF: dict[int, Array] = {}


def _centre_coefficients(n: int) -> Array:
    """``coef[i, j, k]``: weight of ``L w_k`` in ``d c_i / d q_j`` (1 for ``j <= k < i``, 1/2 for ``k = i >= j``)."""
    if n not in _COEF:
        c = np.zeros((n, n, n))
        for i in range(n):
            for j in range(i + 1):
                c[i, j, j:i] = 1.0
                c[i, j, i] = 0.5
        _COEF[n] = c
    return _COEF[n]


class _JacPlan(NamedTuple):
    """Constant maps of the fused body-Jacobian evaluation of one arm (cached per ``params``).

    Every entry of the link blocks of ``J`` and ``J_dot`` is linear in a per-link feature
    vector (:func:`link_jacobians`), so both come out of one batched product
    ``features (B, n, 1, F) @ weights (n, F, 2 * 6 * (6 + n))``.
    """

    n: int
    nd: int
    upper: Array  # (n, n): x @ upper = cumulative sums
    centre: Array  # (n, n): L (k < i) + L/2 (k == i), so x @ centre = L (cumsum - x/2)
    weights: Array  # (n, F, 12 (6 + n))
    vehicle: Array  # (6, 6 + n) J of the vehicle, [I6 0]


#: Names of the feature products ``p * t`` (index ``5 p + t``) of :func:`link_jacobians`.
_FEAT_P = ("1", "px", "pz", "pdx", "pdz")
_FEAT_T = ("c", "s", "cd", "sd", "1")


def _jac_plan(params: UVMSParams) -> _JacPlan:
    """Build (once per ``params``) the weights of :func:`link_jacobians` from the entry formulas."""
    cache = params.__dict__.setdefault("_terms_cache", {})
    plan = cache.get("jac_plan")
    if plan is not None:
        return plan
    n = params.n_links
    nd = 6 + n
    length = params.link_length
    by = params.base_position[1]
    coef = _centre_coefficients(n)
    lower = np.tril(np.ones((n, n)))
    n_feat = 25 + 6 * n
    w = np.zeros((n, n_feat, 2, 6, nd))

    def pt(p: str, t: str) -> int:
        return 5 * _FEAT_P.index(p) + _FEAT_T.index(t)

    sd_, cd_, sdt, cdt, tsd, tcd = (25 + m * n for m in range(6))
    # J (block 0) and J_dot (block 1) entries that do not depend on the link index:
    # (block, row, col, [(weight, p, t), ...]); c = cos theta_i, cd = theta_dot_i cos theta_i, ...
    entries = [
        *((0, r, col, [(sg, "1", t)]) for r, col, sg, t in _ROT_CELLS),
        *((1, r, col, [(sg, "1", t)]) for r, col, sg, t in _ROT_DOT_CELLS),
        (0, 1, 1, [(1.0, "1", "1")]), (0, 4, 4, [(1.0, "1", "1")]),
        (0, 0, 3, [(by, "1", "s")]), (0, 0, 4, [(1.0, "pz", "c"), (-1.0, "px", "s")]), (0, 0, 5, [(-by, "1", "c")]),
        (0, 1, 3, [(-1.0, "pz", "1")]), (0, 1, 5, [(1.0, "px", "1")]),
        (0, 2, 3, [(by, "1", "c")]), (0, 2, 4, [(-1.0, "pz", "s"), (-1.0, "px", "c")]), (0, 2, 5, [(by, "1", "s")]),
        (1, 0, 3, [(by, "1", "cd")]),
        (1, 0, 4, [(1.0, "pdz", "c"), (-1.0, "pdx", "s"), (-1.0, "pz", "sd"), (-1.0, "px", "cd")]),
        (1, 0, 5, [(by, "1", "sd")]), (1, 1, 3, [(-1.0, "pdz", "1")]), (1, 1, 5, [(1.0, "pdx", "1")]),
        (1, 2, 3, [(-by, "1", "sd")]),
        (1, 2, 4, [(-1.0, "pdz", "s"), (-1.0, "pdx", "c"), (-1.0, "pz", "cd"), (1.0, "px", "sd")]),
        (1, 2, 5, [(by, "1", "cd")]),
    ]  # fmt: skip
    for blk, r, col, terms in entries:
        for weight, p, t in terms:
            w[:, pt(p, t), blk, r, col] += weight
    for i in range(n):
        w[i, pt("1", "1"), 0, 4, 6:] = -lower[i]  # omega_i . e_y = omega_y - theta_dot_i
        for j in range(n):
            for k in range(n):
                lc = length * coef[i, j, k]
                w[i, sd_ + k, 0, 0, 6 + j] += lc  # u_i . dc_i/dq_j = L sum coef sin(th_i - th_k)
                w[i, cd_ + k, 0, 2, 6 + j] += lc  # w_i . dc_i/dq_j = L sum coef cos(th_i - th_k)
                w[i, tcd + k, 1, 0, 6 + j] += lc  # d/dt: th_dot_i (w.dc) - L sum coef th_dot_k cos
                w[i, cdt + k, 1, 0, 6 + j] -= lc
                w[i, sdt + k, 1, 2, 6 + j] += lc  # d/dt: -th_dot_i (u.dc) + L sum coef th_dot_k sin
                w[i, tsd + k, 1, 2, 6 + j] -= lc
    upper = np.triu(np.ones((n, n)))
    centre = length * (np.triu(np.ones((n, n)), 1) + 0.5 * np.eye(n))
    vehicle = np.zeros((6, nd))
    vehicle[:, :6] = np.eye(6)
    plan = _JacPlan(n, nd, upper, centre, w.reshape(n, n_feat, 2 * 6 * nd), vehicle)
    cache["jac_plan"] = plan
    return plan


# Rows of R_i^T are u_i = (c, 0, s), e_y, w_i = (-s, 0, c), in the linear (rows 0-2, cols 0-2)
# and angular (rows 3-5, cols 3-5) blocks; d/dt R_i^T = theta_dot_i [w_i; 0; -u_i].
_ROT_CELLS = tuple(
    (r0 + r, r0 + col, sg, t)
    for r0 in (0, 3)
    for r, col, sg, t in ((0, 0, 1.0, "c"), (0, 2, 1.0, "s"), (2, 0, -1.0, "s"), (2, 2, 1.0, "c"))
)
_ROT_DOT_CELLS = tuple(
    (r0 + r, r0 + col, sg, t)
    for r0 in (0, 3)
    for r, col, sg, t in ((0, 0, -1.0, "sd"), (0, 2, 1.0, "cd"), (2, 0, -1.0, "cd"), (2, 2, -1.0, "sd"))
)


#: ``[cen_c, cen_s, cen_cd, cen_sd] @ _PVEC_MAP = [px - bx, pz - bz, pdx, pdz]`` (pdx = -cen_sd, pdz = cen_cd).
_PVEC_MAP = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0], [0, 0, 0, 1.0], [0, 0, -1.0, 0]])


def link_jacobians(params: UVMSParams, q: Array, qd: Array) -> tuple[Array, Array, Array, Array]:
    """Fused body Jacobians for flat ``q, qd (B, n)``: ``(J, J_dot, cos theta, sin theta)``.

    Link ``i``'s blocks are written out from ``theta_i``, the link centre ``p_i = (px, by, pz)``
    and its rate ``(pdx, 0, pdz)``: rows of ``R_i^T`` are ``u_i, e_y, w_i``, ``-R_i^T S(p_i)``
    has rows ``p_i x u_i, p_i x e_y, p_i x w_i``, ``d u_i/dt = theta_dot_i w_i``,
    ``d w_i/dt = -theta_dot_i u_i``, and ``R_i^T dc_i/dq_j`` has components
    ``L sum_k coef[i, j, k] (sin, 0, cos)(theta_i - theta_k)``. Every entry is linear in the
    features ``[p (x) t (25), sin/cos(theta_i - theta_k), ... times theta_dot (6 n)]``, so the
    blocks are one batched product with the weights of :func:`_jac_plan`: about twenty numpy
    calls however many links (the hot path of every model evaluation).
    """
    plan = _jac_plan(params)
    n, nd = plan.n, plan.nd
    flat = q.shape[0]
    bx, _, bz = params.base_position
    th = q @ plan.upper
    td = qd @ plan.upper  # theta_dot_i
    ct = np.empty((flat, 4, n))  # rows c, s, cd, sd (cd = theta_dot cos theta, ...)
    c, s, cd, sd = ct[:, 0], ct[:, 1], ct[:, 2], ct[:, 3]
    np.cos(th, out=c)
    np.sin(th, out=s)
    np.multiply(c, td, out=cd)
    np.multiply(s, td, out=sd)
    cen = ct @ plan.centre  # L (cumsum - x/2) of c, s, cd, sd
    pvec = np.empty((flat, n, 5))  # 1, px, pz, pdx, pdz
    pvec[..., 0] = 1.0
    pvec[..., 1:] = cen.transpose(0, 2, 1) @ _PVEC_MAP
    pvec[..., 1] += bx
    pvec[..., 2] += bz
    tvec = np.empty((flat, n, 5))  # c, s, cd, sd, 1
    tvec[..., :4] = ct.transpose(0, 2, 1)
    tvec[..., 4] = 1.0
    diff = th[:, :, None] - th[:, None, :]
    sdf, cdf = np.sin(diff), np.cos(diff)  # (B, n_i, n_k)
    tdk = td[:, None, :]
    tdi = td[:, :, None]
    feats = np.concatenate(
        ((pvec[..., :, None] * tvec[..., None, :]).reshape(flat, n, 25), sdf, cdf, sdf * tdk, cdf * tdk,
         sdf * tdi, cdf * tdi),
        axis=-1,
    )  # fmt: skip
    blocks = (feats[:, :, None, :] @ plan.weights).reshape(flat, n, 2, 6, nd)
    jac = np.empty((flat, 1 + n, 6, nd))
    jac[:, 0] = plan.vehicle
    jac[:, 1:] = blocks[:, :, 0]
    jdot = np.zeros((flat, 1 + n, 6, nd))
    jdot[:, 1:] = blocks[:, :, 1]
    return jac, jdot, c, s


def body_jacobians(params: UVMSParams, q: ArrayLike, q_dot: ArrayLike | None = None) -> tuple[Array, Array | None]:
    """Body-frame spatial-velocity Jacobians ``V_b = J_b(q) zeta`` and their derivatives.

    Returns ``J (..., 1 + n, 6, 6 + n)`` (body 0 the vehicle, ``[I6 0]``; body ``1 + i``
    link ``i`` at its centre in its own frame) and ``J_dot = sum_k dJ/dq_k q_dot_k`` (same
    shape, ``None`` without ``q_dot``). For link ``i`` with centre ``c_i`` and
    ``R_i^T`` (rows ``u_i, e_y, w_i``)::

        v_i = R_i^T (v + omega x c_i + dc_i/dq q_dot),   omega_i = R_i^T omega - theta_dot_i e_y.
    """
    q = np.asarray(q, dtype=float)
    n = params.n_links
    if q.shape[-1] != n:
        raise ValueError(f"q: expected last axis {n}, got shape {q.shape}")
    batch = q.shape[:-1]
    flat = int(np.prod(batch, dtype=int))
    qd = np.zeros(q.shape) if q_dot is None else np.broadcast_to(np.asarray(q_dot, dtype=float), q.shape)
    jac, jdot, _, _ = link_jacobians(params, q.reshape(flat, n), qd.reshape(flat, n))
    shape = (*batch, 1 + n, 6, 6 + n)
    return jac.reshape(shape), None if q_dot is None else jdot.reshape(shape)
