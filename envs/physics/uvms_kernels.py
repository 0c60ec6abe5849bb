"""Compiled (numba) kernels of the coupled UVMS model: the model written once, per environment.

Every function here works on one environment with fixed-size small arrays (``n`` links,
``nb = 1 + n`` bodies, ``nd = 6 + n`` generalised coordinates); the batch entry points of
:mod:`.uvms_batch_kernels` loop over the environments of a batch, so environment ``b`` of a batch
runs exactly the arithmetic of a lone environment (bit for bit). The numpy-facing wrappers with
validation are in :mod:`.uvms_dynamics`, :mod:`.uvms_jacobians` and :mod:`.uvms_plant`.

Model (``MATH.md`` section 6, frames as in :mod:`.arm`): body ``b`` has the body-frame spatial
velocity ``V_b = J_b(q) zeta`` (:func:`link_kinematics`) and obeys Kirchhoff's equations in its
own frame (:func:`body_wrench`: rigid body plus added mass, the Coriolis parametrisation
``C(M, nu)``, linear plus quadratic damping, restoring forces, hydrodynamic terms on the velocity
relative to the current [B 95]); the generalised force is ``sum_b J_b^T f_b`` (Kane). The
regressor is the same :func:`body_wrench` at the unit parameter vectors (:func:`env_regressor`).
Per-body parameters are given as arrays ``(nb, P, ...)`` (``P`` parameter sets: 1 for a model,
``K`` unit vectors for the regressor) built by :mod:`.uvms_dynamics` from the parameter layout of
:mod:`.dynamics`. Units: SI. ``cache=True``: compiled once per machine into ``__pycache__``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .rotations import fill_rotation
from .uvms_link_kernels import JIT_OPTIONS, link_kinematics

#: Small helpers called per body and parameter set are inlined at numba's level: a call that passes
#: array views costs reference-count updates, more than the arithmetic of a 6-vector (inlining the
#: per-environment functions too made the first compile 4x longer for no measurable gain).
_INLINE = {**JIT_OPTIONS, "inline": "always"}


_fill_rotation = njit(**_INLINE)(fill_rotation)


@njit(**JIT_OPTIONS)
def quat_rotation(e, rot):
    """``R(e)`` (vehicle -> NED) of a unit quaternion ``e (4,)`` (scalar first) into ``rot (3, 3)``:
    :func:`.rotations.fill_rotation`, compiled."""
    _fill_rotation(e[0], e[1], e[2], e[3], rot)


@njit(**_INLINE)
def _mv6(m, b, p, src, srow, dst, drow, dcol, acc):
    """``dst[drow, dcol:dcol + 6] (+)= m[b, p] src[srow, :6]`` for ``m (nb, P, 6, 6)`` (``acc``: accumulate).
    Dense, without a test per entry: the test cost more than the product (dropping it made a UVMS
    control period 7-17 % faster, measured), and a zero entry adds an exact zero to a sum that starts
    at ``+0.0``, so the results are those of skipping it, bit for bit (for finite inputs). Rows and
    columns are addressed by index, never through views: in a compiled loop a view costs more than the
    arithmetic of a 6-vector."""
    for r in range(6):
        s = 0.0
        for c in range(6):
            s += m[b, p, r, c] * src[srow, c]
        dst[drow, dcol + r] = dst[drow, dcol + r] + s if acc else s


@njit(**_INLINE)
def _spatial_cross_add(w, vrow, hcol, orow):
    """``w[orow, :6] += [v2 x h1; v1 x h1 + v2 x h2]`` with ``v = w[vrow, :6]``, ``h = w[orow, hcol:hcol + 6]``:
    with ``h = M nu`` this is ``C(M, nu) v``."""
    v0, v1, v2, v3, v4, v5 = w[vrow, 0], w[vrow, 1], w[vrow, 2], w[vrow, 3], w[vrow, 4], w[vrow, 5]
    h0, h1, h2 = w[orow, hcol], w[orow, hcol + 1], w[orow, hcol + 2]
    h3, h4, h5 = w[orow, hcol + 3], w[orow, hcol + 4], w[orow, hcol + 5]
    w[orow, 0] += v4 * h2 - v5 * h1
    w[orow, 1] += v5 * h0 - v3 * h2
    w[orow, 2] += v3 * h1 - v4 * h0
    w[orow, 3] += v1 * h2 - v2 * h1 + v4 * h5 - v5 * h4
    w[orow, 4] += v2 * h0 - v0 * h2 + v5 * h3 - v3 * h5
    w[orow, 5] += v0 * h1 - v1 * h0 + v3 * h4 - v4 * h3


#: Rows of the per-body work array ``bw (10, 12)`` (:func:`body_inputs`, :func:`body_wrench_at`).
VEL, VV, ACC, NU_H, V_H, A_H, TMP, CUR, CUR_DOT, WRENCH = range(10)


@njit(**_INLINE)
def body_wrench_at(m_rb, m_a, d_lin, d_quad, restoring, b, p, kb, bw):
    """Body ``b``'s Kirchhoff wrench ``(6,)`` in its frame (N, N m) [A 2], [B 14], [B 95] for parameter
    set ``p`` (arrays ``(nb, P, ...)``), into ``bw[WRENCH, :6]``::

        M_RB a + C_RB(nu) v + M_A a_h + C_A(nu_h) v_h + D(nu_h) v_h + g,
        D(nu_h) = diag(d_lin) + diag(d_quad) diag(|nu_h|),   g = restoring k,

    ``nu, v, a, nu_h, v_h, a_h`` the rows ``VEL ... A_H`` of ``bw`` (:func:`body_inputs`; ``*_h`` relative
    to the current), ``k = kb[b] = R_b^T e_z`` (inertial down axis in the body frame), ``restoring
    (6, 3)`` ``-[(W - B) I3; S(W r_g - B r_b)]``. ``bw[WRENCH, 6:12]`` is work space."""
    for r in range(6):
        bw[WRENCH, r] = 0.0
    _mv6(m_rb, b, p, bw, VEL, bw, WRENCH, 6, False)
    _spatial_cross_add(bw, VV, 6, WRENCH)
    _mv6(m_a, b, p, bw, NU_H, bw, WRENCH, 6, False)
    _spatial_cross_add(bw, V_H, 6, WRENCH)
    k0, k1, k2 = kb[b, 0], kb[b, 1], kb[b, 2]
    for r in range(6):
        bw[WRENCH, r] += (d_lin[b, p, r] + d_quad[b, p, r] * abs(bw[NU_H, r])) * bw[V_H, r]
        bw[WRENCH, r] += restoring[b, p, r, 0] * k0 + restoring[b, p, r, 1] * k1 + restoring[b, p, r, 2] * k2
    _mv6(m_rb, b, p, bw, ACC, bw, WRENCH, 0, True)
    _mv6(m_a, b, p, bw, A_H, bw, WRENCH, 0, True)


@njit(**JIT_OPTIONS)
def body_wrench(m_rb, m_a, d_lin, d_quad, restoring, k, nu, v, a, nu_h, v_h, a_h, out):
    """:func:`body_wrench_at` for one body's arrays (``m_rb, m_a (6, 6)``, ``d_lin, d_quad (6,)``,
    ``restoring (6, 3)``, ``k (3,)``) and velocity vectors ``(6,)``: the wrench into ``out[:6]``
    (``out`` has 12 entries). For tests and one-off use; the model's loops call :func:`body_wrench_at`."""
    bw = np.zeros((10, 12))
    for r in range(6):
        bw[VEL, r], bw[VV, r], bw[ACC, r] = nu[r], v[r], a[r]
        bw[NU_H, r], bw[V_H, r], bw[A_H, r] = nu_h[r], v_h[r], a_h[r]
    kb = np.empty((1, 3))
    kb[0, :] = k
    body_wrench_at(m_rb.reshape(1, 1, 6, 6), m_a.reshape(1, 1, 6, 6), d_lin.reshape(1, 1, 6), d_quad.reshape(1, 1, 6),
                   restoring.reshape(1, 1, 6, 3), 0, 0, kb, bw)  # fmt: skip
    out[:] = bw[WRENCH]


