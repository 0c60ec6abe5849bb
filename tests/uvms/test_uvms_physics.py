"""UVMS plant: parameters, kinematics, coupled dynamics, regressor (shoal.envs.physics.uvms)."""

from __future__ import annotations

import numpy as np
import pytest

from shoal.envs.physics import uvms as U
from shoal.envs.physics.rotations import quat_derivative, quat_normalize, quat_to_rot

Q0 = np.array([np.pi / 2.75, -np.pi / 1.75, np.pi / 18])


@pytest.fixture(scope="module")
def params() -> U.UVMSParams:
    return U.UVMSParams()


def random_states(params: U.UVMSParams, rng: np.random.Generator, batch: int = 4) -> np.ndarray:
    n = params.n_links
    x = U.make_state(
        rng.normal(size=(batch, 3)),
        rng.uniform(-2.0, 2.0, size=(batch, n)),
        quat_normalize(rng.normal(size=(batch, 4))),
        rng.normal(size=(batch, 6)),
        rng.normal(size=(batch, n)),
    )
    return x


def test_printed_initial_configuration_puts_end_effector_at_circle_centre(params):
    p = U.end_effector_position(params, Q0)
    np.testing.assert_allclose(p, [0.692, 0.0, -0.052], atol=1e-3)
    assert U.manipulability(params, Q0) == pytest.approx(0.0546, abs=5e-4)


def test_mass_matrix_symmetric_positive_definite(params):
    rng = np.random.default_rng(1)
    q = rng.uniform(-np.pi, np.pi, size=(20, params.n_links))
    m = U.mass_matrix(params, q)
    np.testing.assert_allclose(m, np.swapaxes(m, -1, -2), atol=1e-12)
    assert np.all(np.linalg.eigvalsh(m) > 0)


def test_lhs_acceleration_part_is_mass_matrix(params):
    rng = np.random.default_rng(2)
    x = random_states(params, rng)
    v = rng.normal(size=(4, params.n_dof))
    a = rng.normal(size=(4, params.n_dof))
    diff = U.lhs(params, x, v, a) - U.lhs(params, x, v, 0 * a)
    expected = np.einsum("bij,bj->bi", U.mass_matrix(params, x[:, 13:16]), a)
    np.testing.assert_allclose(diff, expected, rtol=1e-10, atol=1e-10)


@pytest.mark.parametrize("structure", ["full", "paper"])
def test_regressor_equals_model(params, structure):
    rng = np.random.default_rng(3)
    x = random_states(params, rng, 6)
    v = rng.normal(size=(6, params.n_dof))
    a = rng.normal(size=(6, params.n_dof))
    y = U.regressor(params, x, v, a, structure)
    assert y.shape == (6, params.n_dof, U.theta_size(params, structure))
    theta = U.theta_from_params(params, structure)
    ref = U.lhs(params, x, v, a)
    assert np.max(np.abs(y @ theta - ref)) <= 1e-10 * np.max(np.abs(ref))
    # linear in an arbitrary parameter vector as well
    th = rng.normal(size=theta.shape)
    ref2 = U.lhs(params, x, v, a, theta=th, structure=structure)
    assert np.max(np.abs(y @ th - ref2)) <= 1e-10 * np.max(np.abs(ref2))


def test_regressor_with_current_equals_model(params):
    rng = np.random.default_rng(4)
    x = random_states(params, rng, 3)
    v = rng.normal(size=(3, params.n_dof))
    a = rng.normal(size=(3, params.n_dof))
    cur = (np.array([0.3, -0.1, 0.05]), np.array([0.01, 0.0, 0.02]))
    y = U.regressor(params, x, v, a, "full", current=cur)
    ref = U.lhs(params, x, v, a, current=cur)
    assert np.max(np.abs(y @ U.theta_from_params(params) - ref)) <= 1e-10 * np.max(np.abs(ref))


def _kinematic_derivative(params, x):
    n = params.n_links
    e, nu = x[..., 3:7], x[..., 7:13]
    return np.concatenate(
        (
            (quat_to_rot(e) @ nu[..., :3, None])[..., 0],
            quat_derivative(e, nu[..., 3:]),
            0 * nu,
            x[..., 13 + n :],
            0 * x[..., 13 + n :],
        ),
        axis=-1,
    )


