"""The UVMS plant's ``integrator`` option: the semi-implicit Euler step as defined, close to RK4, batched.

``UVMSScenario.integrator = "semi-implicit-euler"`` replaces the four model evaluations of an RK4
period by one (a cheaper plant for training). These tests pin its definition against the public
model derivative and bound its distance from the RK4 reference over 10 s of the paper's runs
(environment ``b`` of a batch equals a lone world: ``test_uvms_world.py``, for both integrators).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from shoal.envs.physics.uvms_plant import state_derivative
from shoal.envs.physics.uvms_state import UVMSState
from shoal.envs.tasks.scenarios import get_scenario
from shoal.envs.uvms_sim import simulate_uvms
from shoal.envs.uvms_vec_env import UVMSVecEnv
from shoal.envs.uvms_world import UVMSWorld

EULER = "semi-implicit-euler"


def _moving_start(world: UVMSWorld, seed: int) -> np.ndarray:
    """A start with every velocity non-zero and the attitude turned, so old and new velocities differ."""
    rng = np.random.default_rng(seed)
    x = world.scenario.initial_state((world.n_envs,))
    view = UVMSState.of(world.plant, x)
    view.velocity = 0.2 * rng.normal(size=view.velocity.shape)
    view.q_dot = 0.3 * rng.normal(size=view.q_dot.shape)
    quat = np.array([1.0, 0.1, -0.2, 0.15])
    view.quaternion = np.broadcast_to(quat / np.linalg.norm(quat), view.quaternion.shape)
    world.reset(x)
    return x.copy()


def test_a_period_advances_the_velocities_first_then_the_pose_with_them():
    world = UVMSWorld(get_scenario("uvms-sim1", integrator=EULER), 1, controller=None)
    x = _moving_start(world, 0)
    tau = np.linspace(-20.0, 20.0, world.n_dof)[None]
    world.step(tau, substeps=1)
    dt, p = world.dt, world.plant
    rates = state_derivative(p, x, tau)
    moved = x.copy()
    UVMSState.of(p, moved).velocity = UVMSState.of(p, x).velocity + dt * UVMSState.of(p, rates).velocity
    UVMSState.of(p, moved).q_dot = UVMSState.of(p, x).q_dot + dt * UVMSState.of(p, rates).q_dot
    pose_rates = UVMSState.of(p, state_derivative(p, moved, tau))  # pose rates with the new velocities
    expect = UVMSState.of(p, moved.copy())
    expect.position = UVMSState.of(p, x).position + dt * pose_rates.position
    quat = UVMSState.of(p, x).quaternion + dt * pose_rates.quaternion
    expect.quaternion = quat / np.linalg.norm(quat)
    expect.q = UVMSState.of(p, x).q + dt * pose_rates.q
    np.testing.assert_allclose(world.state, expect.data, rtol=1e-13, atol=1e-15)
    explicit = UVMSState.of(p, x).position + dt * UVMSState.of(p, rates).position  # old velocities: not this
    assert np.abs(world.view.position - explicit).max() > 1e-9


@pytest.mark.parametrize("name, tol", [("uvms-sim1", 1e-4), ("uvms-robust", 1e-3)])
def test_the_euler_plant_stays_within_tol_of_rk4_over_10_s(name, tol):
    ref = simulate_uvms(name, duration=10.0)
    cheap = simulate_uvms(name, duration=10.0, integrator=EULER)
    for key in ("vehicle_position", "ee_position"):
        gap = np.abs(np.asarray(cheap[key]) - np.asarray(ref[key])).max()
        assert 0.0 < gap < tol, (key, gap)


def test_the_option_is_validated_recorded_and_reaches_the_vec_env():
    assert get_scenario("uvms-robust").integrator == "rk4"
    assert get_scenario("uvms-sim1", integrator=EULER).to_dict()["integrator"] == EULER
    for bad in ("euler", "RK4", 4, None):
        with pytest.raises(ValueError, match="integrator"):
            get_scenario("uvms-robust-disturbed", integrator=bad)
    with pytest.raises(ValueError, match=r"UVMSScenario\.integrator"):
        replace(get_scenario("uvms-sim1"), integrator="rk5")
    env = UVMSVecEnv(2, "uvms-robust-disturbed", action_mode="residual", scenario_options={"integrator": EULER})
    assert env.core.world.scenario.integrator == EULER
    env.close()


def test_the_bench_compares_the_integrators_round_by_round():
    from shoal.baselines.bench import bench_uvms_integrators

    lines = bench_uvms_integrators(2, 0.01, b=2)
    assert len(lines) == 4
    assert all("env-steps/s" in line for line in lines)
    assert [("rk4 " in line, EULER in line) for line in lines] == [(True, False), (False, True)] * 2
    assert all(line.endswith("x1.00 of rk4") for line in lines[::2])
