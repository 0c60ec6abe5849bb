"""Compiled batch entry points of the UVMS model: RK4 step (and the semi-implicit Euler step of the
``integrator`` option), state derivative, ``lhs``, regressor,
body Jacobians and mass matrix for every environment of a batch ``(B, ...)``.

Each loops over the environments with the per-environment model of :mod:`.uvms_kernels` and one
:func:`workspace` per call (no allocation per model evaluation), so environment ``b`` of a batch is
bit-identical to a lone environment. Inputs are float64 C-contiguous arrays prepared by the
wrappers (:mod:`.uvms_dynamics`, :mod:`.uvms_plant`). Units: SI.

Cache: numba's on-disk cache (``cache=True``) keys each entry point on the content hash of its own
source file only (numba 0.68; not its modification time, so ``touch`` does not invalidate it), so
after an edit of :mod:`.uvms_kernels` alone the entry points here, and those of
:mod:`shoal.controllers.uvms_loop_kernels`, would load their old machine code: delete the caches
(``find . -name '*.nb[ic]' -delete`` in a checkout). Installed copies never change, so they are not
affected.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .uvms_kernels import JIT_OPTIONS, env_lhs, env_mass, env_regressor, env_setup, solve_spd
from .uvms_link_kernels import link_kinematics


@njit(**JIT_OPTIONS)
def workspace(n):
    """Work arrays of one environment's model evaluation for an ``n``-link arm (allocated once per batch
    call): ``J, J_dot (nb, 6, nd)``, ``zeta``, ``R (3, 3)``, ``k_b (nb, 3)``, ``lhs``, ``M (nd, nd)``,
    ``rhs``, ``zeta_dot``, link-kinematics work, body vectors ``(10, 12)`` (rows
    :data:`.uvms_kernels.VEL` ...), Cholesky factor and vector, the mass matrix's work ``(6, nd)``."""
    nb, nd = n + 1, n + 6
    return (np.zeros((nb, 6, nd)), np.zeros((nb, 6, nd)), np.zeros(nd), np.zeros((3, 3)), np.zeros((nb, 3)),
            np.zeros(nd), np.zeros((nd, nd)), np.zeros(nd), np.zeros(nd),
            np.zeros((3, n)), np.zeros((2, n, 3)), np.zeros((2, 3, 3)), np.zeros((10, 12)),
            np.zeros((nd, nd)), np.zeros(nd), np.zeros((6, nd)))  # fmt: skip


@njit(**JIT_OPTIONS)
def env_derivative(x, n, lay, geom, tau, vc, vcd, with_current, terms, mass_b, ws, out):
    """``d state/dt = [R(e) v, 1/2 E(e) omega, nu_dot, q_dot, q_ddot]`` ``(13 + 2 n,)`` of one
    environment, ``zeta_dot = M(q)^-1 (tau - lhs(zeta, a = 0))`` (forward dynamics); ``ws``: :func:`workspace`."""
    jac, zeta, rot, h, mass, rhs, zd = ws[0], ws[2], ws[3], ws[5], ws[6], ws[7], ws[8]
    env_setup(x, n, lay, geom, False, ws)
    env_lhs(ws, zeta, zeta, False, vc, vcd, with_current, terms, 0, h)
    env_mass(jac, mass_b, mass, ws[15])
    for i in range(zeta.shape[0]):
        rhs[i] = tau[i] - h[i]
    solve_spd(mass, rhs, zd, ws[13], ws[14])
    p0, e0 = lay[0], lay[1]
    for r in range(3):
        out[p0 + r] = rot[r, 0] * zeta[0] + rot[r, 1] * zeta[1] + rot[r, 2] * zeta[2]
    w, ex, ey, ez = x[e0], x[e0 + 1], x[e0 + 2], x[e0 + 3]
    p, qq, r_ = 0.5 * zeta[3], 0.5 * zeta[4], 0.5 * zeta[5]
    out[e0] = -(ex * p + ey * qq + ez * r_)
    out[e0 + 1] = w * p + ey * r_ - ez * qq
    out[e0 + 2] = w * qq + ez * p - ex * r_
    out[e0 + 3] = w * r_ + ex * qq - ey * p
    for r in range(6):
        out[lay[2] + r] = zd[r]
    for j in range(n):
        out[lay[3] + j] = zeta[6 + j]
        out[lay[4] + j] = zd[6 + j]


