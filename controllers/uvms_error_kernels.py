"""Compiled error terms of the UVMS sub-region laws, one environment per call: the sub-region
potential and error [B 45]-[B 48], the attitude error quaternion [B 23], the pseudo-inverse and
null-space projector of the end-effector task [B 11]-[B 12] and their rates. Called by
:mod:`.uvms_kernels` (the sub-task velocity [B 13] is :func:`shoal.envs.physics.arm_kernels.subtask_velocity`,
shared with :class:`shoal.envs.tasks.uvms_task.SubTask`). Units: SI.

Regions are intersections of quadratic sub-regions, rows ``[b, w_x, w_y, w_z, c, s, centre (3)]``
with ``f = s (sum_i w_i d_i^2 - c)`` (:func:`.uvms_spec.region_rows`).
"""

from __future__ import annotations

from numba import njit

from shoal.envs.physics.uvms_kernels import JIT_OPTIONS

__all__ = [
    "attitude_error",
    "cross_component",
    "intersection_potential",
    "null_space_term",
    "pseudo_inverse_and_null_space",
    "pseudo_inverse_rate",
]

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
def cross_component(a, b, i):
    """Component ``i`` of ``a x b`` (3-vectors)."""
    if i == 0:
        return a[1] * b[2] - a[2] * b[1]
    if i == 1:
        return a[2] * b[0] - a[0] * b[2]
    return a[0] * b[1] - a[1] * b[0]


@njit(**JIT_OPTIONS)
def pseudo_inverse_and_null_space(jac, jp, nsp):
    """``J^+ = J^T (J J^T)^-1`` [B 12] into ``jp (n, 2)`` and ``I - J^+ J`` [B 11] into ``nsp (n, n)``;
    returns ``det(J J^T)`` and the entries ``(i00, i01, i11)`` of ``(J J^T)^-1``."""
    n = jac.shape[1]
    a00 = a01 = a11 = 0.0
    for j in range(n):
        a00 += jac[0, j] * jac[0, j]
        a01 += jac[0, j] * jac[1, j]
        a11 += jac[1, j] * jac[1, j]
    det = a00 * a11 - a01 * a01
    i00, i01, i11 = a11 / det, -a01 / det, a00 / det
    for j in range(n):
        jp[j, 0] = jac[0, j] * i00 + jac[1, j] * i01
        jp[j, 1] = jac[0, j] * i01 + jac[1, j] * i11
    for i in range(n):
        for j in range(n):
            nsp[i, j] = (1.0 if i == j else 0.0) - (jp[i, 0] * jac[0, j] + jp[i, 1] * jac[1, j])
    return det, i00, i01, i11


@njit(**JIT_OPTIONS)
def null_space_term(nsp, z, i):
    """Row ``i`` of ``(I - J^+ J) z`` [B 11], [B 13], [B 26]: the sub-task moved into the null space of ``J_M``."""
    s = 0.0
    for j in range(z.shape[0]):
        s += nsp[i, j] * z[j]
    return s


@njit(**JIT_OPTIONS)
def pseudo_inverse_rate(jac, jd, jp, inv, jp_dot, nsp_dot):
    """``d/dt J^+ = J_dot^T A^-1 - J^+ (J_dot J^T + J J_dot^T) A^-1`` (``A = J J^T``, ``inv = (i00, i01, i11)``)
    into ``jp_dot (n, 2)`` and ``d/dt (I - J^+ J) = -(d/dt J^+ J + J^+ J_dot)`` into ``nsp_dot (n, n)``."""
    n = jac.shape[1]
    i00, i01, i11 = inv
    b00 = b01 = b11 = 0.0
    for j in range(n):
        b00 += 2.0 * jd[0, j] * jac[0, j]
        b01 += jd[0, j] * jac[1, j] + jac[0, j] * jd[1, j]
        b11 += 2.0 * jd[1, j] * jac[1, j]
    for i in range(n):
        t0 = jd[0, i] - (jp[i, 0] * b00 + jp[i, 1] * b01)
        t1 = jd[1, i] - (jp[i, 0] * b01 + jp[i, 1] * b11)
        jp_dot[i, 0] = t0 * i00 + t1 * i01
        jp_dot[i, 1] = t0 * i01 + t1 * i11
    for i in range(n):
        for j in range(n):
            nsp_dot[i, j] = -(jp_dot[i, 0] * jac[0, j] + jp_dot[i, 1] * jac[1, j]
                              + jp[i, 0] * jd[0, j] + jp[i, 1] * jd[1, j])  # fmt: skip
