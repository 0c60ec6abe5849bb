"""The compiled Hildreth solver gives, bit for bit, what the numpy loop it replaced gave.

The reference below is that loop (``shoal.controllers.safety_filter.hildreth`` before it was compiled),
kept here only to check the kernel against it: on random problems (feasible, infeasible, degenerate
rows, every sweep budget) and on the problems a filtered ``ismail2012-disturbed`` rollout poses.
:func:`sweeps` runs the kernel alone; ``hildreth`` solves the problems it leaves unconverged exactly
(``least_distance``, tested in ``test_safety_filter.py``), and is the kernel wherever it converged.
"""

from __future__ import annotations

import numpy as np
import pytest

from shoal.baselines.rollout import rollout
from shoal.controllers import safety_filter
from shoal.controllers.safety_filter import MAX_SWEEPS, TOLERANCE, hildreth
from shoal.controllers.safety_kernels import hildreth_batch


def numpy_hildreth(u_nom, g, c, max_sweeps=MAX_SWEEPS):
    u = u_nom.copy()
    todo = np.arange(u.shape[0])
    uu, gg, cc = u, g, c
    lam = np.zeros(c.shape)
    norm2 = np.maximum((g * g).sum(axis=2), 1e-12)
    m = c.shape[1]
    for _ in range(max_sweeps):
        for r in range(m):
            gr = gg[:, r]
            step = (cc[:, r] - (gr * uu).sum(axis=1)) / norm2[:, r]
            new = np.maximum(lam[:, r] + step, 0.0)
            uu += (new - lam[:, r])[:, None] * gr
            lam[:, r] = new
        slack = (gg * uu[:, None, :]).sum(axis=2) - cc
        done = (slack >= -TOLERANCE).all(axis=1) & ((lam * np.maximum(slack, 0.0)).max(axis=1) <= TOLERANCE)
        u[todo] = uu
        if done.all():
            break
        keep = ~done
        todo, uu, gg, cc, lam, norm2 = todo[keep], uu[keep], gg[keep], cc[keep], lam[keep], norm2[keep]
    ok = ((g * u[:, None, :]).sum(axis=2) - c >= -TOLERANCE).all(axis=1)
    return u, ok


def sweeps(u_nom, g, c, max_sweeps=MAX_SWEEPS):
    """The compiled sweeps alone: ``(u, ok, converged)``."""
    u, ok, conv = np.empty_like(u_nom), np.empty(len(u_nom), bool), np.empty(len(u_nom), bool)
    hildreth_batch(*(np.ascontiguousarray(a, dtype=float) for a in (u_nom, g, c)), max_sweeps, TOLERANCE, u, ok, conv)
    return u, ok, conv


def _problems(rng, k, m, d=6, feasible=True):
    g = rng.standard_normal((k, m, d)) * 10 ** rng.uniform(-3, 2, (k, m, 1))
    g[:, 0] *= rng.random((k, 1)) < 0.8  # some all-zero rows (the norm's floor)
    x = rng.standard_normal((k, d))
    c = np.einsum("kmd,kd->km", g, x) - (rng.uniform(0, 0.5, (k, m)) if feasible else -rng.uniform(0, 2, (k, m)))
    return rng.standard_normal((k, d)) * 3, g, c


@pytest.mark.parametrize("n_sweeps", [1, 7, MAX_SWEEPS, 2000])
@pytest.mark.parametrize("feasible", [True, False])
def test_bit_for_bit_on_random_problems(n_sweeps, feasible):
    rng = np.random.default_rng(n_sweeps + 10 * feasible)
    for m in (1, 4, 14):
        u_nom, g, c = _problems(rng, 300, m, feasible=feasible)
        u, ok, conv = sweeps(u_nom, g, c, max_sweeps=n_sweeps)
        u_ref, ok_ref = numpy_hildreth(u_nom, g, c, max_sweeps=n_sweeps)
        np.testing.assert_array_equal(u, u_ref)
        np.testing.assert_array_equal(ok, ok_ref)
        if feasible and n_sweeps > 1:
            assert ok.any()
        u_pub, ok_pub = hildreth(u_nom, g, c, max_sweeps=n_sweeps)  # the kernel where it converged
        np.testing.assert_array_equal(u_pub[conv], u_ref[conv])
        if feasible:  # and feasible everywhere: the rest solved exactly
            assert ok_pub.all()


def test_bit_for_bit_on_the_problems_of_a_filtered_rollout(monkeypatch):
    posed = []
    original = safety_filter.hildreth

    def recording(u_nom, g, c, max_sweeps=MAX_SWEEPS):
        posed.append((u_nom.copy(), g.copy(), c.copy()))
        return original(u_nom, g, c, max_sweeps)

    monkeypatch.setattr(safety_filter, "hildreth", recording)
    rollout("ismail2012-disturbed", "adaptive", seed=2000003, record=False,
            overrides={"duration": 8.0, "safety_filter": "cbf"})  # fmt: skip
    assert sum(p[0].shape[0] for p in posed) > 50  # the transit poses many problems
    for u_nom, g, c in posed:
        u, ok, _ = sweeps(u_nom, g, c)
        u_ref, ok_ref = numpy_hildreth(u_nom, g, c)
        np.testing.assert_array_equal(u, u_ref)
        np.testing.assert_array_equal(ok, ok_ref)


def test_each_problem_is_solved_alone():
    rng = np.random.default_rng(5)
    u_nom, g, c = _problems(rng, 50, 8)
    u, ok = hildreth(u_nom, g, c)
    for k in (0, 17, 49):
        u1, ok1 = hildreth(u_nom[k : k + 1], g[k : k + 1], c[k : k + 1])
        np.testing.assert_array_equal(u1[0], u[k])
        assert ok1[0] == ok[k]