@njit(**JIT_OPTIONS)
def env_setup(x, n, lay, geom, still, ws):
    """Kinematics of one state ``x (13 + 2 n,)``: ``J``, ``J_dot``, ``zeta`` (vehicle part 0 with
    ``still``), ``R(e)`` and the down axis ``kb (nb, 3)`` in every body frame.

    ``lay``: start of position, quaternion, velocity, ``q``, ``q_dot`` in ``x`` (from
    :func:`.uvms_state.STATE_LAYOUT`, the one place that knows the layout); ``ws``: the work arrays
    of :func:`.uvms_batch_kernels.workspace`."""
    jac, jdot, zeta, rot, kb = ws[0], ws[1], ws[2], ws[3], ws[4]
    for r in range(6):
        zeta[r] = 0.0 if still else x[lay[2] + r]
    for j in range(n):
        zeta[6 + j] = x[lay[4] + j]
    link_kinematics(x[lay[3] : lay[3] + n], x[lay[4] : lay[4] + n], geom, jac, jdot, ws[9], ws[10], ws[11])
    quat_rotation(x[lay[1] : lay[1] + 4], rot)
    for b in range(n + 1):
        for r in range(3):
            kb[b, r] = jac[b, 3 + r, 3] * rot[2, 0] + jac[b, 3 + r, 4] * rot[2, 1] + jac[b, 3 + r, 5] * rot[2, 2]


