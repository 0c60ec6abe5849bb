"""The UVMS sub-region laws [B 11]-[B 56], compiled (numba): one environment per call, one named
function per equation group.

This is the law's only coding: :class:`~shoal.controllers.uvms.UVMSSubRegionController` calls it
through the batch entry points of :mod:`.uvms_loop_kernels`, and the closed loop of
:class:`~shoal.envs.uvms_world.UVMSWorld` calls the same functions between its RK4 steps. Signs,
frames and the printed forms are documented in :mod:`.uvms` and :mod:`.uvms_laws`; the per-equation
numpy helpers there (``vehicle_reference_velocity`` ...) state the same formulas batched.

A controller is described by a :data:`LawSpec` (built by :func:`shoal.controllers.uvms.law_spec`);
the desired signals at one time are a packed row ``ref (28,)``: ``p_v (0:3)``, ``p_v_dot``,
``p_v_ddot``, ``e_v (9:13)``, ``w_v (13:16)``, ``w_v_dot``, ``p_m (19:22)``, ``p_m_dot``, ``p_m_ddot``
(:data:`REF_SLICES`). Regions are intersections of quadratic sub-regions (sphere, ellipsoid, planar
circle), rows ``[b, w_x, w_y, w_z, c, s, centre (3)]`` with ``f = s (sum_i w_i d_i^2 - c)``.

Cache: numba's ``cache=True`` keys each function on its own file; after editing a physics kernel
these functions call, touch this file and :mod:`.uvms_loop_kernels`.
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

from shoal.envs.physics.arm_kernels import (
    end_effector_xz,
    joint_limit_gradient_hessian,
    manipulability_gradient,
    task_jacobian,
    task_jacobian_dot,
)
from shoal.envs.physics.uvms_kernels import JIT_OPTIONS, env_regressor, env_setup, quat_rotation

__all__ = ["LAW_ADAPTIVE", "LAW_ROBUST", "REF_SIZE", "REF_SLICES", "LawSpec", "env_control", "env_reference_velocity"]

#: Fields of a compiled law (see :func:`shoal.controllers.uvms.law_spec` for their meaning).
LawSpec = namedtuple(
    "LawSpec",
    "n lay geom unit_sel counts col_of scatter kp kr lam k_sub gamma veh ee w_man w_jl sqrt_man q_min q_max c_jl "
    "law blockdiag measured sigma_r rho sign delta rob_lo rob_hi phi_lower has_tau_max tau_max",
)
LAW_ADAPTIVE, LAW_ROBUST = 0, 1
REF_SIZE = 28
REF_SLICES = {"p_v": (0, 3), "p_v_dot": (3, 6), "p_v_ddot": (6, 9), "e_v": (9, 13), "w_v": (13, 16),
              "w_v_dot": (16, 19), "p_m": (19, 22), "p_m_dot": (22, 25), "p_m_ddot": (25, 28)}  # fmt: skip
_FD_STEP = 1e-6  # rad: central difference of the manipulability gradient along q_dot


@njit(**JIT_OPTIONS)
def law_workspace(n):
    """Work arrays of one environment's law evaluation (allocated once per batch call): region Hessians
    ``H_v, H_m``, an offset, ``R~``, cumulative angles and rates, reverse sums, a Jacobian for the
    sub-task, ``J_dot``, ``d/dt J^+``, ``d/dt (I - J^+ J)``, ``z_dot``, a shifted ``q``, ``e~``,
    ``R~ omega_d``, two gradients, ``p_md_dot + lambda e_pm``, a 3-vector, a region gradient, the model
    terms at ``Phi_hat`` per body (flat: ``M_RB, M_A, D_lin, D_quad, restoring``), ``Y`` at those
    (one column per body) and the count 1 per body."""
    return (np.zeros((3, 3)), np.zeros((3, 3)), np.zeros(3), np.zeros((3, 3)), np.zeros(n), np.zeros(n),
            np.zeros((2, n)), np.zeros((2, n)), np.zeros((2, n)), np.zeros((n, 2)), np.zeros((n, n)), np.zeros(n),
            np.zeros(n), np.zeros(4), np.zeros(3), np.zeros(n), np.zeros(n), np.zeros(2), np.zeros(3),
            np.zeros(3), np.zeros((n + 1, 36)), np.zeros((n + 1, 36)), np.zeros((n + 1, 6)), np.zeros((n + 1, 6)),
            np.zeros((n + 1, 18)), np.zeros((n + 6, n + 1)), np.ones(n + 1, dtype=np.int64))  # fmt: skip


@njit(**JIT_OPTIONS)
def reference_outputs(n):
    """Outputs of :func:`env_reference_velocity` for one environment: ``e_pv (3), e1 (3), e_pm (2),
    scal (4: e~0, P_v, P_m, det(J J^T)), J (2, n), J^+ (n, 2), I - J^+ J (n, n), z (n), zeta_r,
    zeta_r_dot, r (6 + n), R (3, 3), e_sub (n)``."""
    nd = n + 6
    return (np.zeros(3), np.zeros(3), np.zeros(2), np.zeros(4), np.zeros((2, n)), np.zeros((n, 2)),
            np.zeros((n, n)), np.zeros(n), np.zeros(nd), np.zeros(nd), np.zeros(nd), np.zeros((3, 3)),
            np.zeros(n))  # fmt: skip


@njit(**JIT_OPTIONS)
def intersection_potential(d, terms, grad, hess):
    """``P = sum_j b_j/2 max(0, f_j)^2``, its gradient ``e = sum_j b_j max(0, f_j) grad f_j`` (the
    sub-region error [B 45]-[B 48]) into ``grad (3,)`` and Hessian into ``hess (3, 3)``; returns ``P``."""
    p = 0.0
    for i in range(3):
        grad[i] = 0.0
        for k in range(3):
            hess[i, k] = 0.0
    for j in range(terms.shape[0]):
        b, c, s = terms[j, 0], terms[j, 4], terms[j, 5]
        d0, d1, d2 = d[0] - terms[j, 6], d[1] - terms[j, 7], d[2] - terms[j, 8]
        w0, w1, w2 = terms[j, 1], terms[j, 2], terms[j, 3]
        f = s * (w0 * d0 * d0 + w1 * d1 * d1 + w2 * d2 * d2 - c)
        if f <= 0.0:
            continue
        g0, g1, g2 = 2.0 * s * w0 * d0, 2.0 * s * w1 * d1, 2.0 * s * w2 * d2
        p += 0.5 * b * f * f
        grad[0] += b * f * g0
        grad[1] += b * f * g1
        grad[2] += b * f * g2
        gv = (g0, g1, g2)
        for i in range(3):
            for k in range(3):
                hess[i, k] += b * gv[i] * gv[k]
        hess[0, 0] += b * f * 2.0 * s * w0
        hess[1, 1] += b * f * 2.0 * s * w1
        hess[2, 2] += b * f * 2.0 * s * w2
    return p


@njit(**JIT_OPTIONS)
def attitude_error(e, e_d, out):
    """``e~ = e^* (x) e_d (4,)`` with ``e~0 >= 0`` [B 23] (``R(e~) = R^T R_d``)."""
    w, x, y, z = e[0], e[1], e[2], e[3]
    wd, xd, yd, zd = e_d[0], e_d[1], e_d[2], e_d[3]
    out[0] = w * wd + x * xd + y * yd + z * zd
    out[1] = w * xd - wd * x - (y * zd - z * yd)
    out[2] = w * yd - wd * y - (z * xd - x * zd)
    out[3] = w * zd - wd * z - (x * yd - y * xd)
    if out[0] < 0.0:
        for i in range(4):
            out[i] = -out[i]


@njit(**JIT_OPTIONS)
def subtask_velocity(q, qd, spec, ws, z, z_dot):
    """``z = k grad H`` [B 13] and its rate ``k (d^2 H/dq^2) q_dot`` for ``H = a_man H_man - a_jl H_jl``
    ([B 85]-[B 87], [B 91]); the manipulability Hessian by a central difference of its analytic gradient."""
    n = q.shape[0]
    th, rev, jac, qs, g1, g2 = ws[4], ws[6], ws[7], ws[12], ws[15], ws[16]
    for i in range(n):
        z[i] = 0.0
        z_dot[i] = 0.0
    if spec.w_man > 0.0:
        length = spec.geom[0]
        manipulability_gradient(q, length, spec.sqrt_man, th, rev, jac, g1)
        for i in range(n):
            z[i] += spec.w_man * g1[i]
        for i in range(n):
            qs[i] = q[i] + _FD_STEP * qd[i]
        manipulability_gradient(qs, length, spec.sqrt_man, th, rev, jac, g1)
        for i in range(n):
            qs[i] = q[i] - _FD_STEP * qd[i]
        manipulability_gradient(qs, length, spec.sqrt_man, th, rev, jac, g2)
        for i in range(n):
            z_dot[i] += spec.w_man * (g1[i] - g2[i]) / (2.0 * _FD_STEP)
    if spec.w_jl > 0.0:
        joint_limit_gradient_hessian(q, spec.q_min, spec.q_max, spec.c_jl, g1, g2)
        for i in range(n):
            z[i] -= spec.w_jl * g1[i]
            z_dot[i] -= spec.w_jl * g2[i] * qd[i]
    for i in range(n):
        z[i] *= spec.k_sub
        z_dot[i] *= spec.k_sub


@njit(**JIT_OPTIONS)
def _cross(a, b, i):
    """Component ``i`` of ``a x b`` (3-vectors)."""
    if i == 0:
        return a[1] * b[2] - a[2] * b[1]
    if i == 1:
        return a[2] * b[0] - a[0] * b[2]
    return a[0] * b[1] - a[1] * b[0]


@njit(**JIT_OPTIONS)
def env_reference_velocity(x, ref, spec, ws, rv):
    """Errors, ``zeta_r``, ``zeta_r_dot`` and ``r`` of one state [B 16]-[B 28], [B 45]-[B 48] into ``rv``
    (:func:`reference_outputs`)::

        zeta_r = [R^T (p_vd_dot + lambda_v1 e_pv);  R~ omega_d + lambda_v2 e~1;
                  J^+ (p_md_dot + lambda_m1 e_pm) + (I - J^+ J) z]              [B 21]-[B 26]
        r = zeta_r - zeta [B 27],   e_sub = (I - J^+ J) r_m [B 28]

    ``zeta_r_dot`` analytic (region Hessians, ``d/dt J^+`` from ``J_dot``)."""
    n, lay = spec.n, spec.lay
    e_pv, e1, e_pm, scal, jac, jp, nsp, z, zr, zrd, r, rot, e_sub = rv
    hv, hm, d3, rtil, th, td = ws[0], ws[1], ws[2], ws[3], ws[4], ws[5]
    jd, jp_dot, nsp_dot, z_dot = ws[8], ws[9], ws[10], ws[11]
    et, wdb, sm, tmp, g3 = ws[13], ws[14], ws[17], ws[18], ws[19]
    p0, e0_, v0, q0, qd0 = lay[0], lay[1], lay[2], lay[3], lay[4]
    length = spec.geom[0]
    q = x[q0 : q0 + n]
    qd = x[qd0 : qd0 + n]
    quat_rotation(x[e0_ : e0_ + 4], rot)
    # vehicle sub-region error [B 16], [B 45] at d = p_d - p
    for i in range(3):
        d3[i] = ref[i] - x[p0 + i]
    scal[1] = intersection_potential(d3, spec.veh, e_pv, hv)
    # attitude error [B 23]-[B 24]
    attitude_error(x[e0_ : e0_ + 4], ref[9:13], et)
    e0 = et[0]
    scal[0] = e0
    for i in range(3):
        e1[i] = et[1 + i]
    quat_rotation(et, rtil)
    for i in range(3):
        wdb[i] = rtil[i, 0] * ref[13] + rtil[i, 1] * ref[14] + rtil[i, 2] * ref[15]
    # end-effector sub-region error [B 17], [B 46] (vehicle frame, x-z)
    task_jacobian(q, length, th, jac)
    end_effector_xz(q, length, spec.geom[1:4], th, d3)
    for i in range(3):
        d3[i] = ref[19 + i] - d3[i]
    scal[2] = intersection_potential(d3, spec.ee, g3, hm)
    e_pm[0], e_pm[1] = g3[0], g3[2]
    # J^+ = J^T (J J^T)^-1 [B 12], null-space projector I - J^+ J [B 11]
    a00 = a01 = a11 = 0.0
    for j in range(n):
        a00 += jac[0, j] * jac[0, j]
        a01 += jac[0, j] * jac[1, j]
        a11 += jac[1, j] * jac[1, j]
    det = a00 * a11 - a01 * a01
    scal[3] = det
    i00, i01, i11 = a11 / det, -a01 / det, a00 / det
    for j in range(n):
        jp[j, 0] = jac[0, j] * i00 + jac[1, j] * i01
        jp[j, 1] = jac[0, j] * i01 + jac[1, j] * i11
    for i in range(n):
        for j in range(n):
            nsp[i, j] = (1.0 if i == j else 0.0) - (jp[i, 0] * jac[0, j] + jp[i, 1] * jac[1, j])
    subtask_velocity(q, qd, spec, ws, z, z_dot)
    # reference velocities [B 21]-[B 26]
    lam_v1, lam_v2, lam_m1 = spec.lam[0], spec.lam[1], spec.lam[2]
    for i in range(3):
        zr[i] = (rot[0, i] * (ref[3] + lam_v1 * e_pv[0]) + rot[1, i] * (ref[4] + lam_v1 * e_pv[1])
                 + rot[2, i] * (ref[5] + lam_v1 * e_pv[2]))  # fmt: skip
        zr[3 + i] = wdb[i] + lam_v2 * e1[i]
    sm[0], sm[1] = ref[22] + lam_m1 * e_pm[0], ref[24] + lam_m1 * e_pm[1]
    for i in range(n):
        s = jp[i, 0] * sm[0] + jp[i, 1] * sm[1]
        for j in range(n):
            s += nsp[i, j] * z[j]
        zr[6 + i] = s
    for i in range(6):
        r[i] = zr[i] - x[v0 + i]
    for i in range(n):
        r[6 + i] = zr[6 + i] - qd[i]
    # zeta_r_dot: vehicle part
    for i in range(3):  # p_d_dot - R v
        tmp[i] = ref[3 + i] - (rot[i, 0] * x[v0] + rot[i, 1] * x[v0 + 1] + rot[i, 2] * x[v0 + 2])
    for i in range(3):  # e_pv_dot = H_v (p_d_dot - R v), then R^T (p_d_ddot + lambda e_pv_dot)
        d3[i] = ref[6 + i] + lam_v1 * (hv[i, 0] * tmp[0] + hv[i, 1] * tmp[1] + hv[i, 2] * tmp[2])
    w = x[v0 + 3 : v0 + 6]
    for i in range(3):
        zrd[i] = rot[0, i] * d3[0] + rot[1, i] * d3[1] + rot[2, i] * d3[2] - _cross(w, zr[0:3], i)
    for i in range(3):
        tmp[i] = wdb[i] - w[i]  # w~ = R~ omega_d - omega
    for i in range(3):  # e1_dot = 1/2 (e~0 w~ - e~1 x w~);  w_db_dot = R~ omega_d_dot - omega x w_db
        e1_dot = 0.5 * (e0 * tmp[i] - _cross(e1, tmp, i))
        wdb_dot = rtil[i, 0] * ref[16] + rtil[i, 1] * ref[17] + rtil[i, 2] * ref[18] - _cross(w, wdb, i)
        zrd[3 + i] = wdb_dot + lam_v2 * e1_dot
    # joint part: d/dt [J^+ s + (I - J^+ J) z]
    task_jacobian_dot(q, qd, length, th, td, jd)
    jq0 = jq1 = 0.0
    for j in range(n):
        jq0 += jac[0, j] * qd[j]
        jq1 += jac[1, j] * qd[j]
    u0, u1 = ref[22] - jq0, ref[24] - jq1  # e_pm_dot = H_m (p_md_dot - J q_dot) (x-z block)
    epm_dot0 = hm[0, 0] * u0 + hm[0, 2] * u1
    epm_dot1 = hm[2, 0] * u0 + hm[2, 2] * u1
    # (jd J^T + J jd^T) and J^+_dot = jd^T A^-1 - J^+ (jd J^T + J jd^T) A^-1
    b00 = b01 = b10 = b11 = 0.0
    for j in range(n):
        b00 += 2.0 * jd[0, j] * jac[0, j]
        b01 += jd[0, j] * jac[1, j] + jac[0, j] * jd[1, j]
        b11 += 2.0 * jd[1, j] * jac[1, j]
    b10 = b01
    for i in range(n):
        c0 = jp[i, 0] * b00 + jp[i, 1] * b10
        c1 = jp[i, 0] * b01 + jp[i, 1] * b11
        t0 = jd[0, i] - c0
        t1 = jd[1, i] - c1
        jp_dot[i, 0] = t0 * i00 + t1 * i01
        jp_dot[i, 1] = t0 * i01 + t1 * i11
    for i in range(n):
        for j in range(n):
            nsp_dot[i, j] = -(jp_dot[i, 0] * jac[0, j] + jp_dot[i, 1] * jac[1, j]
                              + jp[i, 0] * jd[0, j] + jp[i, 1] * jd[1, j])  # fmt: skip
    s0, s1 = ref[25] + lam_m1 * epm_dot0, ref[27] + lam_m1 * epm_dot1
    for i in range(n):
        s = jp_dot[i, 0] * sm[0] + jp_dot[i, 1] * sm[1] + jp[i, 0] * s0 + jp[i, 1] * s1
        for j in range(n):
            s += nsp[i, j] * z_dot[j] + nsp_dot[i, j] * z[j]
        zrd[6 + i] = s
    for i in range(n):  # e_sub [B 28]
        s = 0.0
        for j in range(n):
            s += nsp[i, j] * r[6 + j]
        e_sub[i] = s


@njit(**JIT_OPTIONS)
def _scatter(phi, k, idx, val, flat):
    """``flat[b, j] = sum_p phi[b k + p] unit_p[j]`` from the non-zeros ``(p, j) -> val`` of the unit vectors."""
    flat[:] = 0.0
    for b in range(flat.shape[0]):
        for e in range(val.shape[0]):
            flat[b, idx[e, 1]] += phi[b * k + idx[e, 0]] * val[e]


@njit(**JIT_OPTIONS)
def regressor_times(pws, ws, zr, zrd, vc, vcd, spec, phi, k, out):
    """``Y(q, eta, zeta, zeta_r, zeta_r_dot) Phi`` ``(6 + n,)`` [B 29]-[B 30] without forming ``Y``: the model
    kernel (:func:`~shoal.envs.physics.uvms_kernels.env_regressor`) at the parameters ``Phi_b`` of each
    body (the model is linear in them), summed over the bodies."""
    nb = spec.n + 1
    sc = spec.scatter
    _scatter(phi, k, sc[0], sc[1], ws[20])
    _scatter(phi, k, sc[2], sc[3], ws[21])
    _scatter(phi, k, sc[4], sc[5], ws[22])
    _scatter(phi, k, sc[6], sc[7], ws[23])
    _scatter(phi, k, sc[8], sc[9], ws[24])
    terms = (ws[20].reshape(nb, 1, 6, 6), ws[21].reshape(nb, 1, 6, 6), ws[22].reshape(nb, 1, 6),
             ws[23].reshape(nb, 1, 6), ws[24].reshape(nb, 1, 6, 3))  # fmt: skip
    yb = ws[25]
    env_regressor(pws, zr, zrd, vc, vcd, spec.measured, spec.blockdiag, terms, ws[26], yb)
    for i in range(yb.shape[0]):
        s = 0.0
        for b in range(nb):
            s += yb[i, b]
        out[i] = s


@njit(**JIT_OPTIONS)
def env_control(x, ref, t, dt, phi_hat, vc, vcd, spec, ws, pws, rv, y, ytr, tau, tau_fb, tau_rob):
    """``tau (6 + n)`` of [B 30] (adaptive, ``Phi_hat += dt Gamma^-1 Y^T r`` [B 31]) or [B 51]-[B 56]
    (robust) for one state at time ``t`` (s); updates ``phi_hat`` in place (``dt``: time since the
    last update, 0 for the first). ``vc, vcd``: the measured current (NED) when ``spec.measured``.
    ``pws``: the physics workspace (:func:`shoal.envs.physics.uvms_batch_kernels.workspace`).

    Only the regressor columns that are adapted (``Gamma^-1 > 0``) or robust are formed (``y``, columns
    ``spec.col_of``, ``ytr = Y^T r`` for those); ``Y Phi_hat`` comes from :func:`regressor_times`."""
    n = spec.n
    nd = n + 6
    env_reference_velocity(x, ref, spec, ws, rv)
    e_pv, e1, e_pm, _, jac, _, _, _, zr, zrd, r, rot, _ = rv
    kp, kr = spec.kp, spec.kr
    # K0 Kp e [B 30], K0 = blockdiag(R^T, I3, J^T), plus K_r r
    for i in range(3):
        tau_fb[i] = (rot[0, i] * kp[0] * e_pv[0] + rot[1, i] * kp[1] * e_pv[1] + rot[2, i] * kp[2] * e_pv[2])
        tau_fb[3 + i] = kp[3 + i] * e1[i]
    for j in range(n):
        tau_fb[6 + j] = jac[0, j] * kp[6] * e_pm[0] + jac[1, j] * kp[7] * e_pm[1]
    for i in range(nd):
        tau_fb[i] += kr[i] * r[i]
    # the adapted and robust columns of Y [B 29], [B 89] (the plant's own kernel), and Y^T r
    env_setup(x, n, spec.lay, spec.geom, False, pws)
    env_regressor(pws, zr, zrd, vc, vcd, spec.measured, spec.blockdiag, spec.unit_sel, spec.counts, y)
    k = phi_hat.shape[0]
    col_of = spec.col_of
    for c in range(k):
        s = 0.0
        if col_of[c] >= 0:
            for i in range(nd):
                s += y[i, col_of[c]] * r[i]
        ytr[c] = s
    for i in range(nd):
        tau_rob[i] = 0.0
    lo, hi = spec.rob_lo, spec.rob_hi
    if spec.law == LAW_ROBUST:
        decay = (2.0 / spec.sigma_r) * math.exp(-spec.sigma_r * t)
        norm = 0.0
        for c in range(lo, hi):
            norm += ytr[c] * ytr[c]
        eps_scale = spec.rho * math.exp(-0.5 * spec.sigma_r * t) / (math.sqrt(norm) + spec.delta)
        for c in range(lo, hi):  # Phi_hat [B 54], v_R = Y eps [B 52], [B 56]
            phi_hat[c] = spec.sign * decay * ytr[c] + spec.phi_lower[c - lo]
            for i in range(nd):
                tau_rob[i] += y[i, col_of[c]] * (eps_scale * ytr[c])
    regressor_times(pws, ws, zr, zrd, vc, vcd, spec, phi_hat, k // (n + 1), tau)  # Y Phi_hat(t), used now
    for i in range(nd):
        tau[i] += tau_fb[i] + tau_rob[i]
    for c in range(k):  # [B 31] by explicit Euler (the robust block excepted)
        if col_of[c] >= 0 and (spec.law == LAW_ADAPTIVE or c < lo or c >= hi):
            phi_hat[c] += dt * spec.gamma[c] * ytr[c]
    if spec.has_tau_max:
        for i in range(nd):
            tau[i] = min(max(tau[i], -spec.tau_max[i]), spec.tau_max[i])
