"""The disturbance observer of the UVMS observation (``disturbance_observer_time``) and the
world's ``mean_tau`` it is built on."""

from dataclasses import replace

import numpy as np
import pytest

from shoal.envs.physics import uvms_dynamics as ud
from shoal.envs.physics.uvms_state import UVMSState
from shoal.envs.tasks.scenarios import uvms_scenario
from shoal.envs.uvms_core import UVMSCore
from shoal.envs.uvms_env import UVMSSubRegionEnv
from shoal.envs.uvms_world import UVMSWorld


def _current_force(core: UVMSCore) -> np.ndarray:
    """``n(x) - n_c(x)``: the generalised force of the current at the true state (plant model)."""
    p, x = core.params, core.world.state
    zeta = UVMSState.of(p, x).zeta
    zero = np.zeros_like(zeta)
    vc, vcd, _ = ud.flat_current(core.scenario.current(core.world.t[:, None]), (core.n_envs,))
    return ud.lhs(p, x, v=zeta, a=zero) - ud.lhs(p, x, v=zeta, a=zero, current=(vc, vcd))


def test_observer_estimates_the_current_force_with_the_exact_model():
    # uvms-robust: the 0.3 m/s current of [B 98], the nominal model exact, no measurement noise
    core = UVMSCore("uvms-robust", n_envs=1, disturbance_observer_time=1.0)
    obs, _ = core.reset_all([np.random.default_rng(0)])
    np.testing.assert_array_equal(obs[0, -9:], 0.0)  # 0 at a reset
    keep = np.exp(-core.scenario.env_dt / 1.0)
    filtered, before = np.zeros(9), _current_force(core)[0]
    for _ in range(200):  # 10 s
        res = core.step(np.zeros((1, 9)))
        after = _current_force(core)[0]
        filtered = keep * filtered + (1 - keep) * 0.5 * (before + after)  # the same filter on the true force
        before = after
    estimate = res["obs"][0, -9:].astype(float)
    assert abs(filtered[0]) > 3.0  # the current pushes in surge (N)
    np.testing.assert_allclose(estimate, filtered, atol=2e-3)  # float32 observation


def test_observer_is_zero_without_disturbance_and_a_step_of_the_exact_model():
    core = UVMSCore("uvms-sim1", n_envs=1, disturbance_observer_time=0.5)
    core.reset_all([np.random.default_rng(0)])
    for _ in range(40):
        res = core.step(np.zeros((1, 9)))
    # only the discretisation of the step is left: millinewtons against the newtons of a current
    assert np.abs(res["obs"][0, -9:]).max() < 0.05


def test_observer_sees_a_model_error():
    # the nominal model 20 % off and no current: the observer reports what the model does not explain
    exact = UVMSCore("uvms-robust-disturbed", n_envs=1, disturbance_observer_time=1.0,
                     scenario_options={"current_speed": [0.0, 0.0], "gauss_markov_sigma": [0.0, 0.0, 0.0],
                                       "current_amplitude": 0.0, "sensor_noise": 0.0, "nominal_mismatch": 0.0})
    wrong = UVMSCore("uvms-robust-disturbed", n_envs=1, disturbance_observer_time=1.0,
                     scenario_options={"current_speed": [0.0, 0.0], "gauss_markov_sigma": [0.0, 0.0, 0.0],
                                       "current_amplitude": 0.0, "sensor_noise": 0.0, "nominal_mismatch": 0.2})
    out = []
    for core in (exact, wrong):
        core.reset_all([np.random.default_rng(3)])
        for _ in range(60):
            res = core.step(np.zeros((1, 9)))
        out.append(res["obs"][0, -9:])
    assert np.abs(out[0]).max() < 0.05
    assert np.abs(out[1]).max() > 1.0  # the weight and buoyancy of a 20 % wrong model alone are newtons


def test_observation_space_bounds_and_validation():
    env = UVMSSubRegionEnv("uvms-robust", disturbance_observer_time=1.0, scenario_options={"env_dt": 0.005})
    base = UVMSSubRegionEnv("uvms-robust", scenario_options={"env_dt": 0.005})
    assert env.observation_space.shape == (base.observation_space.shape[0] + 9,)
    np.testing.assert_array_equal(env.observation_space.high[-9:], [200.0] * 3 + [50.0] * 3 + [20.0] * 3)
    np.testing.assert_array_equal(env.reset(seed=0)[0][:-9], base.reset(seed=0)[0])  # the rest unchanged
    both = UVMSSubRegionEnv("uvms-robust", disturbance_observer_time=1.0, offset_integral_time=2.0)
    assert both.observation_space.shape == (base.observation_space.shape[0] + 12,)
    np.testing.assert_array_equal(both.observation_space.high[-12:-9], 10.0)  # I_o first, then d^
    for bad in (-1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="disturbance_observer_time"):
            UVMSSubRegionEnv("uvms-robust", disturbance_observer_time=bad)


def test_world_mean_tau_is_the_average_of_the_applied_force():
    a = UVMSWorld("uvms-robust", 2, controller="scenario")
    b = UVMSWorld("uvms-robust", 2, controller="scenario")
    a.reset()
    b.reset()
    extra = np.tile(np.linspace(-3.0, 3.0, 9), (2, 1))
    a.step(extra, substeps=20)
    taus = []
    for _ in range(20):
        b.step(extra, substeps=1)
        taus.append(b.last_tau.copy())
    np.testing.assert_array_equal(a.state, b.state)
    np.testing.assert_allclose(a.mean_tau, np.mean(taus, axis=0), rtol=1e-12, atol=1e-12)
    assert np.ptp(np.array(taus)[:, 0, 0]) > 0  # the force changed over the periods: a real average
    a.reset_envs(np.array([True, False]), a.state[:1])
    np.testing.assert_array_equal(a.mean_tau[0], 0.0)


def test_lhs_per_model_is_lhs_with_each_rows_model():
    params = uvms_scenario("uvms-robust").params
    rng = np.random.default_rng(4)
    models = [params, params.perturbed(rng, 0.2), params.perturbed(rng, 0.2)]
    x = uvms_scenario("uvms-robust").initial_state((4,))
    s = UVMSState.of(params, x)
    s.velocity[:] = rng.normal(0, 0.3, (4, 6))  # a moving vehicle and arm: every term of the model acts
    s.q_dot[:] = rng.normal(0, 0.3, (4, 3))
    v, a = rng.normal(size=(4, 9)), rng.normal(size=(4, 9))
    sets = np.array([2, 0, 1, 2])
    out = ud.lhs_per_model(models, x, v, a, sets)
    for b, m in enumerate(sets):
        np.testing.assert_array_equal(out[b], ud.lhs(models[m], x[b], v[b], a[b]))
    assert not np.allclose(out[0], ud.lhs(params, x[0], v[0], a[0]))  # the row's own model, not the first
    with pytest.raises(ValueError, match="model indices"):
        ud.lhs_per_model(models, x, v, a, np.array([0, 1, 2, 3]))
    with pytest.raises(ValueError, match="integer model indices"):
        ud.lhs_per_model(models, x, v, a, np.zeros(4))
    with pytest.raises(ValueError, match="at least one model"):
        ud.lhs_per_model([], x, v, a)
    with pytest.raises(ValueError, match="geometry"):
        ud.lhs_per_model([params, replace(params, link_length=params.link_length * 1.1)], x[:2], v[:2], a[:2])
