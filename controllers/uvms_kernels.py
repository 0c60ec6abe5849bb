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
(:data:`REF_SLICES`). Errors, projectors and the sub-task velocity: :mod:`.uvms_error_kernels`.

Cache: numba's ``cache=True`` keys each function on its own file's content; after editing a physics
kernel these functions call, delete the caches (see :mod:`shoal.envs.physics.uvms_batch_kernels`).
"""

from __future__ import annotations

import math
from collections import namedtuple

import numpy as np
from numba import njit

from shoal.envs.physics.arm_kernels import end_effector_xz, subtask_velocity, task_jacobian, task_jacobian_dot
from shoal.envs.physics.uvms_kernels import JIT_OPTIONS, env_regressor, env_setup, quat_rotation

from .uvms_error_kernels import (
    attitude_error,
    cross_component,
    intersection_potential,
    null_space_term,
    pseudo_inverse_and_null_space,
    pseudo_inverse_rate,
)

__all__ = ["LAW_ADAPTIVE", "LAW_ROBUST", "REF_SIZE", "REF_SLICES", "LawSpec", "env_control", "env_reference_velocity"]

#: Fields of a compiled law (see :func:`shoal.controllers.uvms.law_spec` for their meaning).
LawSpec = namedtuple(
    "LawSpec",
    "n lay geom unit_sel counts col_of scatter kp kr lam k_sub gamma veh ee w_man w_jl sqrt_man q_min q_max c_jl "
    "law blockdiag measured sigma_r rho sign delta rob_lo rob_hi phi_lower has_tau_max tau_max",
)
LAW_ADAPTIVE, LAW_ROBUST = 0, 1
_INLINE = {**JIT_OPTIONS, "inline": "always"}
REF_SIZE = 28
REF_SLICES = {"p_v": (0, 3), "p_v_dot": (3, 6), "p_v_ddot": (6, 9), "e_v": (9, 13), "w_v": (13, 16),
              "w_v_dot": (16, 19), "p_m": (19, 22), "p_m_dot": (22, 25), "p_m_ddot": (25, 28)}  # fmt: skip


@njit(**JIT_OPTIONS)
def law_workspace(spec):
    """Work arrays of one environment's law evaluation (allocated once per batch call): region Hessians
    ``H_v, H_m``, an offset, ``R~``, cumulative angles and rates, the sub-task's work, ``J_dot``,
    ``d/dt J^+``, ``d/dt (I - J^+ J)``, ``z_dot``, ``e~``, ``R~ omega_d``, ``p_md_dot + lambda e_pm``, a
    3-vector, a region gradient (0-15); then the parameter sets the regressor pass pushes through the
    model per body (:func:`regressor_pass`): set 0 the body's ``Phi_hat``, sets ``1 ... P`` the unit vectors
    of ``spec.unit_sel``, flat ``(nb, P + 1, 36 | 36 | 6 | 6 | 18)`` (16-20: ``M_RB, M_A, D_lin, D_quad,
    restoring``), the formed columns ``Y (6 + n, nb (P + 1))`` (21), the sets per body (22), the same five
    arrays shaped for the model kernel (23-27) and ``Y^T r`` of the parameters (28)."""
    n = spec.n
    nb, width = n + 1, spec.unit_sel[0].shape[1]
    sets = width + 1
    flat = (np.zeros((nb, sets, 36)), np.zeros((nb, sets, 36)), np.zeros((nb, sets, 6)), np.zeros((nb, sets, 6)),
            np.zeros((nb, sets, 18)))  # fmt: skip
    flat[0][:, 1:, :] = spec.unit_sel[0].reshape(nb, width, 36)
    flat[1][:, 1:, :] = spec.unit_sel[1].reshape(nb, width, 36)
    flat[2][:, 1:, :] = spec.unit_sel[2].reshape(nb, width, 6)
    flat[3][:, 1:, :] = spec.unit_sel[3].reshape(nb, width, 6)
    flat[4][:, 1:, :] = spec.unit_sel[4].reshape(nb, width, 18)
    shaped = (flat[0].reshape(nb, sets, 6, 6), flat[1].reshape(nb, sets, 6, 6), flat[2].reshape(nb, sets, 6),
              flat[3].reshape(nb, sets, 6), flat[4].reshape(nb, sets, 6, 3))  # fmt: skip
    return (np.zeros((3, 3)), np.zeros((3, 3)), np.zeros(3), np.zeros((3, 3)), np.zeros(n), np.zeros(n),
            np.zeros((8, n)), np.zeros((2, n)), np.zeros((n, 2)), np.zeros((n, n)), np.zeros(n), np.zeros(4),
            np.zeros(3), np.zeros(2), np.zeros(3), np.zeros(3), flat[0], flat[1], flat[2], flat[3], flat[4],
            np.zeros((n + 6, nb * sets)), spec.counts + 1, shaped[0], shaped[1], shaped[2], shaped[3], shaped[4],
            np.zeros(spec.col_of.shape[0]))  # fmt: skip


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
def vehicle_reference_velocity(rot, p_d_dot, e_pv, lam, out):
    """``nu_r1 = R^T (p_vd_dot + lambda_v1 e_pv)`` [B 21] (body frame, m/s) into ``out (3,)``; with the
    rates of its arguments (``p_vd_ddot``, ``e_pv_dot``) this is the ``R^T (...)`` part of its rate."""
    for i in range(3):
        out[i] = (rot[0, i] * (p_d_dot[0] + lam * e_pv[0]) + rot[1, i] * (p_d_dot[1] + lam * e_pv[1])
                  + rot[2, i] * (p_d_dot[2] + lam * e_pv[2]))  # fmt: skip


@njit(**JIT_OPTIONS)
def attitude_reference_velocity(w_db, e1, lam, out):
    """``nu_r2 = R~ omega_d + lambda_v2 e~1`` [B 25] (body frame, rad/s) into ``out (3,)`` (``w_db = R~ omega_d``);
    with the rates of its arguments it is its own rate."""
    for i in range(3):
        out[i] = w_db[i] + lam * e1[i]


@njit(**JIT_OPTIONS)
def joint_reference_velocity(jp, nsp, s_m, z, out):
    """``q_dot_r = J^+ (p_md_dot + lambda_m1 e_pm) + (I - J^+ J) z`` [B 22], [B 26] (rad/s) into ``out (n,)``,
    ``s_m = p_md_dot + lambda_m1 e_pm`` (x-z)."""
    for i in range(out.shape[0]):
        out[i] = jp[i, 0] * s_m[0] + jp[i, 1] * s_m[1] + null_space_term(nsp, z, i)


@njit(**JIT_OPTIONS)
def env_reference_velocity(x, ref, spec, ws, rv):
    """Errors, ``zeta_r``, ``zeta_r_dot`` and ``r`` of one state [B 16]-[B 28], [B 45]-[B 48] into ``rv``
    (:func:`reference_outputs`)::

        zeta_r = [R^T (p_vd_dot + lambda_v1 e_pv);  R~ omega_d + lambda_v2 e~1;
                  J^+ (p_md_dot + lambda_m1 e_pm) + (I - J^+ J) z]              [B 21]-[B 26]
        r = zeta_r - zeta [B 27],   e_sub = (I - J^+ J) r_m [B 28]

    ``zeta_r_dot`` analytic: each reference velocity at the rates of its arguments (region Hessians for
    ``e_pv_dot``, ``e_pm_dot``; ``d/dt J^+`` from ``J_dot``), minus ``omega x nu_r1`` and ``omega x R~ omega_d``
    for the rotating body frame."""
    n, lay = spec.n, spec.lay
    e_pv, e1, e_pm, scal, jac, jp, nsp, z, zr, zrd, r, rot, e_sub = rv
    hv, hm, d3, rtil, th, td = ws[0], ws[1], ws[2], ws[3], ws[4], ws[5]
    jd, jp_dot, nsp_dot, z_dot = ws[7], ws[8], ws[9], ws[10]
    et, wdb, sm, tmp, g3 = ws[11], ws[12], ws[13], ws[14], ws[15]
    p0, e0_, v0, q0, qd0 = lay[0], lay[1], lay[2], lay[3], lay[4]
    length = spec.geom[0]
    lam_v1, lam_v2, lam_m1 = spec.lam[0], spec.lam[1], spec.lam[2]
    q = x[q0 : q0 + n]
    qd = x[qd0 : qd0 + n]
    w = x[v0 + 3 : v0 + 6]
    quat_rotation(x[e0_ : e0_ + 4], rot)
    # sub-region errors [B 16]-[B 17], [B 45]-[B 46] at d = p_d - p (end-effector: vehicle frame, x-z)
    for i in range(3):
        d3[i] = ref[i] - x[p0 + i]
    scal[1] = intersection_potential(d3, spec.veh, e_pv, hv)
    task_jacobian(q, length, th, jac)
    end_effector_xz(q, length, spec.geom[1:4], th, d3)
    for i in range(3):
        d3[i] = ref[19 + i] - d3[i]
    scal[2] = intersection_potential(d3, spec.ee, g3, hm)
    e_pm[0], e_pm[1] = g3[0], g3[2]
    # attitude error [B 23]-[B 24]
    attitude_error(x[e0_ : e0_ + 4], ref[9:13], et)
    e0 = et[0]
    scal[0] = e0
    for i in range(3):
        e1[i] = et[1 + i]
    quat_rotation(et, rtil)
    for i in range(3):
        wdb[i] = rtil[i, 0] * ref[13] + rtil[i, 1] * ref[14] + rtil[i, 2] * ref[15]
    det, i00, i01, i11 = pseudo_inverse_and_null_space(jac, jp, nsp)
    scal[3] = det
    subtask_velocity(q, qd, length, spec.w_man, spec.w_jl, spec.sqrt_man, spec.q_min, spec.q_max, spec.c_jl,
                     spec.k_sub, ws[6], z, z_dot)  # fmt: skip
    # reference velocities [B 21]-[B 26] and r [B 27]
    vehicle_reference_velocity(rot, ref[3:6], e_pv, lam_v1, zr[0:3])
    attitude_reference_velocity(wdb, e1, lam_v2, zr[3:6])
    sm[0], sm[1] = ref[22] + lam_m1 * e_pm[0], ref[24] + lam_m1 * e_pm[1]
    joint_reference_velocity(jp, nsp, sm, z, zr[6:])
    for i in range(6):
        r[i] = zr[i] - x[v0 + i]
    for i in range(n):
        r[6 + i] = zr[6 + i] - qd[i]
    # rates: vehicle, e_pv_dot = H_v (p_vd_dot - R v)
    for i in range(3):
        tmp[i] = ref[3 + i] - (rot[i, 0] * x[v0] + rot[i, 1] * x[v0 + 1] + rot[i, 2] * x[v0 + 2])
    for i in range(3):
        g3[i] = hv[i, 0] * tmp[0] + hv[i, 1] * tmp[1] + hv[i, 2] * tmp[2]
    vehicle_reference_velocity(rot, ref[6:9], g3, lam_v1, zrd[0:3])
    for i in range(3):
        zrd[i] -= cross_component(w, zr[0:3], i)
    # attitude: e1_dot = 1/2 (e~0 w~ - e~1 x w~), w~ = R~ omega_d - omega;
    # d/dt (R~ omega_d) = R~ omega_d_dot - omega x R~ omega_d
    for i in range(3):
        tmp[i] = wdb[i] - w[i]
    for i in range(3):
        g3[i] = 0.5 * (e0 * tmp[i] - cross_component(e1, tmp, i))
        d3[i] = rtil[i, 0] * ref[16] + rtil[i, 1] * ref[17] + rtil[i, 2] * ref[18] - cross_component(w, wdb, i)
    attitude_reference_velocity(d3, g3, lam_v2, zrd[3:6])
    # joints: d/dt [J^+ s_m + (I - J^+ J) z], e_pm_dot = H_m (p_md_dot - J q_dot) (x-z block)
    task_jacobian_dot(q, qd, length, th, td, jd)
    jq0 = jq1 = 0.0
    for j in range(n):
        jq0 += jac[0, j] * qd[j]
        jq1 += jac[1, j] * qd[j]
    u0, u1 = ref[22] - jq0, ref[24] - jq1
    pseudo_inverse_rate(jac, jd, jp, (i00, i01, i11), jp_dot, nsp_dot)
    tmp[0] = ref[25] + lam_m1 * (hm[0, 0] * u0 + hm[0, 2] * u1)
    tmp[1] = ref[27] + lam_m1 * (hm[2, 0] * u0 + hm[2, 2] * u1)
    joint_reference_velocity(jp, nsp, tmp, z_dot, zrd[6:])
    for i in range(n):
        zrd[6 + i] += jp_dot[i, 0] * sm[0] + jp_dot[i, 1] * sm[1] + null_space_term(nsp_dot, z, i)
    for i in range(n):  # e_sub [B 28]
        e_sub[i] = null_space_term(nsp, r[6:], i)


@njit(**JIT_OPTIONS)
def _scatter(phi, k, idx, val, lo, hi, flat):
    """``flat[b, 0, j] = sum_p phi[b k + p] unit_p[j]`` from the non-zeros ``(p, j) -> val`` of the unit
    vectors, leaving out the parameters ``b k + p`` in ``[lo, hi)``."""
    for b in range(flat.shape[0]):
        for j in range(flat.shape[2]):
            flat[b, 0, j] = 0.0
    for b in range(flat.shape[0]):
        for e in range(val.shape[0]):
            c = b * k + idx[e, 0]
            if c < lo or c >= hi:
                flat[b, 0, idx[e, 1]] += phi[c] * val[e]


@njit(**_INLINE)
def formed_column(spec, c):
    """The column of parameter ``c`` in the regressor pass's ``Y`` (``ws[21]``; -1: not formed): set
    ``1 + i`` of its body for the ``i``-th selected parameter (:func:`law_workspace`)."""
    col = spec.col_of[c]
    if col < 0:
        return -1
    width = spec.unit_sel[0].shape[1]
    return (col // width) * (width + 1) + col % width + 1


@njit(**JIT_OPTIONS)
def regressor_pass(pws, ws, zr, zrd, vc, vcd, spec, phi):
    """One pass of the model kernel (:func:`~shoal.envs.physics.uvms_kernels.env_regressor`) at
    ``(q, eta, zeta, zeta_r, zeta_r_dot)`` [B 29], [B 89] over two kinds of parameter sets per body: the
    unit vectors of the adapted and robust parameters (their regressor columns) and the body's
    ``Phi_hat`` outside the robust block (``Y Phi_hat`` without forming ``Y``: the model is linear in its
    parameters). The columns go to ``ws[21]`` (:func:`formed_column`, :func:`estimate_wrench`)."""
    k = phi.shape[0] // (spec.n + 1)
    sc = spec.scatter
    lo, hi = spec.rob_lo, spec.rob_hi
    _scatter(phi, k, sc[0], sc[1], lo, hi, ws[16])
    _scatter(phi, k, sc[2], sc[3], lo, hi, ws[17])
    _scatter(phi, k, sc[4], sc[5], lo, hi, ws[18])
    _scatter(phi, k, sc[6], sc[7], lo, hi, ws[19])
    _scatter(phi, k, sc[8], sc[9], lo, hi, ws[20])
    terms = (ws[23], ws[24], ws[25], ws[26], ws[27])
    env_regressor(pws, zr, zrd, vc, vcd, spec.measured, spec.blockdiag, terms, ws[22], ws[21])


@njit(**JIT_OPTIONS)
def estimate_wrench(ws, spec, phi_hat, out):
    """``Y Phi_hat`` ``(6 + n,)`` [B 30] from the regressor pass: the ``Phi_hat`` columns of every body,
    plus the robust block's formed columns times their (just updated) estimates [B 54]."""
    y = ws[21]
    sets = spec.unit_sel[0].shape[1] + 1
    nb = spec.n + 1
    for i in range(y.shape[0]):
        s = 0.0
        for b in range(nb):
            s += y[i, b * sets]
        for c in range(spec.rob_lo, spec.rob_hi):
            s += y[i, formed_column(spec, c)] * phi_hat[c]
        out[i] = s