@njit(**_INLINE)
def chain_columns(jac, b):
    """Number of leading columns of ``J_b`` that can be non-zero: the vehicle's 6 and the joints up to
    body ``b``'s own (body 0, the vehicle: 6; link body ``1 + i``: ``7 + i``) (:func:`link_kinematics`)."""
    return min(jac.shape[2], 6 + b)


@njit(**_INLINE)
def _apply(jac, b, cols0, vec, out, row):
    """``out[row, :6] = J_b[:, cols0:] vec`` (``vec`` indexed from ``cols0``; the columns of the joints
    beyond body ``b`` are zero in a serial chain and skipped, :func:`chain_columns`)."""
    nd = chain_columns(jac, b)
    for r in range(6):
        s = 0.0
        for c in range(cols0, nd):
            s += jac[b, r, c] * vec[c]
        out[row, r] = s


@njit(**_INLINE)
def _current_in_body(jac, b, rot, vc, vcd, bw):
    """``[R_b^T R^T v_c; 0]`` and its rate ``R_b^T R^T v_c_dot - omega_b x (R_b^T R^T v_c)`` in body ``b``
    into the rows ``CUR``, ``CUR_DOT`` of ``bw`` (``omega_b`` from the row ``VEL``)."""
    u0 = rot[0, 0] * vc[0] + rot[1, 0] * vc[1] + rot[2, 0] * vc[2]
    u1 = rot[0, 1] * vc[0] + rot[1, 1] * vc[1] + rot[2, 1] * vc[2]
    u2 = rot[0, 2] * vc[0] + rot[1, 2] * vc[1] + rot[2, 2] * vc[2]
    d0 = rot[0, 0] * vcd[0] + rot[1, 0] * vcd[1] + rot[2, 0] * vcd[2]
    d1 = rot[0, 1] * vcd[0] + rot[1, 1] * vcd[1] + rot[2, 1] * vcd[2]
    d2 = rot[0, 2] * vcd[0] + rot[1, 2] * vcd[1] + rot[2, 2] * vcd[2]
    for r in range(3):
        bw[CUR, r] = jac[b, 3 + r, 3] * u0 + jac[b, 3 + r, 4] * u1 + jac[b, 3 + r, 5] * u2
        bw[CUR_DOT, r] = jac[b, 3 + r, 3] * d0 + jac[b, 3 + r, 4] * d1 + jac[b, 3 + r, 5] * d2
        bw[CUR, 3 + r] = 0.0
        bw[CUR_DOT, 3 + r] = 0.0
    w0, w1, w2 = bw[VEL, 3], bw[VEL, 4], bw[VEL, 5]
    c0, c1, c2 = bw[CUR, 0], bw[CUR, 1], bw[CUR, 2]
    bw[CUR_DOT, 0] -= w1 * c2 - w2 * c1
    bw[CUR_DOT, 1] -= w2 * c0 - w0 * c2
    bw[CUR_DOT, 2] -= w0 * c1 - w1 * c0


