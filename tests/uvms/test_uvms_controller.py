"""UVMS sub-region controller [B 16]-[B 56] (shoal.controllers.uvms)."""

from __future__ import annotations

import numpy as np
import pytest

from shoal.controllers.uvms import SubTask, UVMSGains, UVMSSubRegionController
from shoal.controllers.uvms_error_kernels import attitude_error as _attitude_error_into
from shoal.envs.physics import uvms as U
from shoal.envs.physics.rotations import euler_to_quat, quat_to_rot
from shoal.envs.tasks.uvms_scenarios import BASE_SCENARIOS, make_uvms_scenario


def _off_region_state(rng: np.random.Generator) -> np.ndarray:
    """A moving state clearly outside both sub-regions of uvms-sim2 at t = 20 s."""
    return U.make_state(
        [2.35, 0.05, -1.7],
        [0.9, -1.5, 0.4],
        euler_to_quat([0.05, -0.08, 0.1]),
        rng.normal(scale=0.1, size=6),
        rng.normal(scale=0.2, size=3),
    )


@pytest.fixture
def scenario():
    sub = SubTask(manipulability_weight=1.0, joint_limit_weight=0.2, q_min=-2.1, q_max=2.1, c=(0.25, 0.5, 0.25))
    return make_uvms_scenario("uvms-sim2", subtask=sub, k_sub=2.0)


def attitude_error(e: np.ndarray, e_d: np.ndarray) -> np.ndarray:
    out = np.empty(4)
    _attitude_error_into(np.asarray(e, dtype=float), np.asarray(e_d, dtype=float), out)
    return out


def test_attitude_error_convention():
    e = np.array([1.0, 0.0, 0.0, 0.0])
    np.testing.assert_allclose(attitude_error(e, e), [1, 0, 0, 0])
    e_d = euler_to_quat([0.0, 0.0, 0.1])  # desired: yawed by +0.1 rad
    et = attitude_error(e, e_d)
    np.testing.assert_allclose(et[1:], [0, 0, np.sin(0.05)], atol=1e-12)
    np.testing.assert_allclose(quat_to_rot(et), quat_to_rot(e).T @ quat_to_rot(e_d), atol=1e-12)
    assert attitude_error(e, -e_d)[0] > 0  # sign fixed: e~0 >= 0


def test_reference_velocity_derivative_matches_finite_differences(scenario):
    rng = np.random.default_rng(0)
    ctrl = UVMSSubRegionController.from_scenario(scenario)
    ctrl.reset(())
    x = _off_region_state(rng)
    t, h = 20.0, 1e-5
    tau = rng.normal(scale=5.0, size=9)
    s = ctrl.reference_velocity(x, scenario.reference(t))
    assert np.linalg.norm(s["e_pv"]) > 0 and np.linalg.norm(s["e_pm"]) > 0
    xp = U.rk4_step(scenario.params, x, tau, h)
    xm = U.rk4_step(scenario.params, x, tau, -h)
    zp = ctrl.reference_velocity(xp, scenario.reference(t + h))["zeta_r"]
    zm = ctrl.reference_velocity(xm, scenario.reference(t - h))["zeta_r"]
    fd = (zp - zm) / (2 * h)
    np.testing.assert_allclose(s["zeta_r_dot"], fd, rtol=1e-4, atol=1e-6)


def test_coupled_regressor_feedforward_is_exact_model(scenario):
    rng = np.random.default_rng(1)
    ctrl = UVMSSubRegionController.from_scenario(scenario, regressor="coupled")
    ctrl.reset(())
    x = _off_region_state(rng)
    s = ctrl.reference_velocity(x, scenario.reference(20.0))
    y = U.regressor(scenario.params, x, s["zeta_r"], s["zeta_r_dot"], "paper")
    ref = U.lhs(scenario.params, x, s["zeta_r"], s["zeta_r_dot"])
    np.testing.assert_allclose(y @ ctrl.phi_hat, ref, rtol=1e-10, atol=1e-10)
    # block-diagonal: the vehicle block is exact for the vehicle alone, off-diagonal blocks are zero
    yb = U.regressor_blockdiag(scenario.params, x, s["zeta_r"], s["zeta_r_dot"], "paper")
    assert np.all(yb[:6, 20:] == 0) and np.all(yb[6:, :20] == 0)
    np.testing.assert_allclose(yb[:6, :20], y[:6, :20])


