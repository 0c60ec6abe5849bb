"""The CBF safety filter: the barrier condition step by step on random states (checked
against the plant's own acceleration, not the filter's model), solvers agreeing, the
thruster limits, a closed-loop rollout, and bit-identical results with the filter off."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from shoal.baselines.rollout import rollout
from shoal.controllers.safety_filter import CBFSafetyFilter, NeighbourEstimate, SafetyConfig, hildreth, proxqp_solve
from shoal.envs.physics.integrator import acceleration
from shoal.envs.physics.state import VehicleState
from shoal.envs.tasks.obstacles import Obstacles, ObstacleSpec
from shoal.envs.tasks.scenarios import get_scenario
from shoal.envs.world import MultiAUVWorld, plant_for

K1, K2 = 1.0, 1.5


def random_states(rng: np.random.Generator, b: int, n: int, spread: float = 1.2) -> VehicleState:
    pos = rng.uniform(-spread, spread, (b, n, 3))
    euler = rng.uniform(-0.3, 0.3, (b, n, 3))
    lin = rng.uniform(-0.4, 0.4, (b, n, 3))
    ang = rng.uniform(-0.2, 0.2, (b, n, 3))
    return VehicleState.from_fields(pos, euler=euler, velocity=np.concatenate([lin, ang], axis=-1))


def ned_acceleration(plant, state: VehicleState, tau: np.ndarray) -> np.ndarray:
    """``pddot = R (vdot + omega x v)`` from the plant's own dynamics."""
    nudot = acceleration(plant, state.data, tau)
    body = nudot[..., :3] + np.cross(state.angular_velocity, state.linear_velocity)
    return np.einsum("...ij,...j->...i", state.rotation, body)


