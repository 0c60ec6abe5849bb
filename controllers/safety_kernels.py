"""Compiled (numba) Hildreth solver of the CBF filter's small QPs, one problem after another.

:func:`hildreth_batch` is the arithmetic of :func:`shoal.controllers.safety_filter.hildreth` per
problem: dual coordinate ascent over the rows of ``g u >= c`` (``u`` of dimension ``d``, ``m`` rows:
the barrier rows of one vehicle, then its thruster rows), every operation in the order numpy applies
it to the batch (sums over ``d`` left to right, as numpy's reduction over a short contiguous axis;
``max(x, 0)`` as ``np.maximum``), so its results are those of the former numpy loop bit for bit
(tested on random and on recorded filter problems). Each problem stops on its own when the KKT
conditions hold within ``tol`` or after ``max_sweeps`` sweeps. Compiled once per machine into
``__pycache__`` (``cache=True``).
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["hildreth_batch"]

_JIT = {"cache": True, "nogil": True, "error_model": "numpy"}


@njit(**_JIT)
def _maximum0(x):
    """``np.maximum(x, 0.0)`` (NaN propagates; ``x`` is kept when equal)."""
    return x if (x >= 0.0 or x != x) else 0.0


@njit(**_JIT)
def _row_dot(g, k, r, u):
    """``sum_j g[k, r, j] u[j]``, left to right."""
    s = g[k, r, 0] * u[0]
    for j in range(1, u.shape[0]):
        s = s + g[k, r, j] * u[j]
    return s


@njit(**_JIT)
def hildreth_batch(u_nom, g, c, max_sweeps, tol, u_out, ok_out, converged_out):
    """``u_out[k] = argmin |u - u_nom[k]|^2 s.t. g[k] u >= c[k]`` for every problem ``k`` (``u_nom (K, d)``,
    ``g (K, m, d)``, ``c (K, m)``); ``ok_out[k]``: ``u_out[k]`` satisfies every row within ``tol``;
    ``converged_out[k]``: the KKT conditions held within ``tol`` before ``max_sweeps``."""
    n_prob, m, d = g.shape
    lam = np.empty(m)
    norm2 = np.empty(m)
    slack = np.empty(m)
    u = np.empty(d)
    for k in range(n_prob):
        for j in range(d):
            u[j] = u_nom[k, j]
        for r in range(m):
            lam[r] = 0.0
            s = g[k, r, 0] * g[k, r, 0]
            for j in range(1, d):
                s = s + g[k, r, j] * g[k, r, j]
            norm2[r] = s if (s >= 1e-12 or s != s) else 1e-12  # np.maximum(s, 1e-12)
        converged = False
        for _ in range(max_sweeps):
            for r in range(m):
                step = (c[k, r] - _row_dot(g, k, r, u)) / norm2[r]
                new = _maximum0(lam[r] + step)
                delta = new - lam[r]
                for j in range(d):
                    u[j] = u[j] + delta * g[k, r, j]
                lam[r] = new
            feasible = True
            worst = -np.inf
            for r in range(m):
                slack[r] = _row_dot(g, k, r, u) - c[k, r]
                if not slack[r] >= -tol:
                    feasible = False
                comp = lam[r] * _maximum0(slack[r])
                if comp > worst or comp != comp:
                    worst = comp
            if feasible and worst <= tol:
                converged = True
                break
        ok = True
        for r in range(m):
            if not _row_dot(g, k, r, u) - c[k, r] >= -tol:
                ok = False
        for j in range(d):
            u_out[k, j] = u[j]
        ok_out[k] = ok
        converged_out[k] = converged