def test_control_law_structure(scenario):
    """tau = K0 Kp e + Kr r + Y Phi_hat [B 30] with the diagnostics' pieces."""
    rng = np.random.default_rng(2)
    ctrl = UVMSSubRegionController.from_scenario(scenario, regressor="coupled")
    ctrl.reset(())
    x = _off_region_state(rng)
    ref = scenario.reference(20.0)
    tau = ctrl(x, ref, 20.0)
    s = ctrl.reference_velocity(x, ref)
    kp = np.array(scenario.gains.kp)
    rot = quat_to_rot(x[3:7])
    k0kpe = np.concatenate((rot.T @ (kp[:3] * s["e_pv"]), kp[3:6] * s["e1"], s["jacobian"].T @ (kp[6:8] * s["e_pm"])))
    ff = U.lhs(scenario.params, x, s["zeta_r"], s["zeta_r_dot"])
    np.testing.assert_allclose(tau, k0kpe + np.array(scenario.gains.kr) * s["r"] + ff, rtol=1e-9, atol=1e-9)
    # e_sub = (I - J^+ J) r_m [B 28]
    np.testing.assert_allclose(ctrl.diagnostics["e_sub"], s["null"] @ s["r"][6:], atol=1e-12)


def test_adaptation_law_direction(scenario):
    """Phi_hat_dot = Gamma^-1 Y^T r [B 31]."""
    rng = np.random.default_rng(3)
    gains = UVMSGains(gamma_inv=0.5)
    ctrl = UVMSSubRegionController.from_scenario(scenario, gains=gains, regressor="coupled")
    ctrl.reset(())
    x = _off_region_state(rng)
    ref = scenario.reference(20.0)
    phi0 = ctrl.phi_hat.copy()
    ctrl(x, ref, 20.0)
    ctrl(x, ref, 20.001)
    s = ctrl.reference_velocity(x, ref)
    y = U.regressor(scenario.params, x, s["zeta_r"], s["zeta_r_dot"], "paper")
    np.testing.assert_allclose(ctrl.phi_hat - phi0, 0.001 * 0.5 * y.T @ s["r"], rtol=1e-9, atol=1e-12)


def test_robust_law_gains_decay():
    sc = make_uvms_scenario("uvms-robust")
    rng = np.random.default_rng(4)
    ctrl = UVMSSubRegionController.from_scenario(sc)
    ctrl.reset(())
    x = _off_region_state(rng)
    ctrl(x, sc.reference(1.0), 1.0)
    early = np.linalg.norm(ctrl.diagnostics["tau_robust"])
    assert early > 1.0  # rho e^{-sigma t / 2} |Y Y^T r| / |Y^T r|
    ctrl(x, sc.reference(5000.0), 5000.0)
    assert np.linalg.norm(ctrl.diagnostics["tau_robust"]) < 1e-8 * max(early, 1.0)
    np.testing.assert_allclose(ctrl.phi_hat[:20], 0.0, atol=1e-15)  # Phi_hat -> Phi_lower = 0


def test_subtask_gradient_signs():
    prm = U.UVMSParams()
    q = np.array([0.3, -1.9, 0.5])
    man = SubTask(manipulability_weight=1.0)
    np.testing.assert_allclose(man.gradient(prm, q), U.manipulability_gradient(prm, q))
    jl = SubTask(joint_limit_weight=1.0, q_min=-2.1, q_max=2.1)
    # descending H_jl pushes q2 = -1.9 away from the limit -2.1 (z_2 > 0)
    assert jl.gradient(prm, q)[1] > 0
    assert not SubTask().active


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"law": "pid"}, "law"),
        ({"regressor": "diag"}, "regressor"),
        ({"robust_sign": 2.0}, "robust_sign"),
        ({"phi_lower": "upper"}, "phi_lower"),
        ({"current": (0.3, 0.0, 0.0)}, "current"),
    ],
)
def test_controller_validation(kwargs, match):
    sc = make_uvms_scenario("uvms-sim1")
    with pytest.raises(ValueError, match=match):
        UVMSSubRegionController.from_scenario(sc, **kwargs)


