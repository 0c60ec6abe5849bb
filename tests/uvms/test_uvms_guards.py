"""Tests that guard the UVMS claims against plausible mistakes (each was checked by mutating the code).

* the null-space projection ``(I - J^+ J) z`` [B 11], [B 26] in ``zeta_r`` and in ``zeta_r_dot``:
  the sub-task must not move the end-effector task (``J qd_r = p_md_dot + lambda e_pm`` and its
  time derivative), so replacing the projection by ``z`` fails here;
* the printed sign of [B 54]: ``Phi_hat = -(2 / sigma_r) e^{-sigma_r t} Y^T r + Phi_lower``;
  flipping it (in the law or its default) fails here.
"""

from __future__ import annotations

import numpy as np
import pytest

from shoal.controllers.uvms import SubTask, UVMSSubRegionController
from shoal.envs.physics import uvms as U
from shoal.envs.physics.rotations import euler_to_quat
from shoal.envs.tasks.uvms_scenarios import make_uvms_scenario


def _state(rng: np.random.Generator) -> np.ndarray:
    return U.make_state(
        [2.35, 0.05, -1.7], [0.9, -1.5, 0.4], euler_to_quat([0.05, -0.08, 0.1]),
        rng.normal(scale=0.1, size=6), rng.normal(scale=0.2, size=3),
    )  # fmt: skip


@pytest.fixture
def controller():
    sub = SubTask(manipulability_weight=1.0, joint_limit_weight=0.2, q_min=-2.1, q_max=2.1, c=(0.25, 0.5, 0.25))
    sc = make_uvms_scenario("uvms-sim2", subtask=sub, k_sub=50.0)
    ctrl = UVMSSubRegionController.from_scenario(sc)
    ctrl.reset(())
    return sc, ctrl


def test_subtask_lives_in_the_null_space_of_the_end_effector_task(controller):
    sc, ctrl = controller
    x = _state(np.random.default_rng(0))
    ref = sc.reference(20.0)
    s = ctrl.reference_velocity(x, ref)
    assert np.linalg.norm(s["z"]) > 1e-2  # the sub-task is active
    jac = s["jacobian"]
    qd_r = s["zeta_r"][6:]
    task = np.asarray(ref.p_m_dot)[[0, 2]] + ctrl.gains.lambda_m1 * s["e_pm"]
    np.testing.assert_allclose(jac @ qd_r, task, atol=1e-12)
    assert np.linalg.norm(jac @ s["z"]) > 1e-3  # so an unprojected z would break the identity above


def test_subtask_derivative_lives_in_the_null_space_too(controller):
    """J qd_r_dot + J_dot qd_r = d/dt (p_md_dot + lambda e_pm), the right side by central differences."""
    sc, ctrl = controller
    rng = np.random.default_rng(1)
    x = _state(rng)
    t, h = 20.0, 1e-5
    tau = rng.normal(scale=5.0, size=9)
    s = ctrl.reference_velocity(x, sc.reference(t))

    def task(xx: np.ndarray, tt: float) -> np.ndarray:
        ref = sc.reference(tt)
        return np.asarray(ref.p_m_dot)[[0, 2]] + ctrl.gains.lambda_m1 * ctrl.reference_velocity(xx, ref)["e_pm"]

    xp = U.rk4_step(sc.params, x, tau, h)
    xm = U.rk4_step(sc.params, x, tau, -h)
    sm_dot = (task(xp, t + h) - task(xm, t - h)) / (2 * h)
    view = U.UVMSState.of(sc.params, x)
    jd = U.arm_jacobian_dot(sc.params, view.q, view.q_dot)
    lhs = s["jacobian"] @ s["zeta_r_dot"][6:] + jd @ s["zeta_r"][6:]
    np.testing.assert_allclose(lhs, sm_dot, rtol=1e-5, atol=1e-6)
    # the sub-task's rate is large enough that an unprojected one would break the identity above
    hess = ctrl.subtask.gradient_and_hessian_times(sc.params, view.q, view.q_dot)[1]
    assert np.linalg.norm(s["jacobian"] @ (ctrl.gains.k_sub * hess)) > 1e-3 * (1 + np.linalg.norm(sm_dot))


@pytest.mark.parametrize("t", [0.5, 30.0])
def test_robust_estimate_has_the_printed_sign_of_B54(t):
    sc = make_uvms_scenario("uvms-robust")
    ctrl = UVMSSubRegionController.from_scenario(sc)
    assert ctrl.robust_sign == -1.0  # the default is the printed law
    ctrl.reset(())
    x = _state(np.random.default_rng(2))
    ref = sc.reference(t)
    s = ctrl.reference_velocity(x, ref)
    y = U.regressor_blockdiag(sc.params, x, s["zeta_r"], s["zeta_r_dot"], "paper")[:, :20]
    ytr = y.T @ s["r"]
    assert np.linalg.norm(ytr) > 1e-3
    ctrl(x, ref, t)
    expected = -(2.0 / ctrl.sigma_r) * np.exp(-ctrl.sigma_r * t) * ytr + 0.0  # Phi_lower = 0
    np.testing.assert_allclose(ctrl.phi_hat[:20], expected, rtol=1e-9, atol=1e-12)
    # with the printed sign the feedforward adds -(2/sigma) e^{-sigma t} r^T Y Y^T r <= 0 to r^T tau
    assert s["r"] @ (y @ ctrl.phi_hat[:20]) < 0.0
    stable = UVMSSubRegionController.from_scenario(sc, robust_sign=1.0)
    stable.reset(())
    stable(x, ref, t)
    np.testing.assert_allclose(stable.phi_hat[:20], -expected, rtol=1e-9, atol=1e-12)
