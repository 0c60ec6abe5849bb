"""uvms-robust-disturbed: what is drawn per episode, how the env uses it, and bad input."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from shoal.envs.physics.current import SinusoidalCurrent
from shoal.envs.physics.uvms import theta_from_params
from shoal.envs.tasks.scenarios import get_scenario
from shoal.envs.tasks.uvms_randomization import EpisodeCurrent, UVMSDisturbance
from shoal.envs.tasks.uvms_scenarios import make_uvms_scenario
from shoal.envs.uvms_core import UVMSCore
from shoal.envs.uvms_env import UVMSSubRegionEnv
from shoal.envs.uvms_vec_env import UVMSVecEnv

SC = make_uvms_scenario("uvms-robust-disturbed")
SPEC = SC.disturbance


def _draws(n, seed0=0, spec=SPEC, duration=60.0):
    return [spec.draw(np.random.default_rng(seed0 + k), SC.params, duration) for k in range(n)]


def test_draws_are_seeded_and_inside_their_ranges():
    a, b = _draws(1, 7)[0], _draws(1, 7)[0]
    assert (a.speed, a.heading) == (b.speed, b.heading)
    np.testing.assert_array_equal(a.gauss_markov, b.gauss_markov)
    np.testing.assert_array_equal(a.tau_max, b.tau_max)
    draws = _draws(200)
    speed = np.array([d.speed for d in draws])
    heading = np.rad2deg([d.heading for d in draws])
    assert 0.15 <= speed.min() < 0.2 and 0.4 < speed.max() <= 0.45
    assert -45 <= heading.min() < -35 and 35 < heading.max() <= 45
    limits = np.array([d.tau_max for d in draws])
    np.testing.assert_array_equal(limits[:, :6], np.broadcast_to(SPEC.thruster_limit, (200, 6)))  # no spread yet
    assert np.all(np.isinf(limits[:, 6:]))  # joints not limited
    mass = np.array([d.nominal.vehicle.mass for d in draws]) / SC.params.vehicle.mass
    links = np.array([d.nominal.link_mass for d in draws]) / np.asarray(SC.params.link_mass)
    for r in (mass, links):
        assert r.min() >= 0.8 and r.max() <= 1.2 and r.min() < 0.82 and r.max() > 1.18
    assert len({d.speed for d in draws}) == 200  # every seed its own episode


def test_episode_length_changes_neither_the_other_draws_nor_the_first_knots():
    short, long = _draws(1, 3, duration=5.0)[0], _draws(1, 3, duration=60.0)[0]
    assert (short.speed, short.heading) == (long.speed, long.heading)
    np.testing.assert_array_equal(short.tau_max, long.tau_max)
    np.testing.assert_array_equal(theta_from_params(short.nominal, "paper"), theta_from_params(long.nominal, "paper"))
    np.testing.assert_array_equal(short.gauss_markov, long.gauss_markov[: len(short.gauss_markov)])


def test_gauss_markov_part_has_its_stationary_spread_and_correlation_time():
    spec = replace(SPEC, gauss_markov_sigma=(0.03, 0.02, 0.01))
    gm = spec.draw(np.random.default_rng(1), SC.params, 40_000.0).gauss_markov
    np.testing.assert_allclose(gm.std(axis=0), [0.03, 0.02, 0.01], rtol=0.12)
    lag = round(20.0 / spec.gauss_markov_knot_dt)  # one correlation time: exp(-1)
    x = gm[:, 0] - gm[:, 0].mean()
    rho = np.dot(x[:-lag], x[lag:]) / np.dot(x, x)
    assert abs(rho - math.exp(-1.0)) < 0.08


def test_printed_values_give_the_printed_current():
    spec = replace(SPEC, current_speed=(0.3, 0.3), current_heading=0.0, gauss_markov_sigma=(0.0, 0.0, 0.0))
    cur = EpisodeCurrent(spec, 2, 60.0)
    cur.set_envs([0, 1], [spec.draw(np.random.default_rng(k), SC.params, 60.0) for k in (0, 1)])
    t = np.array([0.3, 17.05])
    v, vd = cur(t[:, None])
    v_ref, vd_ref = SinusoidalCurrent()(t[:, None])
    np.testing.assert_allclose(v, v_ref, atol=1e-15)
    np.testing.assert_allclose(vd, vd_ref, atol=1e-15)


def test_current_rate_is_the_derivative_of_the_current():
    cur = EpisodeCurrent(SPEC, 3, 60.0)
    cur.set_envs([0, 1, 2], _draws(3, 11))
    t = np.array([0.1, 12.34, 41.07])  # off the knots (the Gauss-Markov part is piecewise linear)
    h = 1e-6
    fd = (cur(t + h)[0] - cur(t - h)[0]) / (2 * h)
    np.testing.assert_allclose(cur(t)[1], fd, atol=1e-6)
    assert cur(0.0)[0].shape == (3, 3)  # a float time: every environment at t
    stages = np.stack([t, t + 0.00025, t + 0.0005], axis=1)  # every stage of a step in one call
    many = cur(stages)
    assert many[0].shape == (3, 3, 3)
    for j in range(3):
        np.testing.assert_array_equal(many[0][:, j], cur(stages[:, j])[0])
        np.testing.assert_array_equal(many[1][:, j], cur(stages[:, j])[1])
    flat = cur(stages.reshape(-1, 1))  # environment-major (B k, 1), the world's layout
    np.testing.assert_array_equal(flat[0], many[0].reshape(-1, 3))
    with pytest.raises(ValueError, match="EpisodeCurrent"):
        cur(np.zeros(2))
    with pytest.raises(ValueError, match="EpisodeCurrent"):
        cur(np.zeros((2, 4)))
    np.testing.assert_array_equal(cur(0.0)[0], cur(np.zeros(3))[0])
    # the mean part points along the drawn heading
    spec = replace(SPEC, gauss_markov_sigma=(0.0, 0.0, 0.0), current_amplitude=0.0)
    d = spec.draw(np.random.default_rng(2), SC.params, 60.0)
    one = EpisodeCurrent(spec, 1, 60.0)
    one.set_envs([0], [d])
    v = one(5.0)[0][0]
    assert math.atan2(v[1], v[0]) == pytest.approx(d.heading) and np.linalg.norm(v) == pytest.approx(d.speed)


def test_core_draws_nominal_and_current_per_environment():
    core = UVMSCore("uvms-robust-disturbed", 2, duration=0.2)
    rngs = [np.random.default_rng(s) for s in (4, 5)]
    core.reset_all(rngs)
    length = core.scenario.current.duration
    expected = _draws(1, 4, duration=length) + _draws(1, 5, duration=length)
    ctrl = core.world.controller
    for b, d in enumerate(expected):
        np.testing.assert_array_equal(ctrl.tau_max, d.tau_max)  # the batch's limit
        np.testing.assert_array_equal(ctrl.phi_hat[b], theta_from_params(d.nominal, "paper"))
        assert core.scenario.current.mean[b, 0] == d.speed
    # a restart of env 1 draws a new episode for it alone; env 0 keeps its estimate
    core.step(np.zeros((2, 9)))
    phi0 = ctrl.phi_hat[0].copy()
    rng = np.random.default_rng(99)
    fresh = SPEC.draw(np.random.default_rng(99), SC.params, core.scenario.current.duration)
    core.reset_some(np.array([False, True]), [rng])
    np.testing.assert_array_equal(ctrl.phi_hat[0], phi0)
    np.testing.assert_array_equal(ctrl.phi_hat[1], theta_from_params(fresh.nominal, "paper"))
    assert core.scenario.current.mean[1, 0] == fresh.speed and core.scenario.current.mean[0, 0] == expected[0].speed


def test_force_limits_saturate_the_law():
    opts = {"disturbance": replace(SPEC, thruster_limit=(1.0, 1.0, 1.0, 0.5, 0.5, 0.5))}
    core = UVMSCore("uvms-robust-disturbed", 1, duration=0.1, scenario_options=opts)
    core.reset_all([np.random.default_rng(0)])
    core.step(np.zeros((1, 9)))
    assert np.all(np.abs(core.world.last_tau[0, :6]) <= [1.0, 1.0, 1.0, 0.5, 0.5, 0.5])
    assert np.abs(core.world.last_tau[0, 2]) == pytest.approx(1.0)  # the arm's weight needs more: saturated


def test_thrusters_saturate_law_plus_residual_at_each_episodes_drawn_limits():
    opts = {"disturbance": replace(SPEC, thruster_limit_spread=0.5)}
    scale = [100.0] * 3 + [30.0] * 3 + [2.0] * 3  # past every limit
    core = UVMSCore("uvms-robust-disturbed", 3, duration=0.2, scenario_options=opts, residual_scale=scale)
    rngs = [np.random.default_rng(s) for s in (1, 2, 3)]
    draws = _draws(3, seed0=1, spec=replace(SPEC, thruster_limit_spread=0.5))
    core.reset_all(rngs)
    limits = core.world.force_limit[:, :6]
    np.testing.assert_array_equal(limits, [d.tau_max[:6] for d in draws])
    nominal = np.array(SPEC.thruster_limit)
    assert len({tuple(r) for r in limits}) == 3 and np.all(limits <= nominal) and np.all(limits >= 0.5 * nominal)
    assert np.all(np.isinf(core.world.force_limit[:, 6:]))  # the joints are not limited
    push = np.ones((3, 9))
    push[:, 3:] = -1.0
    core.step(push)  # residual 100 N / -30 N m on top of the law
    tau = core.world.last_tau
    np.testing.assert_array_equal(tau[:, :6], limits * [1, 1, 1, -1, -1, -1])  # each env's own limits


@pytest.mark.parametrize("law_noise", [False, True])
def test_measurement_noise_reaches_the_observation_and_with_law_sensor_noise_the_law(law_noise):
    def run(noise):
        opts = {"disturbance": replace(SPEC, sensor_noise=noise, law_sensor_noise=law_noise)}
        env = UVMSSubRegionEnv(scenario="uvms-robust-disturbed", duration=0.1, scenario_options=opts)
        obs, _ = env.reset(seed=3)
        obs2, r, *_ = env.step(np.zeros(9, np.float32))
        return obs, obs2, r

    clean, noisy = run(0.0), run(1.0)
    assert not np.array_equal(clean[0], noisy[0]) and not np.array_equal(clean[1], noisy[1])
    assert np.max(np.abs(clean[0][:3] - noisy[0][:3])) < 0.1  # centimetres of position noise
    assert run(1.0)[1].tolist() == noisy[1].tolist()  # seeded
    if not law_noise:
        assert clean[2] == noisy[2]  # the law measures the true state; the reward is the true state's
        return
    assert clean[2] != noisy[2]


def _first_tau(sensor_noise, state=None):
    """The law's force at period 0 of a core seeded 3 (optionally started from ``state``), and what it measured."""
    opts = {"disturbance": replace(SPEC, sensor_noise=sensor_noise, law_sensor_noise=True)}
    core = UVMSCore("uvms-robust-disturbed", 1, duration=0.1, scenario_options=opts)
    core.reset_all([np.random.default_rng(3)])
    if state is not None:
        core.world.state[:] = state
    measured = core._measured.copy()
    core.step(np.zeros((1, 9)))
    return core.world.step_start[2][0], measured