def test_mdot_minus_2c_skew_along_trajectory(params):
    rng = np.random.default_rng(5)
    x = random_states(params, rng, 1)[0]
    n = params.n_links
    h = 1e-6
    for _ in range(5):
        q, qd = x[13 : 13 + n], x[13 + n :]
        m_dot = (U.mass_matrix(params, q + h * qd) - U.mass_matrix(params, q - h * qd)) / (2 * h)
        s = m_dot - 2.0 * U.coriolis_matrix(params, x)
        assert np.max(np.abs(s + s.T)) < 1e-6 * max(1.0, np.max(np.abs(m_dot)))
        for _ in range(20):
            x = U.rk4_step(params, x, np.zeros(params.n_dof), 0.005)


def test_energy_conserved_without_drag_restoring_torque():
    veh = U.ellipsoid_vehicle(cb_above_cg=0.0, damping_linear=np.zeros(6), damping_quadratic=np.zeros(6))
    base = U.UVMSParams()
    prm = U.UVMSParams(
        vehicle=veh,
        link_mass=base.rho * base.link_volume,  # W = B for the links, CG = CB at their centres
        link_damping_linear=(0.0,) * 6,
        link_damping_quadratic=(0.0,) * 6,
    )
    rng = np.random.default_rng(6)
    x = U.make_state(
        [0, 0, 0],
        [0.5, -1.0, 0.7],
        quat_normalize(rng.normal(size=4)),
        rng.normal(scale=0.3, size=6),
        rng.normal(scale=1.0, size=3),
    )
    e0 = U.kinetic_energy(prm, x)
    energies = []
    for _ in range(500):
        x = U.rk4_step(prm, x, np.zeros(prm.n_dof), 0.002)
        energies.append(U.kinetic_energy(prm, x))
    drift = np.max(np.abs(np.array(energies) - e0)) / e0
    assert drift < 1e-6
    # with damping on, energy decays
    x2 = U.make_state([0, 0, 0], [0.5, -1.0, 0.7], velocity=np.full(6, 0.2), q_dot=[1.0, -1.0, 0.5])
    p_damped = U.UVMSParams(vehicle=veh, link_mass=prm.link_mass)
    k0 = U.kinetic_energy(p_damped, x2)
    for _ in range(100):
        x2 = U.rk4_step(p_damped, x2, np.zeros(9), 0.002)
    assert U.kinetic_energy(p_damped, x2) < k0


def test_arm_jacobian_matches_finite_differences(params):
    rng = np.random.default_rng(7)
    h = 1e-6
    for q in rng.uniform(-2.5, 2.5, size=(5, params.n_links)):
        jac = U.arm_jacobian(params, q)
        fd = np.stack(
            [
                (U.end_effector_position(params, q + h * ek) - U.end_effector_position(params, q - h * ek)) / (2 * h)
                for ek in np.eye(params.n_links)
            ],
            axis=-1,
        )
        np.testing.assert_allclose(jac, fd[[0, 2]], atol=1e-8)
        assert np.allclose(fd[1], 0.0)
        qd = rng.normal(size=params.n_links)
        jd_fd = (U.arm_jacobian(params, q + h * qd) - U.arm_jacobian(params, q - h * qd)) / (2 * h)
        np.testing.assert_allclose(U.arm_jacobian_dot(params, q, qd), jd_fd, atol=1e-7)
        pose = U.arm_jacobian(params, q, task="pose")
        assert pose.shape == (3, params.n_links)
        np.testing.assert_allclose(pose[2], 1.0)


def test_body_jacobians_match_finite_differences(params):
    rng = np.random.default_rng(8)
    x = random_states(params, rng, 1)[0]
    n = params.n_links
    h = 1e-6
    xd = _kinematic_derivative(params, x)
    jac, jdot = U.body_jacobians(params, x[13 : 13 + n], x[13 + n :])
    zeta = U.generalized_velocity(params, x)
    vel = jac @ zeta  # (nb, 6)

    def link_pose(xx):
        kin = U.arm_kinematics(params, xx[13 : 13 + n])
        rv = quat_to_rot(xx[3:7])
        return xx[:3] + kin.centres @ rv.T, rv @ kin.rotations  # (n, 3), (n, 3, 3)

    (pp, wp), (pm, wm) = link_pose(x + h * xd), link_pose(x - h * xd)
    p_dot, w_dot = (pp - pm) / (2 * h), (wp - wm) / (2 * h)
    _, w = link_pose(x)
    for i in range(n):
        np.testing.assert_allclose(w[i] @ vel[1 + i, :3], p_dot[i], atol=1e-7)
        s = w[i].T @ w_dot[i]
        np.testing.assert_allclose([s[2, 1], s[0, 2], s[1, 0]], vel[1 + i, 3:], atol=1e-7)
    qd = x[13 + n :]
    q = x[13 : 13 + n]
    jfd = (U.body_jacobians(params, q + h * qd)[0] - U.body_jacobians(params, q - h * qd)[0]) / (2 * h)
    np.testing.assert_allclose(jdot, jfd, atol=1e-7)


