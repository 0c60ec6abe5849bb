"""The plant kernel (linear maps read off ``lhs_cf``) against the model's definition."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from shoal.envs.physics import VEHICLE_MODELS, ConstantCurrent, SinusoidalCurrent, get_vehicle, lhs, rk4_step
from shoal.envs.physics import acceleration as kernel_acceleration
from shoal.envs.physics import state_derivative as kernel_derivative
from shoal.envs.physics.dynamics import body_current_cf
from shoal.envs.physics.plant import BLOCK
from shoal.envs.physics.rotations import quat_derivative_cf, rot_cf

MODELS = sorted(VEHICLE_MODELS)


def definition_derivative(params, x, tau, v_c=None, v_c_dot=None):
    """``x_dot`` straight from [A 1], [B 4] and ``nu_dot = M^-1 (tau - lhs)`` with the current
    acting through the relative velocity [B 95]; batch-last ``x (n, 13)``."""
    q, nu = x[:, 3:7], x[:, 7:]
    rot = rot_cf(q.T)  # (3, 3, n), also for a quaternion slightly off the unit sphere
    p_dot = np.einsum("ijn,nj->ni", rot, nu[:, :3])
    e_dot = quat_derivative_cf(q.T, nu[:, 3:].T).T
    k = rot[2].T
    if v_c is None:
        bias = lhs(params.terms, k, nu, nu, None)
    else:
        vc_b, vcd_b = body_current_cf(q.T, nu[:, 3:].T, v_c.T, v_c_dot.T, rot)
        zeros = np.zeros_like(vc_b.T)
        nu_r = nu - np.concatenate((vc_b.T, zeros), axis=1)
        a_h = -np.concatenate((vcd_b.T, zeros), axis=1)
        bias = lhs(params.terms, k, nu, nu, None, nu_r, nu_r, a_h)
    nu_dot = (tau - bias) @ params.mass_matrix_inverse.T
    return np.concatenate((p_dot, e_dot, nu_dot), axis=1)


def random_packed(rng, n):
    x = rng.normal(size=(n, 13))
    x[:, 3:7] /= np.linalg.norm(x[:, 3:7], axis=1, keepdims=True)
    x[:, 3:7] *= rng.uniform(0.98, 1.02, size=(n, 1))  # RK4 stages leave the unit sphere
    return x


@pytest.mark.parametrize("name", MODELS)
def test_kernel_equals_model_definition_in_still_water(name):
    params = get_vehicle(name)
    rng = np.random.default_rng(0)
    x = random_packed(rng, 50)
    tau = rng.normal(size=(50, 6)) * 20
    want = definition_derivative(params, x, tau)
    got = kernel_derivative(params, x, tau)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())


@pytest.mark.parametrize("name", MODELS)
def test_kernel_equals_model_definition_with_current(name):
    params = get_vehicle(name)
    rng = np.random.default_rng(1)
    x = random_packed(rng, 30)
    tau = rng.normal(size=(30, 6)) * 20
    v_c, v_c_dot = rng.normal(size=(30, 3)), rng.normal(size=(30, 3))
    want = definition_derivative(params, x, tau, v_c, v_c_dot)
    got = kernel_derivative(params, x, tau, lambda t: (v_c, v_c_dot))
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * np.abs(want).max())


@pytest.mark.parametrize("current", [None, ConstantCurrent([0.2, -0.1, 0.05]), SinusoidalCurrent()])
def test_vehicles_are_independent_of_batch_size_and_position(current):
    """Across block boundaries (BLOCK vehicles per BLAS call) and at any position in the batch,
    a vehicle's step is bit for bit the same."""
    params = get_vehicle("odin")
    rng = np.random.default_rng(2)
    n = 2 * BLOCK + 7
    x = random_packed(rng, n)
    x[:, 3:7] /= np.linalg.norm(x[:, 3:7], axis=1, keepdims=True)
    tau = rng.normal(size=(n, 6)) * 10
    batched = rk4_step(params, x, tau, 0.05, current, 0.3)
    for i in (0, 3, BLOCK - 1, BLOCK, n - 1):
        single = rk4_step(params, x[i : i + 1], tau[i : i + 1], 0.05, current, 0.3)
        np.testing.assert_array_equal(batched[i : i + 1], single)
    perm = rng.permutation(n)
    np.testing.assert_array_equal(rk4_step(params, x[perm], tau[perm], 0.05, current, 0.3), batched[perm])