def pair_condition(state, pddot, d) -> np.ndarray:
    """``hddot + (k1 + k2) hdot + k1 k2 h`` of every pair ``(B, N, N)`` (NaN on the diagonal)."""
    p = state.position
    v = np.einsum("bnij,bnj->bni", state.rotation, state.linear_velocity)
    r = p[:, :, None] - p[:, None]
    w = v[:, :, None] - v[:, None]
    a = pddot[:, :, None] - pddot[:, None]
    dist = np.linalg.norm(r, axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        n = r / dist[..., None]
        nw = (n * w).sum(-1)
        hdd = (n * a).sum(-1) + ((w * w).sum(-1) - nw**2) / dist
        out = hdd + (K1 + K2) * nw + K1 * K2 * (dist - d)
    n_veh = p.shape[1]
    out[:, np.arange(n_veh), np.arange(n_veh)] = np.nan
    return out


@pytest.mark.parametrize("seed", range(5))
def test_pair_barrier_condition_holds_on_random_states(seed: int) -> None:
    rng = np.random.default_rng(seed)
    plant = plant_for(get_scenario("ismail2012"))
    cfg = SafetyConfig(0.6, 0.1, K1, K2)
    filt = CBFSafetyFilter(plant, cfg, thruster_limits=False)
    state = random_states(rng, 64, 4)
    tau = rng.uniform(-1, 1, (64, 4, 6)) * filt.tau_max
    out = filt.filter(tau, state, NeighbourEstimate.exact(state), None)
    ok = ~out.infeasible.any(axis=1)
    assert ok.mean() > 0.9 and out.active.any()
    cond = pair_condition(state, ned_acceleration(plant, state, out.tau), 0.7)
    assert np.nanmin(cond[ok]) >= -1e-6
    # a vehicle whose nominal force already satisfies its rows is passed through exactly
    assert np.array_equal(out.tau[~out.active], tau[~out.active])
    assert np.allclose(out.change, np.linalg.norm(out.tau - tau, axis=-1))


def test_obstacle_barrier_condition_holds_for_moving_spheres_and_cylinders() -> None:
    rng = np.random.default_rng(7)
    plant = plant_for(get_scenario("ismail2012"))
    filt = CBFSafetyFilter(plant, SafetyConfig(0.6, 0.1, K1, K2), thruster_limits=False)
    specs = (
        ObstacleSpec("sphere", 0.3, (0.2, 0.1, 0.0), (0.1, -0.05, 0.02)),
        ObstacleSpec("cylinder", 0.2, (-0.6, 0.5, 9.0), (0.0, 0.1, 0.0)),
    )
    obstacles = Obstacles(specs)
    state = random_states(rng, 64, 1, spread=1.5)
    t = rng.uniform(0, 3, 64)
    geo = obstacles.geometry(state.position, t)
    tau = rng.uniform(-1, 1, (64, 1, 6)) * filt.tau_max
    out = filt.filter(tau, state, None, geo)
    assert out.active.any()
    pddot = ned_acceleration(plant, state, out.tau)
    v = np.einsum("bnij,bnj->bni", state.rotation, state.linear_velocity)
    # independent: finite differences of the surface distance along the motion
    eps = 1e-5

    def dist(tt):
        pos = state.position + v * (tt - t)[:, None, None] + 0.5 * pddot * ((tt - t) ** 2)[:, None, None]
        return obstacles.geometry(pos, tt).distance

    h = dist(t) - 0.4
    hd = (dist(t + eps) - dist(t - eps)) / (2 * eps)
    hdd = (dist(t + eps) - 2 * dist(t) + dist(t - eps)) / eps**2
    cond = hdd + (K1 + K2) * hd + K1 * K2 * h
    ok = ~out.infeasible[:, 0]
    assert ok.mean() > 0.9 and cond[ok].min() >= -1e-3


def test_projection_and_qp_solvers_agree() -> None:
    rng = np.random.default_rng(3)
    k, m, d = 40, 6, 6
    g = rng.standard_normal((k, m, d))
    x_feas = rng.standard_normal((k, d))
    c = np.einsum("kmd,kd->km", g, x_feas) - rng.uniform(0, 0.5, (k, m))  # feasible by construction
    u_nom = rng.standard_normal((k, d)) * 2
    u1, ok1 = hildreth(u_nom, g, c, max_sweeps=5000)
    u2, ok2 = proxqp_solve(u_nom, g, c)
    assert ok1.all() and ok2.all()
    np.testing.assert_allclose(u1, u2, atol=1e-5)


def test_thruster_rows_keep_the_force_deliverable() -> None:
    sc = get_scenario("ismail2012-disturbed")
    plant = plant_for(sc)
    filt = CBFSafetyFilter(plant, SafetyConfig(0.6, 0.1, K1, K2), thruster_limits=True)
    rng = np.random.default_rng(1)
    state = random_states(rng, 64, 4, spread=1.5)
    tau = rng.uniform(-0.8, 0.8, (64, 4, 6)) * filt.tau_max
    out = filt.filter(tau, state, NeighbourEstimate.exact(state), None)
    act = out.active & ~out.infeasible
    assert act.any()
    u = np.einsum("kj,bnj->bnk", np.linalg.pinv(plant.thrusters.allocation), out.tau)
    assert np.abs(u[act]).max() <= plant.thrusters.max_thrust.max() * (1 + 1e-6)


def test_filtered_rollout_keeps_the_distance_where_the_plain_one_collides() -> None:
    base = rollout("ismail2012-disturbed", "adaptive", seed=2000003, record=False, overrides={"duration": 20.0})
    safe = rollout("ismail2012-disturbed", "adaptive", seed=2000003, record=False,
                   overrides={"duration": 20.0, "safety_filter": "cbf"})  # fmt: skip
    assert base["min_separation"].min() < 0.6
    assert safe["min_separation"].min() >= 0.6
    assert safe["filter_active"].any() and safe["filter_change"].max() > 0


ROLLOUTS_BEFORE = Path(__file__).parent / "data" / "rollouts_before_safety.npz"
ROLLOUT_CASES = [("ismail2012", "adaptive", 0), ("ismail2012-disturbed", "adaptive", 5),
                 ("ismail2012-noise", "pd", 3), ("pipeline-inspection", "adaptive", 1)]  # fmt: skip


def rollouts_without_the_new_fields() -> dict[str, np.ndarray]:
    """Four 3 s rollouts with no safety field set: their recorded series by ``case/key``."""
    out = {}
    for scen, pol, seed in ROLLOUT_CASES:
        r = rollout(scen, pol, seed=seed, overrides={"duration": 3.0})
        for k in ("t", "union", "position", "tau", "min_separation", "V", "tau_demanded", "theta_hat"):
            if r[k] is not None:
                out[f"{scen}/{pol}/{k}"] = np.asarray(r[k])
        assert r["filter_active"] is None and r["obstacle_distance"] is None
    return out


def test_rollouts_without_the_new_fields_are_bit_identical_to_before() -> None:
    """Against the rollouts of the code before the safety work (commit aacb37e). Written by ``python
    tests/controllers/test_safety_filter.py`` (session 10) from code whose sha256 of these series equalled
    the one the code of aacb37e produced (9cde1ff5...), on the machine that had made it; kept as arrays,
    floats compared to 1e-9, because the last bits of numpy's and numba's SIMD paths depend on the CPU."""
    now, ref = rollouts_without_the_new_fields(), np.load(ROLLOUTS_BEFORE)
    assert sorted(now) == sorted(ref.files)
    for key, arr in now.items():
        assert arr.shape == ref[key].shape, key
        np.testing.assert_allclose(arr, ref[key], rtol=1e-9, atol=1e-9, err_msg=key)


def test_world_filters_any_policy_and_reports_it() -> None:
    """A policy that drives vehicle 0 at full thrust towards vehicle 3 is stopped by the
    filter before contact, whatever the class-K gains: the world reports where it acted."""
    world = MultiAUVWorld(get_scenario("ismail2012", safety_filter="cbf"), 2)
    world.reset([0, 1])
    tau = np.zeros((2, 4, 6))
    tau[:, 0, 2] = 300.0  # vehicle 0 (z = -1) dives towards vehicle 3 (z = -0.5) at full thrust
    acted = np.zeros(2, dtype=bool)
    for _ in range(100):
        res = world.step(tau)
        assert res.filtered is not None
        active = res.filtered.active[:, 0]
        assert (res.tau_applied[active, 0, 2] < 300.0).all()
        assert np.array_equal(res.tau_applied[~active, 0], tau[~active, 0])
        acted |= active
        p = world.state.position
        assert (np.linalg.norm(p[:, 0] - p[:, 3], axis=-1) >= world.scenario.safety_distance).all()
    assert acted.all()


def test_safety_config_validates() -> None:
    for bad, match in (({"margin": -0.1}, "margin"), ({"k1": 0.0}, "k1"), ({"solver": "cvx"}, "solver")):
        with pytest.raises(ValueError, match=match):
            SafetyConfig(0.6, **bad)


if __name__ == "__main__":
    ROLLOUTS_BEFORE.parent.mkdir(exist_ok=True)
    np.savez_compressed(ROLLOUTS_BEFORE, **rollouts_without_the_new_fields())


def _crowded_batch(saturation: bool, seed: int, b: int = 100):
    """Three vehicles near a moving sphere and a moving vertical cylinder, random attitudes, velocities
    and nominal forces: the hard cases an outside re-derivation of the filter found (rows nearly opposed,
    nominal forces beyond the thrusters)."""
    rng = np.random.default_rng(seed)
    specs = (ObstacleSpec("sphere", 0.3, (0.0, 0.0, 0.0), (0.1, -0.05, 0.02)),
             ObstacleSpec("cylinder", 0.2, (1.0, 0.5, 3.0), (0.0, 0.1, 0.0)))  # fmt: skip
    sc = get_scenario("ismail2012-obstacles-disturbed", safety_filter="cbf", saturation=saturation)
    world = MultiAUVWorld(sc)
    t = rng.uniform(0, 2, b)
    pos = rng.normal(size=(b, 3, 3)) * 0.6 + np.array([0.5, 0.3, 0.0])
    euler = np.stack([rng.normal(size=(b, 3)) * 0.1, rng.normal(size=(b, 3)) * 0.1, rng.uniform(-3, 3, (b, 3))], -1)
    velocity = rng.normal(size=(b, 3, 6)) * 0.3
    state = VehicleState.from_fields(pos, euler=euler, velocity=velocity)
    tau = rng.normal(size=(b, 3, 6)) * np.array([20, 20, 20, 3, 3, 3])
    return world, state, tau, NeighbourEstimate.exact(state), Obstacles(specs).geometry(pos, t)


def _lp_feasible(filt: CBFSafetyFilter, g: np.ndarray, c: np.ndarray) -> bool:
    """Whether ``g u >= c`` (barrier rows in u) and the thruster rows have a solution: max s, g u - c >= s."""
    from scipy.optimize import linprog

    active = c > -1e29  # inactive rows (unknown neighbours) are 0 >= -1e30
    g, c = g[active], c[active]
    rows = np.concatenate([g, filt._thr_g]) if filt.thruster_limits else g
    rhs = np.concatenate([c, filt._thr_c]) if filt.thruster_limits else c
    a_ub = np.hstack([-rows, np.ones((len(rows), 1))])  # s - g u <= -c
    res = linprog(np.r_[np.zeros(6), -1.0], A_ub=a_ub, b_ub=-rhs, bounds=[(None, None)] * 6 + [(None, 1.0)])
    return res.status == 0 and -res.fun > 1e-9


@pytest.mark.parametrize(("saturation", "seed"), [(True, 0), (True, 1), (False, 2), (False, 4)])
def test_the_delivered_force_keeps_every_row_whenever_the_qp_is_feasible(saturation: bool, seed: int) -> None:
    """The module docstring's guarantee, on the force the thrusters deliver (clipped under saturation):
    every vehicle not reported infeasible keeps every barrier row, and one reported infeasible really is
    (an LP finds no force inside the rows and the thruster limits). With 60 Hildreth sweeps feasible QPs
    were reported infeasible (and their rows broken), and a safe nominal force beyond the thrusters was
    passed through although the clipped one broke a row."""
    world, state, tau, neighbours, geometry = _crowded_batch(saturation, seed)
    filt = world.safety
    out = filt.filter(tau, state, neighbours, geometry)
    rows = filt.constraints(state, neighbours, geometry)
    delivered = filt.plant.thrusters.realise(out.tau, "clip")[0] if saturation else out.tau
    slack = np.einsum("bnmj,bnj->bnm", rows.g, delivered) - rows.c
    kept = ~out.infeasible
    assert out.active.sum() > 50 and (slack[kept] >= -1e-7).all()
    for b, i in zip(*np.nonzero(out.infeasible), strict=True):
        assert not _lp_feasible(filt, rows.g[b, i] * filt.tau_max, rows.c[b, i]), (b, i)


def test_least_distance_is_the_qp_solution_and_detects_infeasibility() -> None:
    """The exact fallback for QPs that Hildreth's sweeps do not settle: the same solution as ProxQP on
    random feasible problems, and ``False`` on an infeasible one (two opposed rows that cannot both hold)."""
    from shoal.controllers.safety_filter import least_distance

    rng = np.random.default_rng(5)
    k, m, d = 30, 8, 6
    g = rng.standard_normal((k, m, d))
    c = np.einsum("kmd,kd->km", g, rng.standard_normal((k, d))) - rng.uniform(0, 0.5, (k, m))
    u_nom = rng.standard_normal((k, d)) * 2
    ref, ok_ref = proxqp_solve(u_nom, g, c)
    for i in range(k):
        u, ok = least_distance(u_nom[i], g[i], c[i])
        assert ok and ok_ref[i]
        np.testing.assert_allclose(u, ref[i], atol=1e-6)
    row = rng.standard_normal(d)
    u, ok = least_distance(u_nom[0], np.stack([row, -row]), np.array([1.0, 1.0]))  # row.u >= 1 and <= -1
    assert not ok and np.array_equal(u, u_nom[0])