@njit(**JIT_OPTIONS)
def rk4_env(x, n, lay, geom, tau, dt, vcs, vcds, with_current, terms, mass_b, ws, work, out):
    """One RK4 step of ``dt`` of one environment ``x (S,)`` with ``tau (nd,)`` held into ``out (S,)``;
    the current ``vcs, vcds (3, 3)`` (NED) at the stage times ``t, t + dt/2, t + dt``;
    quaternion renormalised. ``work (5, S)``: stage derivatives and the stage state."""
    size = x.shape[0]
    h = 0.5 * dt
    k1, k2, k3, k4, xt = work[0], work[1], work[2], work[3], work[4]
    env_derivative(x, n, lay, geom, tau, vcs[0], vcds[0], with_current, terms, mass_b, ws, k1)
    for i in range(size):
        xt[i] = x[i] + h * k1[i]
    env_derivative(xt, n, lay, geom, tau, vcs[1], vcds[1], with_current, terms, mass_b, ws, k2)
    for i in range(size):
        xt[i] = x[i] + h * k2[i]
    env_derivative(xt, n, lay, geom, tau, vcs[1], vcds[1], with_current, terms, mass_b, ws, k3)
    for i in range(size):
        xt[i] = x[i] + dt * k3[i]
    env_derivative(xt, n, lay, geom, tau, vcs[2], vcds[2], with_current, terms, mass_b, ws, k4)
    for i in range(size):
        out[i] = x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    e0 = lay[1]
    norm = math.sqrt(out[e0] * out[e0] + out[e0 + 1] * out[e0 + 1] + out[e0 + 2] * out[e0 + 2]
                     + out[e0 + 3] * out[e0 + 3])  # fmt: skip
    for i in range(e0, e0 + 4):
        out[i] = out[i] / norm


@njit(**JIT_OPTIONS)
def euler_env(x, n, lay, geom, tau, dt, vcs, vcds, with_current, terms, mass_b, ws, work, out):
    """One semi-implicit (symplectic) Euler step of ``dt``: one model evaluation at ``x`` (the current
    ``vcs[0], vcds[0]`` at ``t``), the velocities advanced first, ``nu' = nu + dt nu_dot``,
    ``q_dot' = q_dot + dt q_ddot``, then the pose with them at ``x``'s attitude, ``p' = p + dt R(e) v'``,
    ``e' = e + dt E(e) omega' / 2``, ``q' = q + dt q_dot'``; quaternion renormalised. ``work`` as in
    :func:`rk4_env` (row 0 used)."""
    k1 = work[0]
    env_derivative(x, n, lay, geom, tau, vcs[0], vcds[0], with_current, terms, mass_b, ws, k1)
    rot = ws[3]
    p0, e0, v0, q0, w0 = lay[0], lay[1], lay[2], lay[3], lay[4]
    for r in range(6):
        out[v0 + r] = x[v0 + r] + dt * k1[v0 + r]
    for j in range(n):
        out[w0 + j] = x[w0 + j] + dt * k1[w0 + j]
        out[q0 + j] = x[q0 + j] + dt * out[w0 + j]
    u, v, w = out[v0], out[v0 + 1], out[v0 + 2]
    for r in range(3):
        out[p0 + r] = x[p0 + r] + dt * (rot[r, 0] * u + rot[r, 1] * v + rot[r, 2] * w)
    qw, ex, ey, ez = x[e0], x[e0 + 1], x[e0 + 2], x[e0 + 3]
    p, qq, r_ = 0.5 * dt * out[v0 + 3], 0.5 * dt * out[v0 + 4], 0.5 * dt * out[v0 + 5]
    out[e0] = qw - (ex * p + ey * qq + ez * r_)
    out[e0 + 1] = ex + qw * p + ey * r_ - ez * qq
    out[e0 + 2] = ey + qw * qq + ez * p - ex * r_
    out[e0 + 3] = ez + qw * r_ + ex * qq - ey * p
    norm = math.sqrt(out[e0] * out[e0] + out[e0 + 1] * out[e0 + 1] + out[e0 + 2] * out[e0 + 2]
                     + out[e0 + 3] * out[e0 + 3])  # fmt: skip
    for i in range(e0, e0 + 4):
        out[i] = out[i] / norm