def test_returned_states_do_not_alias_the_workspace():
    params = get_vehicle("odin")
    rng = np.random.default_rng(3)
    x = random_packed(rng, 4)
    first = rk4_step(params, x, np.zeros((4, 6)), 0.05)
    kept = first.copy()
    rk4_step(params, x * 0.5, np.ones((4, 6)), 0.05)
    np.testing.assert_array_equal(first, kept)


@pytest.mark.parametrize("current", [None, ConstantCurrent([0.2, -0.1, 0.05])])
@pytest.mark.parametrize("batch", [(4,), (2, 3)])
def test_derivative_and_acceleration_results_are_owned_by_the_caller(batch, current):
    """A held result of ``state_derivative`` / ``acceleration`` is not changed by the next call
    with the same batch size (both used to be views into the per-thread workspace)."""
    params = get_vehicle("odin")
    rng = np.random.default_rng(5)
    n = int(np.prod(batch))
    x1, x2 = (random_packed(rng, n).reshape(*batch, 13) for _ in range(2))
    tau1, tau2 = (rng.normal(size=(*batch, 6)) * 20 for _ in range(2))
    d1 = kernel_derivative(params, x1, tau1, current)
    a1 = kernel_acceleration(params, x1, tau1, current)
    kept_d, kept_a = d1.copy(), a1.copy()
    kernel_derivative(params, x2, tau2, current)
    kernel_acceleration(params, x2, tau2, current)
    rk4_step(params, x2, tau2, 0.05, current)
    np.testing.assert_array_equal(d1, kept_d)
    np.testing.assert_array_equal(a1, kept_a)
    np.testing.assert_array_equal(a1, kept_d[..., 7:])
    for arr in (d1, a1):
        assert arr.flags.owndata and arr.flags.writeable and arr.flags.c_contiguous


@pytest.mark.parametrize("current", [None, SinusoidalCurrent()])
def test_rk4_written_on_state_derivative_matches_step(current):
    """A textbook RK4 on the public derivative reproduces ``rk4_step`` (to round-off: the
    stage arithmetic is ordered differently)."""
    params = get_vehicle("odin")
    rng = np.random.default_rng(6)
    x = random_packed(rng, 6)
    x[:, 3:7] /= np.linalg.norm(x[:, 3:7], axis=1, keepdims=True)
    tau = rng.normal(size=(6, 6)) * 20
    dt, t = 0.05, 0.7

    def f(y, ti):
        return kernel_derivative(params, y, tau, current, ti)

    k1 = f(x, t)
    k2 = f(x + 0.5 * dt * k1, t + 0.5 * dt)
    k3 = f(x + 0.5 * dt * k2, t + 0.5 * dt)
    k4 = f(x + dt * k3, t + dt)
    y = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    y[:, 3:7] /= np.linalg.norm(y[:, 3:7], axis=1, keepdims=True)
    np.testing.assert_allclose(y, rk4_step(params, x, tau, dt, current, t), rtol=0, atol=1e-12)


def test_threads_do_not_share_workspaces():
    params = get_vehicle("odin")
    rng = np.random.default_rng(4)
    xs = [random_packed(rng, 8) for _ in range(4)]
    want = []
    for x in xs:
        y = x
        for _ in range(200):
            y = rk4_step(params, y, np.ones((8, 6)), 0.01)
        want.append(y)
    got = [None] * len(xs)

    def run(i):
        y = xs[i]
        for _ in range(200):
            y = rk4_step(params, y, np.ones((8, 6)), 0.01)
        got[i] = y

    threads = [threading.Thread(target=run, args=(i,)) for i in range(len(xs))]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for g, w in zip(got, want, strict=True):
        np.testing.assert_array_equal(g, w)