@njit(**JIT_OPTIONS)
def feedback_torque(rot, jac, kp, kr, e_pv, e1, e_pm, r, out):
    """``K0 Kp e + K_r r`` of [B 30] into ``out (6 + n,)``, ``K0 = blockdiag(R^T, I3, J_M^T)`` (N, N m)."""
    n = jac.shape[1]
    for i in range(3):
        out[i] = (rot[0, i] * kp[0] * e_pv[0] + rot[1, i] * kp[1] * e_pv[1] + rot[2, i] * kp[2] * e_pv[2])
        out[3 + i] = kp[3 + i] * e1[i]
    for j in range(n):
        out[6 + j] = jac[0, j] * kp[6] * e_pm[0] + jac[1, j] * kp[7] * e_pm[1]
    for i in range(n + 6):
        out[i] += kr[i] * r[i]


@njit(**JIT_OPTIONS)
def robust_terms(y, ytr, t, spec, phi_hat, v_r):
    """The adaptive-robust law's estimate and robust term over the block ``[lo, hi)`` (as printed)::

        Phi_hat = sign (2 / sigma_r) e^{-sigma_r t} Y^T r + Phi_lower          [B 54] (printed sign -1)
        v_R = Y eps,  eps = rho e^{-sigma_r t / 2} Y^T r / (|Y^T r| + delta)   [B 52], [B 56]

    ``phi_hat`` updated in place over the block, ``v_R`` into ``v_r (6 + n,)``."""
    lo, hi = spec.rob_lo, spec.rob_hi
    decay = (2.0 / spec.sigma_r) * math.exp(-spec.sigma_r * t)
    norm = 0.0
    for c in range(lo, hi):
        norm += ytr[c] * ytr[c]
    eps_scale = spec.rho * math.exp(-0.5 * spec.sigma_r * t) / (math.sqrt(norm) + spec.delta)
    for c in range(lo, hi):
        phi_hat[c] = spec.sign * decay * ytr[c] + spec.phi_lower[c - lo]
        for i in range(v_r.shape[0]):
            v_r[i] += y[i, formed_column(spec, c)] * (eps_scale * ytr[c])


