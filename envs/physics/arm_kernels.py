"""Compiled (numba) planar-arm kinematics and sub-task criteria of one environment [B 8]-[B 13], [B 85]-[B 91].

The per-environment counterparts of :mod:`.arm` that the compiled sub-region law
(:mod:`shoal.controllers.uvms_kernels`) calls at every control period. Frames and conventions as in
:mod:`.arm`: cumulative link angles ``theta_i = q_0 + ... + q_i``, end-effector task = position in
the vehicle's x-z plane (``J_M`` is ``2 x n``, rows x and z). Units: m, rad.

Every function writes into caller-owned arrays (no allocation); ``th``/``td`` work vectors hold the
cumulative angles and rates.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .uvms_kernels import JIT_OPTIONS

#: Step (rad) of the central difference of the manipulability gradient along ``q_dot`` (:func:`subtask_velocity`).
FD_STEP = 1e-6

__all__ = [
    "FD_STEP",
    "end_effector_batch",
    "end_effector_xz",
    "joint_limit_batch",
    "joint_limit_gradient_hessian",
    "manipulability_gradient",
    "subtask_batch",
    "subtask_velocity",
    "task_jacobian",
    "task_jacobian_batch",
    "task_jacobian_dot",
]


@njit(**JIT_OPTIONS)
def _cumulative(q, th):
    s = 0.0
    for i in range(q.shape[0]):
        s += q[i]
        th[i] = s


@njit(**JIT_OPTIONS)
def end_effector_xz(q, length, base, th, out):
    """End-effector position ``(3,)`` in the vehicle frame: ``base + L sum_i u_i`` [B 8] (y = base's)."""
    _cumulative(q, th)
    sx = 0.0
    sz = 0.0
    for i in range(q.shape[0]):
        sx += math.cos(th[i])
        sz += math.sin(th[i])
    out[0] = base[0] + length * sx
    out[1] = base[1]
    out[2] = base[2] + length * sz


@njit(**JIT_OPTIONS)
def task_jacobian(q, length, th, jac):
    """``J_M (2, n)`` [B 9]-[B 10]: column ``j`` is ``L sum_{k >= j} [-sin theta_k, cos theta_k]``."""
    _cumulative(q, th)
    n = q.shape[0]
    sx = 0.0
    sz = 0.0
    for j in range(n - 1, -1, -1):
        sx += math.sin(th[j])
        sz += math.cos(th[j])
        jac[0, j] = -length * sx
        jac[1, j] = length * sz


@njit(**JIT_OPTIONS)
def task_jacobian_dot(q, qd, length, th, td, jd):
    """``J_M_dot (2, n)``: column ``j`` is ``-L sum_{k >= j} theta_dot_k [cos theta_k, sin theta_k]``."""
    _cumulative(q, th)
    _cumulative(qd, td)
    n = q.shape[0]
    sx = 0.0
    sz = 0.0
    for j in range(n - 1, -1, -1):
        sx += math.cos(th[j]) * td[j]
        sz += math.sin(th[j]) * td[j]
        jd[0, j] = -length * sx
        jd[1, j] = -length * sz


@njit(**JIT_OPTIONS)
def manipulability_gradient(q, length, sqrt_form, th, rev, jac, out):
    """Analytic ``dH/dq (n,)`` of ``H = det(J J^T)`` [B 91] (``sqrt_form``: ``sqrt(det(J J^T))`` [B 86]).

    ``d det(A)/dq_k = 2 det(A) tr(A^-1 dJ/dq_k J^T)``, ``A = J J^T``, with
    ``d col_j / dq_k = -L sum_{m >= max(j, k)} [cos theta_m, sin theta_m]`` (reverse sums in
    ``rev (2, n)``). Returns ``det(A)``."""
    n = q.shape[0]
    task_jacobian(q, length, th, jac)
    sc = 0.0
    ss = 0.0
    for m in range(n - 1, -1, -1):
        sc += math.cos(th[m])
        ss += math.sin(th[m])
        rev[0, m] = sc
        rev[1, m] = ss
    a00 = a01 = a11 = 0.0
    for j in range(n):
        a00 += jac[0, j] * jac[0, j]
        a01 += jac[0, j] * jac[1, j]
        a11 += jac[1, j] * jac[1, j]
    det = a00 * a11 - a01 * a01
    i00, i01, i11 = a11 / det, -a01 / det, a00 / det
    for k in range(n):
        tr = 0.0
        for j in range(n):
            m = max(j, k)
            b0 = i00 * jac[0, j] + i01 * jac[1, j]  # (A^-1 J)[:, j]
            b1 = i01 * jac[0, j] + i11 * jac[1, j]
            tr += -length * (rev[0, m] * b0 + rev[1, m] * b1)
        out[k] = 2.0 * det * tr
    if sqrt_form:
        scale = 2.0 * math.sqrt(max(det, 1e-300))
        for k in range(n):
            out[k] /= scale
    return det


@njit(**JIT_OPTIONS)
def joint_limit_gradient_hessian(q, q_min, q_max, c, grad, hess_diag):
    """Gradient and Hessian diagonal of ``H_jl = sum_i (1/4)(q_max - q_min)^2 / (C_i g_i)`` [B 87],
    ``g_i = (q_max - q_i)(q_i - q_min)``: ``k (2 q - q_max - q_min) / g^2`` and ``k (2/g^2 + 2 g'^2/g^3)``."""
    for i in range(q.shape[0]):
        g = (q_max[i] - q[i]) * (q[i] - q_min[i])
        span2 = (q_max[i] - q_min[i]) ** 2
        gp = q_max[i] + q_min[i] - 2.0 * q[i]
        grad[i] = 0.25 * span2 * (2.0 * q[i] - q_max[i] - q_min[i]) / (c[i] * g * g)
        hess_diag[i] = 0.25 * span2 / c[i] * (2.0 / g**2 + 2.0 * gp**2 / g**3)


@njit(**JIT_OPTIONS)
def subtask_velocity(q, qd, length, w_man, w_jl, sqrt_man, q_min, q_max, c_jl, k_sub, work, z, z_dot):
    """``z = k grad H`` [B 13] and its rate ``k (d^2 H/dq^2) q_dot`` for ``H = a_man H_man - a_jl H_jl``
    ([B 85]-[B 87], [B 91]); the manipulability Hessian by a central difference of its analytic gradient
    (step :data:`FD_STEP` rad along ``q_dot``). ``work (7, n)``: rows ``th, qs, g1, g2, rev (2), jac (2)``."""
    n = q.shape[0]
    th, qs, g1, g2 = work[0], work[1], work[2], work[3]
    rev, jac = work[4:6], work[6:8]
    for i in range(n):
        z[i] = 0.0
        z_dot[i] = 0.0
    if w_man > 0.0:
        manipulability_gradient(q, length, sqrt_man, th, rev, jac, g1)
        for i in range(n):
            z[i] += w_man * g1[i]
        for i in range(n):
            qs[i] = q[i] + FD_STEP * qd[i]
        manipulability_gradient(qs, length, sqrt_man, th, rev, jac, g1)
        for i in range(n):
            qs[i] = q[i] - FD_STEP * qd[i]
        manipulability_gradient(qs, length, sqrt_man, th, rev, jac, g2)
        for i in range(n):
            z_dot[i] += w_man * (g1[i] - g2[i]) / (2.0 * FD_STEP)
    if w_jl > 0.0:
        joint_limit_gradient_hessian(q, q_min, q_max, c_jl, g1, g2)
        for i in range(n):
            z[i] -= w_jl * g1[i]
            z_dot[i] -= w_jl * g2[i] * qd[i]
    for i in range(n):
        z[i] *= k_sub
        z_dot[i] *= k_sub


# ---------------------------------------------------------------- batch entry points (rows of (B, n))


@njit(**JIT_OPTIONS)
def end_effector_batch(qs, length, base, out):
    """:func:`end_effector_xz` for every row of ``qs (B, n)`` into ``out (B, 3)``."""
    th = np.empty(qs.shape[1])
    for b in range(qs.shape[0]):
        end_effector_xz(qs[b], length, base, th, out[b])


@njit(**JIT_OPTIONS)
def task_jacobian_batch(qs, qds, length, with_rate, jac, jd):
    """:func:`task_jacobian` (and with ``with_rate`` :func:`task_jacobian_dot`) for every row."""
    n = qs.shape[1]
    th = np.empty(n)
    td = np.empty(n)
    for b in range(qs.shape[0]):
        task_jacobian(qs[b], length, th, jac[b])
        if with_rate:
            task_jacobian_dot(qs[b], qds[b], length, th, td, jd[b])


@njit(**JIT_OPTIONS)
def joint_limit_batch(qs, q_min, q_max, c, grad, hess_diag):
    """:func:`joint_limit_gradient_hessian` for every row of ``qs (B, n)``."""
    for b in range(qs.shape[0]):
        joint_limit_gradient_hessian(qs[b], q_min, q_max, c, grad[b], hess_diag[b])


@njit(**JIT_OPTIONS)
def subtask_batch(qs, qds, length, w_man, w_jl, sqrt_man, q_min, q_max, c_jl, k_sub, z, z_dot):
    """:func:`subtask_velocity` for every row of ``qs, qds (B, n)``."""
    work = np.empty((8, qs.shape[1]))
    for b in range(qs.shape[0]):
        subtask_velocity(qs[b], qds[b], length, w_man, w_jl, sqrt_man, q_min, q_max, c_jl, k_sub, work, z[b], z_dot[b])