@njit(**JIT_OPTIONS)
def plant_step_env(method, x, n, lay, geom, tau, dt, vcs, vcds, with_current, terms, mass_b, ws, work, out):
    """One plant step by ``method``: 0 :func:`rk4_env`, 1 :func:`euler_env`."""
    if method == 0:
        rk4_env(x, n, lay, geom, tau, dt, vcs, vcds, with_current, terms, mass_b, ws, work, out)
    else:
        euler_env(x, n, lay, geom, tau, dt, vcs, vcds, with_current, terms, mass_b, ws, work, out)


@njit(**JIT_OPTIONS)
def rk4_batch(xs, n, lay, geom, taus, dt, vcs, vcds, with_current, terms, mass_b, out):
    """:func:`rk4_env` for every environment of ``xs (B, S)`` with ``taus (B, nd)``; the current
    ``vcs, vcds (B, 3, 3)`` at the stage times."""
    work = np.empty((5, xs.shape[1]))
    ws = workspace(n)
    for b in range(xs.shape[0]):
        rk4_env(xs[b], n, lay, geom, taus[b], dt, vcs[b], vcds[b], with_current, terms, mass_b, ws, work, out[b])


@njit(**JIT_OPTIONS)
def derivative_batch(xs, n, lay, geom, taus, vcs, vcds, with_current, terms, mass_b, out):
    """:func:`env_derivative` for every environment of ``xs (B, S)``."""
    ws = workspace(n)
    for b in range(xs.shape[0]):
        env_derivative(xs[b], n, lay, geom, taus[b], vcs[b], vcds[b], with_current, terms, mass_b, ws, out[b])


@njit(**JIT_OPTIONS)
def lhs_batch(xs, n, lay, geom, vs, as_, has_a, vcs, vcds, with_current, terms, out):
    """:func:`env_lhs` for every environment (``vs, as_ (B, nd)``)."""
    ws = workspace(n)
    for b in range(xs.shape[0]):
        env_setup(xs[b], n, lay, geom, False, ws)
        env_lhs(ws, vs[b], as_[b], has_a, vcs[b], vcds[b], with_current, terms, 0, out[b])


@njit(**JIT_OPTIONS)
def lhs_sets_batch(xs, n, lay, geom, vs, as_, sets, terms, out):
    """:func:`env_lhs` without current for every row ``b``, with parameter set ``sets[b]`` of ``terms``
    (one model per row: the per-episode nominal models of a batch in one call)."""
    ws = workspace(n)
    still = np.zeros(3)
    for b in range(xs.shape[0]):
        env_setup(xs[b], n, lay, geom, False, ws)
        env_lhs(ws, vs[b], as_[b], True, still, still, False, terms, sets[b], out[b])


@njit(**JIT_OPTIONS)
def regressor_batch(xs, n, lay, geom, vs, as_, still, blockdiag, vcs, vcds, with_current, unit, out):
    """:func:`env_regressor` for every environment (``still``: the vehicle velocity taken as zero)."""
    ws = workspace(n)
    counts = np.full(n + 1, unit[0].shape[1])
    for b in range(xs.shape[0]):
        env_setup(xs[b], n, lay, geom, still, ws)
        env_regressor(ws, vs[b], as_[b], vcs[b], vcds[b], with_current, blockdiag, unit, counts, out[b])


@njit(**JIT_OPTIONS)
def jacobians_batch(qs, qds, geom, jac, jdot):
    """:func:`link_kinematics` for every environment (``jac, jdot (B, nb, 6, nd)``)."""
    ws = workspace(qs.shape[1])
    for b in range(qs.shape[0]):
        link_kinematics(qs[b], qds[b], geom, jac[b], jdot[b], ws[9], ws[10], ws[11])


@njit(**JIT_OPTIONS)
def mass_batch(qs, geom, mass_b, out):
    """``M(q)`` for every environment ``(B, nd, nd)``."""
    n = qs.shape[1]
    ws = workspace(n)
    zero = np.zeros(n)
    for b in range(qs.shape[0]):
        link_kinematics(qs[b], zero, geom, ws[0], ws[1], ws[9], ws[10], ws[11])
        env_mass(ws[0], mass_b, out[b], ws[15])
