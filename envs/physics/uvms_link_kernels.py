"""Compiled (numba) body Jacobians of the UVMS arm chain: ``J_b(q)`` and ``J_b_dot`` of every body.

Part of the model kernels of :mod:`.uvms_kernels` (which call :func:`link_kinematics` for every
model evaluation); one environment per call, fixed-size arrays, SI units. Cache note: see
:mod:`.uvms_batch_kernels`.
"""

from __future__ import annotations

import math

from numba import njit

#: Options of every UVMS kernel (compiled once per machine into ``__pycache__``).
JIT_OPTIONS = {"cache": True, "nogil": True, "error_model": "numpy"}


@njit(**JIT_OPTIONS)
def link_kinematics(q, qd, geom, jac, jdot, kin_v, kin_m, kin_r):
    """Body Jacobians ``J (nb, 6, nd)`` and ``J_dot = sum_k dJ/dq_k q_dot_k`` of one arm state.

    ``geom = [L, base_x, base_y, base_z]``. Body 0 is the vehicle (``[I6 0]``); body ``1 + i`` is
    link ``i`` at its centre ``c_i = o_i + L/2 u_i`` in its own frame (rows of ``R_i^T``:
    ``u_i, e_y, w_i``)::

        v_i = R_i^T (v + omega x c_i + sum_j dc_i/dq_j q_dot_j),  omega_i = R_i^T omega - theta_dot_i e_y,
        dc_i/dq_j = L (sum_{j <= k < i} w_k + w_i / 2)   (j <= i),

    with ``du_k/dt = theta_dot_k w_k``, ``dw_k/dt = -theta_dot_k u_k`` for the rates. Work space:
    ``kin_v (3, n)``, ``kin_m (2, n, 3)``, ``kin_r (2, 3, 3)`` (:func:`.uvms_batch_kernels.workspace`).
    """
    n = q.shape[0]
    length = geom[0]
    jac[:] = 0.0
    jdot[:] = 0.0
    for r in range(6):
        jac[0, r, r] = 1.0
    cs, sn, td = kin_v[0], kin_v[1], kin_v[2]
    th = 0.0
    thd = 0.0
    for i in range(n):
        th += q[i]
        thd += qd[i]
        cs[i] = math.cos(th)
        sn[i] = math.sin(th)
        td[i] = thd
    ox, oz = geom[1], geom[3]
    cy = geom[2]
    oxd, ozd = 0.0, 0.0  # joint origin o_i and its rate
    rt, rtd = kin_r[0], kin_r[1]
    dc, ddc = kin_m[0], kin_m[1]  # dc_i/dq_j and d/dt dc_i/dq_j
    for i in range(n):
        c, s, w = cs[i], sn[i], td[i]
        half = 0.5 * length
        cx = ox + half * c
        cz = oz + half * s
        cxd = oxd - half * w * s
        czd = ozd + half * w * c
        # R_i^T rows u, e_y, w and their rate theta_dot [w; 0; -u]
        rt[0, 0], rt[0, 1], rt[0, 2] = c, 0.0, s
        rt[1, 0], rt[1, 1], rt[1, 2] = 0.0, 1.0, 0.0
        rt[2, 0], rt[2, 1], rt[2, 2] = -s, 0.0, c
        rtd[0, 0], rtd[0, 1], rtd[0, 2] = -w * s, 0.0, w * c
        rtd[1, 0], rtd[1, 1], rtd[1, 2] = 0.0, 0.0, 0.0
        rtd[2, 0], rtd[2, 1], rtd[2, 2] = -w * c, 0.0, -w * s
        for j in range(i + 1):
            ax = half * (-s)
            az = half * c
            bx = half * (-w * c)
            bz = half * (-w * s)
            for k in range(j, i):
                ax += length * (-sn[k])
                az += length * cs[k]
                bx += length * (-td[k] * cs[k])
                bz += length * (-td[k] * sn[k])
            dc[j, 0], dc[j, 1], dc[j, 2] = ax, 0.0, az
            ddc[j, 0], ddc[j, 1], ddc[j, 2] = bx, 0.0, bz
        body = 1 + i
        cen = (cx, cy, cz)
        cend = (cxd, 0.0, czd)
        for r in range(3):
            for m in range(3):
                jac[body, r, m] = rt[r, m]
                jac[body, 3 + r, 3 + m] = rt[r, m]
                jdot[body, r, m] = rtd[r, m]
                jdot[body, 3 + r, 3 + m] = rtd[r, m]
            # -R^T S(c): column m is -R^T (c x e_m); S(c) = [[0, -cz, cy], [cz, 0, -cx], [-cy, cx, 0]]
            for m in range(3):
                sc0 = (0.0, -cen[2], cen[1])[m]
                sc1 = (cen[2], 0.0, -cen[0])[m]
                sc2 = (-cen[1], cen[0], 0.0)[m]
                sd0 = (0.0, -cend[2], cend[1])[m]
                sd1 = (cend[2], 0.0, -cend[0])[m]
                sd2 = (-cend[1], cend[0], 0.0)[m]
                jac[body, r, 3 + m] = -(rt[r, 0] * sc0 + rt[r, 1] * sc1 + rt[r, 2] * sc2)
                jdot[body, r, 3 + m] = -(
                    rtd[r, 0] * sc0 + rtd[r, 1] * sc1 + rtd[r, 2] * sc2
                    + rt[r, 0] * sd0 + rt[r, 1] * sd1 + rt[r, 2] * sd2
                )  # fmt: skip
            for j in range(i + 1):
                jac[body, r, 6 + j] = rt[r, 0] * dc[j, 0] + rt[r, 2] * dc[j, 2]
                jdot[body, r, 6 + j] = (
                    rtd[r, 0] * dc[j, 0] + rtd[r, 2] * dc[j, 2] + rt[r, 0] * ddc[j, 0] + rt[r, 2] * ddc[j, 2]
                )
        for j in range(i + 1):
            jac[body, 4, 6 + j] = -1.0
        ox += length * c
        oz += length * s
        oxd += -length * w * s
        ozd += length * w * c