def test_pseudo_inverse_and_null_space(params):
    rng = np.random.default_rng(9)
    q = rng.uniform(-2, 2, size=(6, params.n_links))
    jac = U.arm_jacobian(params, q)
    jp = U.pseudo_inverse(jac)
    nsp = U.null_space_projector(jac)
    np.testing.assert_allclose(jac @ jp, np.broadcast_to(np.eye(2), (6, 2, 2)), atol=1e-10)
    np.testing.assert_allclose(jac @ nsp, 0.0, atol=1e-10)
    np.testing.assert_allclose(nsp @ nsp, nsp, atol=1e-10)
    np.testing.assert_allclose(nsp, np.swapaxes(nsp, -1, -2), atol=1e-12)


@pytest.mark.parametrize("sqrt", [False, True])
def test_manipulability_gradient_matches_finite_differences(params, sqrt):
    rng = np.random.default_rng(10)
    h = 1e-6
    for q in rng.uniform(-2.5, 2.5, size=(5, params.n_links)):
        g = U.manipulability_gradient(params, q, sqrt=sqrt)
        fd = np.array(
            [
                (U.manipulability(params, q + h * ek, sqrt) - U.manipulability(params, q - h * ek, sqrt)) / (2 * h)
                for ek in np.eye(params.n_links)
            ]
        )
        np.testing.assert_allclose(g, fd, rtol=1e-6, atol=1e-9)


