"""The compiled UVMS kernels (``uvms_kernels``) against the shared numpy pieces and at their numpy-facing wrappers.

* :func:`body_wrench` is the per-body Kirchhoff equation of the vehicle model
  :func:`shoal.envs.physics.dynamics.lhs_cf` (used by the multi-AUV side): both agree on random
  bodies, velocities, accelerations and currents (the UVMS model is the compiled one; this test
  keeps the two systems on the same equations);
* :func:`quat_rotation` is :func:`shoal.envs.physics.rotations.rot_cf`;
* the wrappers convert float32, non-contiguous and broadcast inputs before the kernels see them,
  and reject wrong shapes with the name of the input.
"""

from __future__ import annotations

import numpy as np
import pytest

from shoal.envs.physics import dynamics as dyn
from shoal.envs.physics import uvms as U
from shoal.envs.physics import uvms_kernels as K
from shoal.envs.physics.rotations import quat_normalize, rot_cf
from shoal.envs.physics.uvms_dynamics import _terms


@pytest.fixture(scope="module")
def params() -> U.UVMSParams:
    return U.UVMSParams()


def _random_theta(rng: np.random.Generator) -> np.ndarray:
    """A full 58-entry parameter vector with dense symmetric positive-definite mass matrices."""
    a = rng.normal(size=(6, 6))
    b = rng.normal(size=(6, 6))
    m_rb, m_a = a @ a.T + 6 * np.eye(6), b @ b.T + 3 * np.eye(6)
    return np.concatenate((dyn.vech(m_rb), dyn.vech(m_a), rng.uniform(0, 5, 6), rng.uniform(0, 3, 6),
                           rng.normal(size=1), rng.normal(size=3)))  # fmt: skip


def test_body_wrench_is_the_vehicle_model(params):
    rng = np.random.default_rng(3)
    for _ in range(20):
        theta = _random_theta(rng)
        k = quat_normalize(rng.normal(size=4))
        down = rot_cf(k[:, None])[2, :, 0]  # R^T e_z
        nu, v, a, c, cd = (rng.normal(size=6) for _ in range(5))
        c[3:] = cd[3:] = 0.0  # a current moves, it does not turn
        nu_h, v_h, a_h = nu - c, v - c, a - cd
        terms = dyn.unpack_theta(theta)
        ref = dyn.lhs_cf(terms, down[:, None], nu[:, None], v[:, None], a[:, None],
                         nu_h[:, None], v_h[:, None], a_h[:, None])[:, 0]  # fmt: skip
        m_rb, m_a, d_lin, d_quad, restoring = (x[0, 0] for x in _terms(theta[None, None, :]))
        out = np.empty(12)
        K.body_wrench(m_rb, m_a, d_lin, d_quad, restoring, down, nu, v, a, nu_h, v_h, a_h, out)
        np.testing.assert_allclose(out[:6], ref, rtol=1e-12, atol=1e-12 * np.max(np.abs(ref)))


def test_quat_rotation_is_rot_cf():
    rng = np.random.default_rng(4)
    for _ in range(10):
        e = quat_normalize(rng.normal(size=4))
        out = np.empty((3, 3))
        K.quat_rotation(e, out)
        np.testing.assert_array_equal(out, rot_cf(e[:, None])[..., 0])


def _states(params, rng, b):
    x = U.make_state(rng.normal(size=(b, 3)), rng.normal(size=(b, 3)), quat_normalize(rng.normal(size=(b, 4))),
                     rng.normal(size=(b, 6)), rng.normal(size=(b, 3)))  # fmt: skip
    return x


def test_wrappers_convert_float32_non_contiguous_and_broadcast_inputs(params):
    rng = np.random.default_rng(5)
    x = _states(params, rng, 4)
    tau = rng.normal(size=params.n_dof)
    ref = U.state_derivative(params, x, np.broadcast_to(tau, (4, params.n_dof)).copy())
    np.testing.assert_array_equal(U.state_derivative(params, x, tau), ref)  # tau broadcast
    wide = np.zeros((4, 2 * x.shape[1]))
    wide[:, ::2] = x
    np.testing.assert_array_equal(U.state_derivative(params, wide[:, ::2], tau), ref)  # strided view
    x32 = x.astype(np.float32)
    from64 = U.state_derivative(params, x32.astype(float), tau)
    np.testing.assert_array_equal(U.state_derivative(params, x32, tau), from64)
    y = U.regressor_blockdiag(params, x[::-1], tau, tau)[::-1]  # reversed (negative-stride) batch
    np.testing.assert_array_equal(y, U.regressor_blockdiag(params, x, tau, tau))


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda p, x: U.state_derivative(p, x, np.zeros(5)), "tau"),
        (lambda p, x: U.lhs(p, x, v=np.zeros(4)), "v"),
        (lambda p, x: U.regressor(p, x, np.zeros(9), np.zeros(8)), "a"),
        (lambda p, x: U.forward_dynamics(p, x, np.zeros(9), current=(np.zeros(2), np.zeros(3))), "current"),
        (lambda p, x: U.rk4_step(p, x[:, :-1], np.zeros(9), 1e-3), "state"),
        (lambda p, x: U.mass_matrix(p, np.zeros(4)), "q"),
    ],
)
def test_wrappers_name_the_bad_input(params, call, match):
    x = _states(params, np.random.default_rng(6), 2)
    with pytest.raises(ValueError, match=match):
        call(params, x)
