"""Physics identities of the 6-DOF model: skew Coriolis, regressor = model, energy, RK4."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from shoal.envs.physics import (
    VEHICLE_MODELS,
    VehicleState,
    coriolis_matrix,
    get_vehicle,
    kinetic_energy,
    lhs,
    mechanical_energy,
    regressor,
    rk4_step,
    state_derivative,
    step,
)
from shoal.envs.physics.rotations import gravity_direction_body, skew

MODELS = sorted(VEHICLE_MODELS)


def random_state(rng: np.random.Generator, shape=(3, 4)) -> VehicleState:
    return VehicleState.from_fields(
        rng.normal(size=(*shape, 3)),
        euler=rng.uniform(-1.0, 1.0, size=(*shape, 3)),
        velocity=rng.normal(size=(*shape, 6)),
    )


def explicit_lhs(params, state, v, a):
    """``M a + C(nu) v + D(nu) v + g`` from matrices (independent of the kernels)."""
    nu = state.velocity
    m = params.mass_matrix
    c = coriolis_matrix(m, nu)
    d = params.damping_linear + params.damping_quadratic * np.abs(nu)
    k = state.rotation[..., 2, :]
    w, b = params.weight, params.buoyancy
    g = -np.concatenate(((w - b) * k, np.cross(w * params.r_g - b * params.r_b, k)), axis=-1)
    return a @ m.T + (c @ v[..., None])[..., 0] + d * v + g


@pytest.mark.parametrize("name", MODELS)
def test_coriolis_is_skew_symmetric(name):
    rng = np.random.default_rng(0)
    p = get_vehicle(name)
    nu = rng.normal(size=(10, 6))
    for m in (p.mass_matrix, p.rigid_body_mass, p.added_mass):
        c = coriolis_matrix(m, nu)
        np.testing.assert_allclose(c, -np.swapaxes(c, -1, -2), atol=1e-12)
        # and C nu nu^T skew => nu^T C nu = 0
        assert np.max(np.abs(np.einsum("bi,bij,bj->b", nu, c, nu))) < 1e-9


@pytest.mark.parametrize("name", MODELS)
def test_regressor_times_theta_equals_model(name):
    rng = np.random.default_rng(1)
    p = get_vehicle(name)
    state = random_state(rng)
    v, a = rng.normal(size=(3, 4, 6)), rng.normal(size=(3, 4, 6))
    k = gravity_direction_body(state.quaternion)
    model = lhs(p.terms, k, state.velocity, v, a)
    reference = explicit_lhs(p, state, v, a)
    # the hydrodynamic arguments default each on its own (giving nu_h alone kept M_A a out before)
    nu, scale = state.velocity, np.max(np.abs(reference))
    for given in ({"nu_h": nu}, {"v_h": v}, {"a_h": a}, {"nu_h": nu, "v_h": v}):
        np.testing.assert_allclose(lhs(p.terms, k, nu, v, a, **given), model, rtol=0, atol=1e-13 * scale)
    scale = np.max(np.abs(reference))
    np.testing.assert_allclose(model, reference, atol=1e-10 * scale)
    y = regressor(state, v, a, "full")
    assert y.shape == (3, 4, 6, 58)
    np.testing.assert_allclose(y @ p.theta("full"), model, atol=1e-10 * scale)
    if p.is_paper_structure:
        y20 = regressor(state, v, a, "paper")
        assert y20.shape == (3, 4, 6, 20)
        np.testing.assert_allclose(y20 @ p.theta("paper"), model, atol=1e-10 * scale)


def test_paper_structure_rejected_for_non_diagonal_model():
    with pytest.raises(ValueError, match="structure"):
        get_vehicle("remus100").theta("paper")


def _conservative(name):
    p = get_vehicle(name)
    return dataclasses.replace(
        p,
        damping_linear=np.zeros(6),
        damping_quadratic=np.zeros(6),
        volume=p.mass / p.rho,
        r_b=p.r_g,
    )


@pytest.mark.parametrize("name", MODELS)
def test_kinetic_energy_conserved_and_rk4_fourth_order(name):
    p = _conservative(name)
    rng = np.random.default_rng(2)
    s0 = VehicleState.from_fields(np.zeros((1, 3)), euler=[[0.2, -0.1, 0.3]], velocity=rng.normal(size=(1, 6)) * 0.5)
    e0 = kinetic_energy(p, s0)[0]
    errors = []
    for dt in (0.04, 0.02):
        s = s0
        for _ in range(round(2.0 / dt)):
            s = step(p, s, np.zeros((1, 6)), dt)
        errors.append(abs(kinetic_energy(p, s)[0] - e0))
    assert errors[1] < 1e-6 * max(e0, 1.0)
    assert errors[0] / max(errors[1], 1e-300) > 12.0  # ~16 for fourth order


@pytest.mark.parametrize("name", MODELS)
def test_mechanical_energy_never_increases_with_damping(name):
    p = get_vehicle(name)
    rng = np.random.default_rng(3)
    s = VehicleState.from_fields(np.zeros((1, 3)), euler=[[0.3, 0.2, -0.5]], velocity=rng.normal(size=(1, 6)))
    e_prev = mechanical_energy(p, s)[0]
    for _ in range(400):
        s = step(p, s, np.zeros((1, 6)), 0.01)
        e = mechanical_energy(p, s)[0]
        assert e <= e_prev + 1e-9 * max(1.0, abs(e_prev))
        e_prev = e


def test_rotation_derivative_is_r_times_skew_omega():
    rng = np.random.default_rng(4)
    p = get_vehicle("odin")
    s = VehicleState.from_fields(np.zeros((5, 3)), euler=rng.uniform(-1, 1, (5, 3)), velocity=rng.normal(size=(5, 6)))
    x_dot = state_derivative(p, s.data, np.zeros((5, 6)))
    h = 1e-6
    r_plus = VehicleState(s.data + h * x_dot).rotation
    r_minus = VehicleState(s.data - h * x_dot).rotation
    r_dot = (r_plus - r_minus) / (2 * h)
    np.testing.assert_allclose(r_dot, s.rotation @ skew(s.angular_velocity), atol=1e-7)


@pytest.mark.slow  # about 13 s; see test_quaternion_norm_stays_one_batched for the default run
def test_quaternion_norm_stays_one_over_1e5_steps():
    p = get_vehicle("odin")
    s = VehicleState.from_fields(np.zeros((1, 3)), velocity=[[0.1, 0, 0, 0.5, -0.4, 0.9]])
    tau = np.array([[0.0, 0.0, 0.0, 5.0, -3.0, 2.0]])
    for _ in range(100):
        s = step(p, s, tau, 10.0, n_substeps=1000)  # 100 x 1000 = 1e5 RK4 steps of 0.01 s
        assert abs(np.linalg.norm(s.quaternion) - 1.0) < 1e-12


def test_quaternion_norm_stays_one_batched():
    """The fast companion of the slow 1e5-step check: 64 vehicles spinning about random axes,
    1e4 steps each, norm within 1e-12 of one after every step block."""
    p = get_vehicle("odin")
    rng = np.random.default_rng(11)
    vel = np.concatenate((rng.normal(size=(64, 3)) * 0.1, rng.normal(size=(64, 3))), axis=1)
    s = VehicleState.from_fields(np.zeros((64, 3)), velocity=vel)
    tau = rng.normal(size=(64, 6)) * 3.0
    for _ in range(10):
        s = step(p, s, tau, 10.0, n_substeps=1000)
        assert np.max(np.abs(np.linalg.norm(s.quaternion, axis=-1) - 1.0)) < 1e-12


def test_rk4_matches_solve_ivp():
    p = get_vehicle("bluerov2_heavy")
    rng = np.random.default_rng(5)
    s0 = VehicleState.from_fields(np.zeros((1, 3)), euler=[[0.1, 0.2, 0.3]], velocity=rng.normal(size=(1, 6)) * 0.3)
    tau = rng.normal(size=(1, 6)) * 5.0

    def f(_t, x):
        return state_derivative(p, x[None, :], tau)[0]

    sol = solve_ivp(f, (0.0, 3.0), s0.data[0], rtol=1e-11, atol=1e-12, method="DOP853")
    s = s0
    for _ in range(300):
        s = step(p, s, tau, 0.01)
    exact = sol.y[:, -1]
    exact[3:7] /= np.linalg.norm(exact[3:7])
    np.testing.assert_allclose(s.data[0], exact, atol=1e-6)


def test_batch_equals_single_runs_exactly():
    p = get_vehicle("odin")
    rng = np.random.default_rng(6)
    batch = random_state(rng, shape=(8, 4))
    taus = rng.normal(size=(20, 8, 4, 6)) * 10
    x = batch.data
    singles = [batch.data[b : b + 1].copy() for b in range(8)]
    for k in range(20):
        x = rk4_step(p, x, taus[k], 0.05)
        singles = [rk4_step(p, singles[b], taus[k, b : b + 1], 0.05) for b in range(8)]
    for b in range(8):
        np.testing.assert_array_equal(x[b : b + 1], singles[b])


def test_step_rejects_bad_input():
    p = get_vehicle("odin")
    s = VehicleState.from_fields(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="tau"):
        step(p, s, np.zeros((3, 6)), 0.1)
    with pytest.raises(ValueError, match="non-finite"):
        step(p, s, np.full((2, 6), np.nan), 0.1)
    with pytest.raises(ValueError, match="dt"):
        step(p, s, np.zeros((2, 6)), -0.1)
    with pytest.raises(ValueError, match="VehicleState"):
        VehicleState(np.zeros((2, 12)))
    with pytest.raises(ValueError, match="non-finite"):
        VehicleState.from_fields([[np.nan, 0, 0]])