def test_the_law_acts_on_the_measured_state():
    noisy, measured = _first_tau(1.0)
    exact, _ = _first_tau(0.0)
    at_measured, _ = _first_tau(0.0, state=measured)  # same draws: the noise comes after them
    assert np.max(np.abs(noisy - exact)) > 1e-3  # the noise reaches the law's force
    np.testing.assert_allclose(noisy, at_measured, rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("law_options", [{}, {"law_sensor_noise": True, "law_estimate_time": 0.5}])
def test_vec_env_matches_single_envs_bit_for_bit_through_auto_resets(law_options):
    # strong residuals and a tight distance limit end the two environments' episodes at different steps
    kw = {"duration": 0.25, "residual_scale": [400.0] * 3 + [5.0] * 3 + [2.0] * 3, "max_vehicle_distance": 0.004,
          "offset_integral_time": 5.0, "disturbance_observer_time": 1.0}  # both restart with each auto-reset too
    if law_options:  # the law's estimate restarts with each auto-reset as well
        kw["scenario_options"] = law_options
    venv = UVMSVecEnv(n_envs=2, scenario="uvms-robust-disturbed", **kw)
    venv.seed(20)
    obs = [venv.reset()]
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, size=(10, 2, 9)).astype(np.float32)
    dones = []
    for a in actions:
        o, _, d, _ = venv.step(a)
        obs.append(o)
        dones.append(d)
    assert any(d[0] != d[1] for d in dones)  # the environments are out of step
    for b in range(2):
        env = UVMSSubRegionEnv(scenario="uvms-robust-disturbed", **kw)
        single = [env.reset(seed=20 + b)[0]]
        for a in actions:
            o, _, term, trunc, _ = env.step(a[b])
            single.append(env.reset()[0] if term or trunc else o)
        for k, o in enumerate(single):
            np.testing.assert_array_equal(obs[k][b], o)