def test_call_before_reset_says_so():
    sc = make_uvms_scenario("uvms-sim1")
    ctrl = UVMSSubRegionController.from_scenario(sc)
    for t in (0.0, np.zeros(2)):  # a per-environment time used to fail on the missing batch shape
        with pytest.raises(RuntimeError, match=r"call reset\(batch_shape\) first"):
            ctrl(sc.initial_state((2,)), sc.reference(np.zeros(2)), t)


def test_gains_validation():
    with pytest.raises(ValueError, match="kp"):
        UVMSGains(kp=(1.0, 2.0))
    with pytest.raises(ValueError, match="lambda_v1"):
        UVMSGains(lambda_v1=-1.0)


def test_scenarios_build():
    for name in BASE_SCENARIOS:
        sc = make_uvms_scenario(name)
        x = sc.initial_state()
        assert x.shape == (19,)
        ctrl = UVMSSubRegionController.from_scenario(sc)
        ctrl.reset(())
        tau = ctrl(x, sc.reference(0.0), 0.0)
        assert tau.shape == (9,) and np.all(np.isfinite(tau))
    with pytest.raises(ValueError, match="unknown"):
        make_uvms_scenario("uvms-sim9")


def test_controller_batched_matches_single(scenario):
    rng = np.random.default_rng(5)
    xs = np.stack([_off_region_state(rng) for _ in range(3)])
    ctrl = UVMSSubRegionController.from_scenario(scenario)
    ctrl.reset((3,))
    tb = ctrl(xs, scenario.reference(20.0, (3,)), 20.0)
    for i in range(3):
        c1 = UVMSSubRegionController.from_scenario(scenario)
        c1.reset(())
        np.testing.assert_allclose(tb[i], c1(xs[i], scenario.reference(20.0), 20.0), rtol=1e-10, atol=1e-10)


def test_measured_current_and_nominal_lower_bound():
    """``current=`` [B 96] and ``phi_lower="nominal"``: with the coupled regressor and the true
    parameters the robust law's feedforward is the plant's own inverse dynamics under that current.

    Exact only without added mass: the paper's parameter structure lumps the added mass into the
    rigid-body mass, so its terms see the absolute velocity (documented on ``current``)."""
    from dataclasses import replace

    from shoal.envs.physics.current import SinusoidalCurrent

    prm = U.UVMSParams(
        vehicle=replace(U.ellipsoid_vehicle(), added_mass=np.zeros((6, 6))), link_added_mass_fraction=(0.0,) * 6
    )
    sc = make_uvms_scenario("uvms-robust", params=prm)
    cur = SinusoidalCurrent()
    rng = np.random.default_rng(5)
    x = _off_region_state(rng)
    ctrl = UVMSSubRegionController.from_scenario(
        sc, regressor="coupled", current=cur, phi_lower="nominal", law="robust"
    )
    ctrl.reset(())
    t = 3.0
    s = ctrl.reference_velocity(x, sc.reference(t))
    y = U.regressor(sc.params, x, s["zeta_r"], s["zeta_r_dot"], "paper", current=cur(t))
    ref = U.lhs(sc.params, x, s["zeta_r"], s["zeta_r_dot"], current=cur(t))
    np.testing.assert_allclose(y @ U.theta_from_params(sc.params, "paper"), ref, rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(ctrl.spec.phi_lower, U.theta_from_params(sc.params, "paper")[:20])
    # with the robust terms switched off (rho = 0, a decay of 1e6 1/s) the law's feedforward is the exact
    # model at the measured current: tau = K0 Kp e + K_r r + lhs(zeta_r, zeta_r_dot, current)
    quiet = UVMSSubRegionController.from_scenario(
        sc, regressor="coupled", current=cur, phi_lower="nominal", law="robust", rho=0.0, sigma_r=1e6
    )
    quiet.reset(())
    tau_q = quiet(x, sc.reference(t), t)
    fb = quiet.diagnostics["tau_feedback"]
    np.testing.assert_allclose(tau_q - fb, ref, rtol=1e-9, atol=1e-9)
    tau = ctrl(x, sc.reference(t), t)
    assert np.all(np.isfinite(tau))
