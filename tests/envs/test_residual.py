"""Residual mode: action zero reproduces the analytic controller's closed loop exactly."""

from __future__ import annotations

import numpy as np
import pytest

from shoal.controllers import make_controller
from shoal.envs import union_boundary_v0
from shoal.envs.tasks.scenarios import get_scenario
from shoal.envs.vec_env import UnionBoundaryVecEnv
from shoal.envs.world import MultiAUVWorld

STEPS = 120


def plain_loop(name, scenario, seeds, steps=STEPS):
    """The reference closed loop: world + controller, no RL env."""
    world = MultiAUVWorld(scenario, len(seeds))
    world.reset(seeds)
    ctrl = make_controller(name, scenario, world.plant)
    ctrl.reset(world.batch_shape, nominal=list(world.nominal) if name != "oracle" else None)
    states, forces = [world.state.data.copy()], []
    for _ in range(steps):
        tau = ctrl(world.measure(), world.reference(), world.time)
        forces.append(tau)
        world.step(tau)
        states.append(world.state.data.copy())
    return np.stack(states), np.stack(forces)


@pytest.mark.parametrize("name", ["adaptive", "pd", "oracle"])
@pytest.mark.parametrize("scenario", ["ismail2012", "ismail2012-disturbed"])
def test_zero_action_reproduces_controller(name, scenario):
    sc = get_scenario(scenario)
    ref_states, ref_forces = plain_loop(name, sc, [3])
    env = union_boundary_v0.parallel_env(scenario=scenario, residual=True, residual_controller=name)
    env.reset(seed=3)
    core = env.core
    zero = {a: np.zeros(6, np.float32) for a in env.possible_agents}
    assert np.array_equal(env.world.state.data, ref_states[0])
    for k in range(STEPS):
        assert np.array_equal(core.controller_force, ref_forces[k])
        env.step(zero)
        assert np.array_equal(env.world.state.data, ref_states[k + 1]), k


def test_zero_action_vec_env_reproduces_controller():
    sc = get_scenario("ismail2012-disturbed")
    ref_states, _ = plain_loop("adaptive", sc, [5, 6, 7], steps=40)
    venv = UnionBoundaryVecEnv(3, scenario=sc, residual=True, info_level="minimal")
    venv.seed(5)
    venv.reset()
    for k in range(40):
        venv.step(np.zeros((12, 6), np.float32))
        assert np.array_equal(venv.core.world.state.data, ref_states[k + 1]), k


def test_residual_action_adds_scaled_force():
    # Without saturation the applied force is tau_c + scale * a * tau_max.
    env = union_boundary_v0.parallel_env(residual=True, residual_scale=0.25)
    env.reset(seed=0)
    tau_c = env.core.controller_force.copy()
    a = np.array([0.5, -0.2, 0.1, 0.0, 0.3, -1.0], np.float32)
    captured = {}
    step = env.world.step

    def spy(tau):
        captured["tau"] = np.array(tau)
        return step(tau)

    env.world.step = spy
    env.step({ag: a for ag in env.possible_agents})
    want = tau_c + 0.25 * a.astype(float) * env.core.tau_max
    np.testing.assert_allclose(captured["tau"], want, rtol=0, atol=1e-12)


def test_residual_controller_reset_with_episode():
    env = union_boundary_v0.parallel_env(scenario="ismail2012-mismatch", residual=True)
    env.reset(seed=1)
    theta0 = env.core.controller.theta_hat.copy()
    for _ in range(20):
        env.step({a: np.zeros(6, np.float32) for a in env.agents})
    assert not np.array_equal(env.core.controller.theta_hat, theta0)  # adaptation ran
    env.reset(seed=1)
    assert np.array_equal(env.core.controller.theta_hat, theta0)