def test_gymnasium_checker_on_the_disturbed_env():
    import warnings

    from gymnasium.utils.env_checker import check_env

    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(UVMSSubRegionEnv(scenario="uvms-robust-disturbed", duration=0.15), skip_render_check=True)
        # with both features with memory in the observation (they restart at every reset)
        check_env(UVMSSubRegionEnv(scenario="uvms-robust-disturbed", duration=0.15, offset_integral_time=5.0,
                                   disturbance_observer_time=1.0), skip_render_check=True)  # fmt: skip


@pytest.mark.parametrize(
    "overrides, match",
    [
        ({"current_speed": "[0.5, 0.3]"}, "current_speed"),
        ({"current_heading": "200"}, "current_heading"),
        ({"sensor_noise": "-1"}, "sensor_noise"),
        ({"sensor_noise": "nan"}, "sensor_noise"),
        ({"nominal_mismatch": "1.5"}, "nominal_mismatch"),
        ({"thruster_limit": "[10, 10]"}, "thruster_limit"),
        ({"thruster_limit": "[10, 10, 10, 0, 1, 1]"}, "thruster_limit"),
        ({"gauss_markov_time_constant": "0"}, "gauss_markov_time_constant"),
        ({"thruster_limit_spread": "1.0"}, "thruster_limit_spread"),
        ({"law_sensor_noise": "2"}, "law_sensor_noise"),
        ({"model_mismatch": "0.1"}, "nominal_mismatch"),
        ({"current_speeds": "0.2"}, "unknown"),
    ],
)
def test_bad_disturbance_overrides_name_the_field(overrides, match):
    with pytest.raises(ValueError, match=match):
        get_scenario("uvms-robust-disturbed", **overrides)


