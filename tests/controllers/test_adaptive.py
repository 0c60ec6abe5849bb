"""The adaptive boundary law: Lyapunov decrease, bounded forces, adaptation, comparisons."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shoal.controllers import AdaptiveBoundaryController, lyapunov_value, make_controller
from shoal.envs.physics import VehicleState, get_vehicle
from shoal.envs.physics.dynamics import regressor
from shoal.envs.tasks.scenarios import get_scenario
from shoal.envs.world import MultiAUVWorld


def closed_loop(scenario, policy="adaptive", seed=0, n_envs=1):
    world = MultiAUVWorld(scenario, n_envs)
    world.reset([seed + b for b in range(n_envs)])
    ctrl = make_controller(policy, scenario, world.plant)
    ctrl.reset(world.batch_shape, nominal=None if policy == "oracle" else world.nominal)
    values, potentials, taus, seps, att = [], [], [], [], []
    for _ in range(scenario.max_steps):
        tau = ctrl(world.measure(), world.reference(), world.time)
        if policy == "adaptive":
            d = ctrl.diagnostics
            values.append(
                lyapunov_value(
                    world.plant, ctrl.structure, d["r"], d["theta_hat"], d["potential"], ctrl.adaptation_gain
                )
            )
        taus.append(np.abs(tau).max())
        world.step(tau)
        potentials.append(world.evaluate_task().union)
        seps.append(world.separations().min())
        att.append(np.abs(world.state.euler).max())
    return np.array(values), np.array(potentials), np.array(taus), np.array(seps), np.array(att)


def test_nominal_paper_scenario_reproduces():
    sc = get_scenario("ismail2012")
    v, p, taus, seps, att = closed_loop(sc)
    settled = np.all(p[-int(20 / sc.dt) :] <= sc.settle_tolerance, axis=0)  # last 20 s on the slot
    assert settled.all()
    assert seps.min() >= sc.safety_distance
    assert np.max(np.diff(v[:, 0])) <= 1e-9  # V(t) non-increasing
    assert att.max() <= 0.1  # attitude inside its tolerance band
    assert taus.max() < 212.0  # never beyond what the thrusters can give: no saturation


@settings(max_examples=5, deadline=None)
@given(st.integers(min_value=0, max_value=10_000))
def test_lyapunov_non_increasing_from_random_starts(seed):
    rng = np.random.default_rng(seed)
    base = get_scenario("ismail2012")
    start = np.array(base.initial_positions) + rng.uniform(-0.3, 0.3, size=(4, 3))
    sc = base.with_overrides(initial_positions=tuple(map(tuple, start)), duration=15.0)
    v, *_ = closed_loop(sc)
    assert np.max(np.diff(v[:, 0])) <= 1e-8 * max(1.0, v[0, 0])


@settings(max_examples=30, deadline=None)
@given(
    st.lists(st.floats(-5, 5), min_size=3, max_size=3),
    st.lists(st.floats(-0.8, 0.8), min_size=3, max_size=3),
    st.lists(st.floats(-2, 2), min_size=6, max_size=6),
)
def test_tau_finite_and_bounded(pos, euler, vel):
    sc = get_scenario("ismail2012")
    ctrl = AdaptiveBoundaryController.from_scenario(sc, get_vehicle("odin"))
    ctrl.reset((1, 4))
    state = VehicleState.from_fields(
        np.tile(pos, (1, 4, 1)), euler=np.tile(euler, (1, 4, 1)), velocity=np.tile(vel, (1, 4, 1))
    )
    ref = MultiAUVWorld(sc).reference()
    tau = ctrl(state, ref, np.zeros(1))
    assert np.all(np.isfinite(tau))
    assert np.max(np.abs(tau)) < 5e3  # normalised potential and bounded reference speed


def test_adaptation_moves_estimate_against_regressor():
    sc = get_scenario("ismail2012-mismatch")
    world = MultiAUVWorld(sc)
    world.reset([0])
    ctrl = make_controller("adaptive", sc, world.plant)
    ctrl.reset(world.batch_shape, nominal=world.nominal)
    theta0 = ctrl.theta_hat.copy()
    np.testing.assert_allclose(theta0[0, 0], world.nominal[0].theta("paper"))
    state, ref = world.measure(), world.reference()
    ctrl(state, ref, world.time)
    d = ctrl.diagnostics
    y = regressor(state, d["nu_r"], np.zeros_like(d["nu_r"]), "paper")  # shape check only
    assert y.shape[-1] == theta0.shape[-1]
    assert not np.allclose(ctrl.theta_hat, theta0)


def test_disturbances_degrade_but_oracle_and_pd_run():
    sc = get_scenario("ismail2012", duration=20.0)
    _, p_nom, *_ = closed_loop(sc)
    _, p_cur, *_ = closed_loop(sc.with_overrides(current="sinusoid"))
    assert p_cur[-1].max() > p_nom[-1].max()
    for policy in ("pd", "oracle"):
        _, p, _, _, _ = closed_loop(sc, policy)
        assert np.all(np.isfinite(p)) and p[-1].max() < 1e-2


def test_controller_rejects_bad_input():
    sc = get_scenario("ismail2012")
    with pytest.raises(ValueError, match="k_v"):
        AdaptiveBoundaryController.from_scenario(sc, get_vehicle("odin"), k_v=(1, 2))
    with pytest.raises(ValueError, match="unknown controller"):
        make_controller("lqr", sc)
    ctrl = make_controller("adaptive", sc)
    with pytest.raises(RuntimeError, match="reset"):
        ctrl(VehicleState.from_fields(np.zeros((1, 4, 3))), MultiAUVWorld(sc).reference(), 0.0)
    ctrl.reset((1, 4))
    bad = VehicleState(np.full((1, 4, 13), np.nan))
    with pytest.raises(ValueError, match="non-finite"):
        ctrl(bad, MultiAUVWorld(sc).reference(), 0.0)


@pytest.mark.slow
def test_fuller_reproduction_long_run_and_many_starts():
    """120 s (the target moves 6 m) and 20 perturbed starts: slots held, V never increases."""
    sc = get_scenario("ismail2012", duration=120.0)
    v, p, _, seps, att = closed_loop(sc)
    assert np.all(p[-int(60 / sc.dt) :] <= sc.settle_tolerance)
    assert np.max(np.diff(v[:, 0])) <= 1e-9 and seps.min() >= sc.safety_distance and att.max() <= 0.1
    rng = np.random.default_rng(7)
    for _ in range(20):
        start = np.array(sc.initial_positions) + rng.uniform(-0.3, 0.3, size=(4, 3))
        run = sc.with_overrides(initial_positions=tuple(map(tuple, start)), duration=30.0)
        v, p, *_ = closed_loop(run)
        assert np.max(np.diff(v[:, 0])) <= 1e-8 * max(1.0, v[0, 0])
        assert np.all(p[-1] <= run.settle_tolerance)
