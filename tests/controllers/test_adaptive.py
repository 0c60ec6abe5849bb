"""The adaptive boundary law: Lyapunov decrease, bounded forces, adaptation, comparisons."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from shoal.controllers import AdaptiveBoundaryController, PDController, lyapunov_value, make_controller
from shoal.envs.physics import VehicleState, get_vehicle
from shoal.envs.physics.dynamics import PAPER_THETA_NAMES, regressor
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
    st.lists(st.floats(-0.5, 0.5), min_size=3, max_size=3),
    st.lists(st.floats(-0.2, 0.2), min_size=3, max_size=3),
)
def test_tau_within_thruster_reach_in_the_operating_envelope(pos, euler, vel, rate):
    """Anywhere within 5 m of the target, at any attitude within 0.8 rad and at speeds up
    to 0.5 m/s and 0.2 rad/s (the tuned law bounds the potential part of the reference
    velocity at 0.3 m/s), the commanded force stays within what ODIN's eight thrusters
    can deliver on every axis (``tau_max``: 212 N surge/sway, 300 N heave, 63-89 N m)."""
    sc = get_scenario("ismail2012")
    odin = get_vehicle("odin")
    ctrl = AdaptiveBoundaryController.from_scenario(sc, odin)
    ctrl.reset((1, 4))
    state = VehicleState.from_fields(
        np.tile(pos, (1, 4, 1)), euler=np.tile(euler, (1, 4, 1)), velocity=np.tile([*vel, *rate], (1, 4, 1))
    )
    tau = ctrl(state, MultiAUVWorld(sc).reference(), np.zeros(1))
    assert np.all(np.isfinite(tau))
    assert np.all(np.abs(tau) <= odin.thrusters.tau_max)


def _heavy_nominal_run(adaptation_gain):
    """30 s of ``ismail2012`` with a nominal model 2 % too heavy (net weight ``W - B`` off by
    23 N) and 30 % short of linear damping; returns (world, controller, theta_hat(0), theta_true)."""
    sc = get_scenario("ismail2012", adaptation_gain=adaptation_gain, duration=30.0)
    world = MultiAUVWorld(sc)
    world.reset([0])
    plant = world.plant
    nominal = plant.with_updates(mass=1.02 * plant.mass, damping_linear=0.7 * plant.damping_linear)
    ctrl = make_controller("adaptive", sc, nominal)
    ctrl.reset(world.batch_shape, nominal=[nominal])
    theta0 = ctrl.theta_hat.copy()
    np.testing.assert_allclose(theta0[0, 0], nominal.theta(ctrl.structure))
    for _ in range(sc.max_steps):
        world.step(ctrl(world.measure(), world.reference(), world.time))
    return world, ctrl, theta0, plant.theta(ctrl.structure)


def test_adaptation_learns_the_identifiable_parameters_in_a_mismatch_run():
    """The net weight ``W - B`` is identifiable while the vehicles hold their slots (its
    regressor column is ``-R_33``, about -1, at every step): the adaptation [A 25] must move
    its estimate toward the truth, and with it the force the model predicts for holding
    station, ``Y(eta, 0, 0) theta_hat``, toward the plant's; tracking must gain from it."""
    world, ctrl, theta0, theta_true = _heavy_nominal_run(adaptation_gain=2.0)
    net = PAPER_THETA_NAMES.index("W-B")
    err0 = np.abs(theta0[..., net] - theta_true[net])
    err1 = np.abs(ctrl.theta_hat[..., net] - theta_true[net])
    assert np.all(err0 > 20.0) and np.all(err1 < 0.75 * err0)  # measured: 22.7 N -> 14.0-14.7 N
    state = world.state
    zero = np.zeros_like(state.velocity)
    hold = regressor(state, zero, zero, ctrl.structure)  # (1, 4, 6, P): the static force
    miss0 = np.linalg.norm(hold @ (theta0 - theta_true)[..., None], axis=(-2, -1))
    miss1 = np.linalg.norm(hold @ (ctrl.theta_hat - theta_true)[..., None], axis=(-2, -1))
    assert np.all(miss1 < 0.75 * miss0)
    frozen, *_ = _heavy_nominal_run(adaptation_gain=0.0)
    assert world.evaluate_task().union.max() < 0.5 * frozen.evaluate_task().union.max()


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


def test_every_controller_refuses_a_non_finite_reference_and_set_up():
    sc = get_scenario("ismail2012")
    world = MultiAUVWorld(sc)
    with pytest.raises(TypeError, match=r"reset: seeds must be a list of 1 seeds"):
        world.reset(0)
    with pytest.raises(ValueError, match=r"reset\.seed: expected an integer >= 0, got -1"):
        world.reset([-1])
    world.reset([0])
    ref = world.reference()
    for name in ("adaptive", "pd", "oracle"):
        ctrl = make_controller(name, sc, world.plant)
        ctrl.reset(world.batch_shape)
        with pytest.raises(ValueError, match="reference position contains non-finite values"):
            ctrl(world.measure(), ref._replace(position=np.full(3, np.nan)), world.time)
        with pytest.raises(ValueError, match="t contains non-finite values"):
            ctrl(world.measure(), ref, np.array([np.nan]))
    odin = get_vehicle("odin")
    with pytest.raises(ValueError, match=r"AdaptiveBoundaryController\.theta0: contains non-finite"):
        AdaptiveBoundaryController.from_scenario(sc, odin, theta0=np.full(20, np.nan))
    with pytest.raises(ValueError, match=r"AdaptiveBoundaryController\.nominal: expected VehicleParams"):
        AdaptiveBoundaryController(None, sc.build_task(), dt=0.05)
    with pytest.raises(ValueError, match=r"AdaptiveBoundaryController\.task: expected a UnionBoundaryTask"):
        AdaptiveBoundaryController(odin, "ismail2012", dt=0.05)
    with pytest.raises(ValueError, match=r"AdaptiveBoundaryController\.dt: must be a real number"):
        AdaptiveBoundaryController(odin, sc.build_task(), dt="0.05")
    with pytest.raises(ValueError, match=r"PDController\.slots: contains non-finite"):
        PDController(odin, [[np.nan] * 3] * 4)
    with pytest.raises(TypeError, match=r"PDController\.reset: batch_shape must be a tuple of positive ints"):
        PDController(odin, sc.slots).reset(5)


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