@njit(**JIT_OPTIONS)
def adaptive_update(phi_hat, ytr, dt, spec):
    """``Phi_hat += dt Gamma^-1 Y^T r`` [B 31] (explicit Euler over the period ``dt``, s) for every adapted
    parameter outside the robust block."""
    lo, hi = spec.rob_lo, spec.rob_hi
    for c in range(phi_hat.shape[0]):
        if spec.col_of[c] >= 0 and (spec.law == LAW_ADAPTIVE or c < lo or c >= hi):
            phi_hat[c] += dt * spec.gamma[c] * ytr[c]


@njit(**JIT_OPTIONS)
def env_control(x, ref, t, dt, phi_hat, vc, vcd, spec, ws, pws, rv, tau, tau_fb, tau_rob):
    """``tau (6 + n)`` of [B 30] (adaptive, ``Phi_hat += dt Gamma^-1 Y^T r`` [B 31]) or [B 51]-[B 56]
    (robust) for one state at time ``t`` (s); updates ``phi_hat`` in place (``dt``: time since the
    last update, 0 for the first). ``vc, vcd``: the measured current (NED) when ``spec.measured``.
    ``ws``: :func:`law_workspace`; ``pws``: the physics workspace
    (:func:`shoal.envs.physics.uvms_batch_kernels.workspace`)::

        tau = K0 Kp e + K_r r + Y Phi_hat + v_R        (v_R = 0 for the adaptive law)

    Only the regressor columns that are adapted (``Gamma^-1 > 0``) or robust are formed, in the same
    pass of the model kernel as ``Y Phi_hat`` (:func:`regressor_pass`); ``Y^T r`` for those into ``ws[28]``."""
    n = spec.n
    nd = n + 6
    env_reference_velocity(x, ref, spec, ws, rv)
    e_pv, e1, e_pm, _, jac, _, _, _, zr, zrd, r, rot, _ = rv
    feedback_torque(rot, jac, spec.kp, spec.kr, e_pv, e1, e_pm, r, tau_fb)
    env_setup(x, n, spec.lay, spec.geom, False, pws)
    regressor_pass(pws, ws, zr, zrd, vc, vcd, spec, phi_hat)
    y, ytr = ws[21], ws[28]
    for c in range(phi_hat.shape[0]):
        s = 0.0
        col = formed_column(spec, c)
        if col >= 0:
            for i in range(nd):
                s += y[i, col] * r[i]
        ytr[c] = s
    for i in range(nd):
        tau_rob[i] = 0.0
    if spec.law == LAW_ROBUST:
        robust_terms(y, ytr, t, spec, phi_hat, tau_rob)
    estimate_wrench(ws, spec, phi_hat, tau)  # Y Phi_hat(t), used now
    for i in range(nd):
        tau[i] += tau_fb[i] + tau_rob[i]
    adaptive_update(phi_hat, ytr, dt, spec)
    if spec.has_tau_max:
        for i in range(nd):
            tau[i] = min(max(tau[i], -spec.tau_max[i]), spec.tau_max[i])