@njit(**_INLINE)
def body_inputs(jac, jdot, b, zeta, v, a, has_a, rot, vc, vcd, with_current, joints_only, bw):
    """The velocities and accelerations of body ``b`` for :func:`body_wrench_at`::

        vel = J_b zeta,  vv = J_b v,  acc = J_b a + J_b_dot v,  (nu_h, v_h, a_h) = (vel, vv, acc) - current,

    ``joints_only``: only the joint columns of ``J_b`` (the arm with the vehicle held still).
    ``bw (10, 12)``: rows ``VEL, VV, ACC, NU_H, V_H, A_H`` (written), then work space.
    """
    c0 = 6 if joints_only else 0
    _apply(jac, b, c0, zeta, bw, VEL)
    if v is zeta:  # forward dynamics: the same product
        for r in range(6):
            bw[VV, r] = bw[VEL, r]
    else:
        _apply(jac, b, c0, v, bw, VV)
    _apply(jdot, b, c0, v, bw, ACC)
    if has_a:
        _apply(jac, b, c0, a, bw, TMP)
        for r in range(6):
            bw[ACC, r] = bw[TMP, r] + bw[ACC, r]
    if with_current:
        _current_in_body(jac, b, rot, vc, vcd, bw)
        for r in range(6):
            bw[NU_H, r] = bw[VEL, r] - bw[CUR, r]
            bw[V_H, r] = bw[VV, r] - bw[CUR, r]
            bw[A_H, r] = bw[ACC, r] - bw[CUR_DOT, r]
    else:
        for r in range(6):
            bw[NU_H, r] = bw[VEL, r]
            bw[V_H, r] = bw[VV, r]
            bw[A_H, r] = bw[ACC, r]


@njit(**JIT_OPTIONS)
def env_lhs(ws, v, a, has_a, vc, vcd, with_current, terms, p, out):
    """``M(q) a + C(q, zeta) v + D v + g = sum_b J_b^T f_b`` ``(nd,)`` for parameter set ``p`` of ``terms``
    (kinematics in ``ws`` from :func:`env_setup`)."""
    jac, jdot, zeta, rot, kb, bw = ws[0], ws[1], ws[2], ws[3], ws[4], ws[12]
    m_rb, m_a, d_lin, d_quad, restoring = terms
    nb = jac.shape[0]
    out[:] = 0.0
    for b in range(nb):
        body_inputs(jac, jdot, b, zeta, v, a, has_a, rot, vc, vcd, with_current, False, bw)
        body_wrench_at(m_rb, m_a, d_lin, d_quad, restoring, b, p, kb, bw)
        for c in range(chain_columns(jac, b)):
            s = 0.0
            for r in range(6):
                s += jac[b, r, c] * bw[WRENCH, r]
            out[c] += s