def test_joint_limit_criterion_gradient_hessian():
    rng = np.random.default_rng(11)
    c = np.array([0.25, 0.5, 0.25])
    h = 1e-6
    mid = U.joint_limit_criterion(np.zeros(3), -2.1, 2.1, c)
    assert mid == pytest.approx(np.sum(1 / c))
    assert U.joint_limit_criterion(np.array([2.09, 0, 0]), -2.1, 2.1, c) > 10 * mid
    for q in rng.uniform(-2.0, 2.0, size=(5, 3)):
        g = U.joint_limit_gradient(q, -2.1, 2.1, c)
        hjl = U.joint_limit_criterion
        fd = np.array([(hjl(q + h * ek, -2.1, 2.1, c) - hjl(q - h * ek, -2.1, 2.1, c)) / (2 * h) for ek in np.eye(3)])
        np.testing.assert_allclose(g, fd, rtol=1e-6, atol=1e-8)
        hd = (U.joint_limit_gradient(q + h, -2.1, 2.1, c) - U.joint_limit_gradient(q - h, -2.1, 2.1, c)) / (2 * h)
        np.testing.assert_allclose(U.joint_limit_hessian(q, -2.1, 2.1, c), hd, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize(
    ("kwargs", "field"),
    [
        ({"link_mass": -1.0}, "link_mass"),
        ({"link_length": 0.0}, "link_length"),
        ({"link_radius": float("nan")}, "link_radius"),
        ({"n_links": 0}, "n_links"),
        ({"link_added_mass_fraction": (0.5, 0.5)}, "link_added_mass_fraction"),
        ({"link_damping_linear": (-1.0, 0, 0, 0, 0, 0)}, "link_damping_linear"),
        ({"link_damping_quadratic": (1.0,) * 5}, "link_damping_quadratic"),
        ({"rho": -1000.0}, "rho"),
        ({"vehicle": "odin"}, "vehicle"),
        ({"base_position": (0.0, 0.0)}, "base_position"),
    ],
)
def test_bad_parameters_raise_naming_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        U.UVMSParams(**kwargs)


def test_state_shape_checked(params):
    with pytest.raises(ValueError, match="state"):
        U.lhs(params, np.zeros(10))


def test_batched_and_single_agree(params):
    rng = np.random.default_rng(12)
    x = random_states(params, rng, 3)
    tau = rng.normal(size=(3, params.n_dof))
    batched = U.rk4_step(params, x, tau, 0.001)
    single = np.stack([U.rk4_step(params, x[i], tau[i], 0.001) for i in range(3)])
    np.testing.assert_allclose(batched, single, rtol=1e-12, atol=1e-12)
    x2 = np.stack([x, x])  # (2, 3, N)
    np.testing.assert_allclose(U.lhs(params, x2)[1], U.lhs(params, x), atol=1e-12)


def test_rk4_step_takes_one_time_per_environment_and_refuses_a_current_given_as_t(params):
    from shoal.envs.physics.current import ConstantCurrent, SinusoidalCurrent

    rng = np.random.default_rng(13)
    x = random_states(params, rng, 3)
    tau = rng.normal(size=(3, params.n_dof))
    t, current = np.array([0.0, 1.0, 2.5]), SinusoidalCurrent()
    batched = U.rk4_step(params, x, tau, 0.001, t, current)
    single = np.stack([U.rk4_step(params, x[i], tau[i], 0.001, t[i], current) for i in range(3)])
    np.testing.assert_array_equal(batched, single)
    assert not np.array_equal(batched, U.rk4_step(params, x, tau, 0.001, 0.0, current))  # t is used
    with pytest.raises(TypeError, match="current="):  # the multi-AUV order: silently no current before
        U.rk4_step(params, x, tau, 0.001, ConstantCurrent((0.1, 0.0, 0.0)))
    with pytest.raises(ValueError, match="t: must be finite"):
        U.rk4_step(params, x, tau, 0.001, np.nan, current)
    with pytest.raises(TypeError, match="current"):
        U.rk4_step(params, x, tau, 0.001, 0.0, (0.1, 0.0, 0.0))


def test_blockdiag_regressor_is_the_two_blocks_of_the_model_regressor(params):
    """One-call ``blockdiag(Y_v, Y_m)`` == the blocks of the full and the "vehicle still" regressors."""
    rng = np.random.default_rng(11)
    x = random_states(params, rng, 3)
    v = rng.normal(size=(3, params.n_dof))
    a = rng.normal(size=(3, params.n_dof))
    kb = 20
    y_full = U.regressor(params, x, v, a, "paper")
    vm, am = v.copy(), a.copy()
    vm[:, :6] = 0.0
    am[:, :6] = 0.0
    y_still = U.regressor(params, x, vm, am, "paper", still=True)
    ref = np.zeros_like(y_full)
    ref[:, :6, :kb] = y_full[:, :6, :kb]
    ref[:, 6:, kb:] = y_still[:, 6:, kb:]
    y = U.regressor_blockdiag(params, x, v, a, "paper")
    assert np.max(np.abs(y - ref)) <= 1e-12 * np.max(np.abs(ref))
    # with a measured current only the vehicle block changes, to the model's vehicle block with current
    cur = (np.array([0.3, -0.1, 0.05]), np.array([0.01, 0.0, 0.02]))
    yc = U.regressor_blockdiag(params, x, v, a, "paper", current=cur)
    y_cur = U.regressor(params, x, v, a, "paper", current=cur)
    np.testing.assert_allclose(yc[:, :6, :kb], y_cur[:, :6, :kb], rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(yc[:, 6:], y[:, 6:])


def test_model_follows_the_state(params):
    """The compiled model reads the state it is given each call (in-place edits and other parameters included)."""
    rng = np.random.default_rng(12)
    x = random_states(params, rng, 1)[0]
    tau = rng.normal(size=params.n_dof)
    first = U.state_derivative(params, x, tau)
    x[13] += 0.3  # same array object, new joint angle
    second = U.state_derivative(params, x, tau)
    fresh = U.state_derivative(params, x.copy(), tau)
    assert not np.allclose(first, second)
    np.testing.assert_array_equal(second, fresh)
    other = U.UVMSParams(link_mass=4.0)
    assert not np.allclose(U.state_derivative(other, x, tau), fresh)


def test_state_view_names_the_layout_and_writes_through(params):
    x = U.make_state([1.0, 2.0, 3.0], [0.1, 0.2, 0.3], velocity=[1, 2, 3, 4, 5, 6], q_dot=[7, 8, 9])
    s = U.UVMSState.of(params, x)
    assert np.array_equal(s.position, [1, 2, 3]) and np.array_equal(s.quaternion, [1, 0, 0, 0])
    assert np.array_equal(s.linear_velocity, [1, 2, 3]) and np.array_equal(s.angular_velocity, [4, 5, 6])
    assert np.array_equal(s.q, [0.1, 0.2, 0.3]) and np.array_equal(s.zeta, [1, 2, 3, 4, 5, 6, 7, 8, 9])
    s.q += 1.0
    s.position = [0.0, 0.0, 0.0]
    assert np.allclose(x[13:16], [1.1, 1.2, 1.3]) and np.array_equal(x[:3], [0, 0, 0])  # views into x
    batch = U.UVMSState.of(params, np.stack([x, x]))
    assert batch.batch_shape == (2,) and batch.q.shape == (2, 3) and batch.finite().all()
    with pytest.raises(ValueError, match="last axis 19"):
        U.UVMSState.of(params, np.zeros(18))
