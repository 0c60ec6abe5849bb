"""The compiled arm kinematics (envs/physics/arm_kernels.py) against the batched numpy forms of arm.py
and against finite differences."""

from __future__ import annotations

import numpy as np
import pytest

from shoal.envs.physics import arm
from shoal.envs.physics import arm_kernels as K
from shoal.envs.physics.uvms_params import UVMSParams


@pytest.fixture
def work():
    n = UVMSParams().n_links
    return {"th": np.zeros(n), "td": np.zeros(n), "rev": np.zeros((2, n)), "jac": np.zeros((2, n))}


@pytest.mark.parametrize("seed", range(4))
def test_compiled_arm_matches_numpy_and_finite_differences(seed, work):
    p = UVMSParams()
    n, length, base = p.n_links, p.link_length, np.array(p.base_position, dtype=float)
    rng = np.random.default_rng(seed)
    q, qd = rng.uniform(-1.5, 1.5, n), rng.normal(size=n)
    ee = np.zeros(3)
    K.end_effector_xz(q, length, base, work["th"], ee)
    np.testing.assert_allclose(ee, arm.end_effector_position(p, q), atol=1e-15)
    jac = np.zeros((2, n))
    K.task_jacobian(q, length, work["th"], jac)
    np.testing.assert_allclose(jac, arm.arm_jacobian(p, q), atol=1e-15)
    jd = np.zeros((2, n))
    K.task_jacobian_dot(q, qd, length, work["th"], work["td"], jd)
    h = 1e-6
    fd = (arm.arm_jacobian(p, q + h * qd) - arm.arm_jacobian(p, q - h * qd)) / (2 * h)
    np.testing.assert_allclose(jd, fd, atol=1e-8)
    for sqrt in (False, True):
        g = np.zeros(n)
        det = K.manipulability_gradient(q, length, sqrt, work["th"], work["rev"], work["jac"], g)
        assert det == pytest.approx(arm.manipulability(p, q))
        fd = [(arm.manipulability(p, q + h * e, sqrt) - arm.manipulability(p, q - h * e, sqrt)) / (2 * h)
              for e in np.eye(n)]  # fmt: skip
        np.testing.assert_allclose(g, fd, rtol=1e-6, atol=1e-9)
        np.testing.assert_allclose(g, arm.manipulability_gradient(p, q, sqrt), rtol=1e-12, atol=1e-15)
    lo, hi, c = np.full(n, -2.1), np.full(n, 2.1), np.array([0.25, 0.5, 0.25])
    grad, hess = np.zeros(n), np.zeros(n)
    K.joint_limit_gradient_hessian(q, lo, hi, c, grad, hess)
    np.testing.assert_allclose(grad, arm.joint_limit_gradient(q, lo, hi, c), rtol=1e-13)
    np.testing.assert_allclose(hess, arm.joint_limit_hessian(q, lo, hi, c), rtol=1e-13)