@njit(**JIT_OPTIONS)
def env_regressor(ws, v, a, vc, vcd, with_current, blockdiag, unit, counts, out):
    """``Y (nd, nb P)``: column ``b P + p`` is body ``b``'s parameter set ``p`` (of ``unit``, ``(nb, P, ...)``;
    the first ``counts[b]`` sets of body ``b``, the other columns zero) pushed through :func:`body_wrench`
    and projected by ``J_b^T`` (the model's own kernel, so ``Y theta == lhs``). With unit parameter
    vectors this is the regressor; with one set ``theta_b`` per body, ``Y`` summed over its columns is
    ``Y_unit theta``.

    ``blockdiag`` (the paper's [B 89]): the vehicle alone (rows 0-5, current seen; ``J_0 = [I6 0]``)
    and the links through their joint columns with the vehicle held still (rows ``6:``, no current).
    """
    jac, jdot, zeta, rot, kb, bw = ws[0], ws[1], ws[2], ws[3], ws[4], ws[12]
    m_rb, m_a, d_lin, d_quad, restoring = unit
    nb = jac.shape[0]
    kk = m_rb.shape[1]
    out[:] = 0.0
    for b in range(nb):
        still_arm = blockdiag and b > 0
        body_inputs(jac, jdot, b, zeta, v, a, True, rot, vc, vcd, with_current and not still_arm, still_arm, bw)
        c0 = 6 if still_arm else 0
        for p in range(counts[b]):
            body_wrench_at(m_rb, m_a, d_lin, d_quad, restoring, b, p, kb, bw)
            col = b * kk + p
            for c in range(c0, chain_columns(jac, b)):
                s = 0.0
                for r in range(6):
                    s += jac[b, r, c] * bw[WRENCH, r]
                out[c, col] = s


@njit(**JIT_OPTIONS)
def env_mass(jac, mass_b, out, mj):
    """``M(q) = sum_b J_b^T M_b J_b`` ``(nd, nd)`` for ``mass_b (nb, 6, 6)`` (``M_RB + M_A`` per body);
    ``mj (6, nd)`` work space.

    Zero entries of ``M_b`` and ``J_b`` are skipped (the body mass matrices are nearly diagonal, the
    vehicle's ``J_0 = [I6 0]``, the planar arm's Jacobians have zero rows and columns), as are the
    columns of the joints beyond body ``b`` (:func:`chain_columns`), and only the upper triangle is
    summed, then mirrored: ``M`` is symmetric by construction."""
    nb, _, nd = jac.shape
    out[:] = 0.0
    for b in range(nb):
        ncol = chain_columns(jac, b)
        for r in range(6):
            for c in range(ncol):
                mj[r, c] = 0.0
        for r in range(6):
            for m in range(6):
                mm = mass_b[b, r, m]
                if mm != 0.0:
                    for c in range(ncol):
                        mj[r, c] += mm * jac[b, m, c]
        for r in range(6):
            for i in range(ncol):
                ji = jac[b, r, i]
                if ji != 0.0:
                    for c in range(i, ncol):
                        out[i, c] += ji * mj[r, c]
    for i in range(nd):
        for c in range(i + 1, nd):
            out[c, i] = out[i, c]


@njit(**JIT_OPTIONS)
def solve_spd(m, rhs, out, lo, y):
    """``out = m^-1 rhs`` for a symmetric positive-definite ``m (N, N)`` (Cholesky ``m = lo lo^T``;
    work space ``lo (N, N)``, ``y (N,)``)."""
    nd = m.shape[0]
    for j in range(nd):
        s = m[j, j]
        for k in range(j):
            s -= lo[j, k] * lo[j, k]
        if not s > 0.0:  # not positive definite (or NaN): propagate NaN, the caller flags divergence
            out[:] = np.nan
            return
        d = math.sqrt(s)
        lo[j, j] = d
        for i in range(j + 1, nd):
            t = m[i, j]
            for k in range(j):
                t -= lo[i, k] * lo[j, k]
            lo[i, j] = t / d
    for i in range(nd):
        t = rhs[i]
        for k in range(i):
            t -= lo[i, k] * y[k]
        y[i] = t / lo[i, i]
    for i in range(nd - 1, -1, -1):
        t = y[i]
        for k in range(i + 1, nd):
            t -= lo[k, i] * out[k]
        out[i] = t / lo[i, i]