def test_overrides_reach_the_draws_and_the_config():
    sc = get_scenario("uvms-robust-disturbed", current_speed="[0.2, 0.2]", sensor_noise="0")
    assert sc.disturbance.current_speed == (0.2, 0.2) and sc.disturbance.sensor_noise == 0.0
    assert SPEC.draw(np.random.default_rng(0), SC.params, 1.0).speed != 0.2
    assert sc.disturbance.draw(np.random.default_rng(0), SC.params, 1.0).speed == 0.2
    with pytest.raises(TypeError):
        UVMSDisturbance.coerce({"speed": 1.0})
    with pytest.raises(ValueError, match="scenario_options"):
        UVMSCore(SC, 1, scenario_options={"duration": 1.0})
    with pytest.raises(ValueError, match="controller_overrides"):
        UVMSCore("uvms-robust-disturbed", 1, action_mode="force", controller_overrides={"rho": 1.0})
    with pytest.raises(ValueError, match="thruster_limit"):
        UVMSCore("uvms-robust-disturbed", 1, controller_overrides={"tau_max": [1.0] * 9})


def test_measurement_noise_has_its_standard_deviations_and_spares_unlisted_envs():
    from shoal.envs.physics.rotations import quat_conjugate, quat_multiply
    from shoal.envs.physics.uvms_state import UVMSState
    from shoal.envs.tasks.uvms_randomization import SENSOR_STD

    n = 2000
    x = SC.initial_state((n,))
    rngs = [np.random.default_rng(k) for k in range(n)]
    rngs[5] = None
    y = replace(SPEC, sensor_noise=2.0).measurement_noise(SC.params, x, rngs)
    np.testing.assert_array_equal(y[5], x[5])
    keep = np.arange(n) != 5
    a, b = UVMSState.of(SC.params, x[keep]), UVMSState.of(SC.params, y[keep])
    for name in ("position", "linear_velocity", "angular_velocity", "q", "q_dot"):
        spread = np.std(getattr(b, name) - getattr(a, name), axis=0)
        np.testing.assert_allclose(spread, 2.0 * SENSOR_STD[name], rtol=0.08, err_msg=name)
    np.testing.assert_allclose(np.linalg.norm(b.quaternion, axis=-1), 1.0, atol=1e-12)
    rel = quat_multiply(quat_conjugate(a.quaternion), b.quaternion)  # body-frame rotation: ~ [1, delta / 2]
    np.testing.assert_allclose(np.std(2.0 * rel[:, 1:], axis=0), 2.0 * SENSOR_STD["attitude"], rtol=0.08)
