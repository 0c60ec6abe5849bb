"""Actions and reset options that are not what the spaces say, on every front end of both systems.

A complex action used to pass: ``np.asarray(a, dtype=float)`` drops the imaginary part with
only a ``ComplexWarning``. Strings, ``None`` and object arrays must fail with a ``ValueError``
naming the action, before any work: the env steps on afterwards exactly as one that never saw
the bad action. ``reset(options=...)`` takes a dict (any keys, as PettingZoo's own API test
passes ``{"options": 1}``) or ``None``; anything else is a ``TypeError``.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import shoal.envs
from shoal.envs import registration, union_boundary_v0
from shoal.envs.frontend import check_reset_options, real_array
from shoal.envs.uvms_vec_env import UVMSVecEnv
from shoal.envs.vec_env import UnionBoundaryVecEnv

ALL_IDS = [*shoal.envs.ENV_IDS, *registration.UVMS_ENV_IDS]
SHORT = {
    **{i: {"duration": 1.0} for i in shoal.envs.ENV_IDS},
    **{i: {"duration": 0.5} for i in registration.UVMS_ENV_IDS},
}


def bad_actions(shape: tuple[int, ...]) -> dict[str, object]:
    """Inputs of the right shape (where they have one) that are not real numbers."""
    return {
        "complex": np.full(shape, 0.1 + 0.5j),
        "complex-zero-imaginary": np.zeros(shape, dtype=complex),
        "string": np.full(shape, "0.1"),
        "object-None": np.full(shape, None, dtype=object),
        "None": None,
    }


def test_real_array_accepts_numbers_and_rejects_the_rest():
    for ok in ([1, 2], np.arange(3, dtype=np.int8), np.zeros(2, np.float32), [True, False], 0.5):
        out = real_array(ok, "x")
        assert out.dtype == np.float64
        assert np.array_equal(out, np.asarray(ok, dtype=float))
    for name, bad in bad_actions((2,)).items():
        with pytest.raises(ValueError, match=r"^x: ") as info:
            real_array(bad, "x")
        if name.startswith("complex"):
            assert "complex" in str(info.value)
    with pytest.raises(ValueError, match="x: "):
        real_array([[1.0], [2.0, 3.0]], "x")  # ragged


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_gym_rejects_non_real_actions_before_any_work(env_id):
    env = gym.make(env_id, **SHORT[env_id]).unwrapped
    twin = gym.make(env_id, **SHORT[env_id]).unwrapped
    env.reset(seed=5)
    twin.reset(seed=5)
    shape = env.action_space.shape
    for name, bad in bad_actions(shape).items():
        with pytest.raises(ValueError, match="action") as info:
            env.step(bad)
        if name.startswith("complex"):
            assert "complex" in str(info.value)
    act = np.full(shape, 0.2, dtype=np.float32)
    obs, reward, *_ = env.step(act)
    obs_twin, reward_twin, *_ = twin.step(act)
    assert np.array_equal(obs, obs_twin) and reward == reward_twin
    env.close()
    twin.close()


@pytest.mark.parametrize("env_id", ["shoal/UnionBoundary-v0", "shoal/RegionTracking-v0"])
def test_gym_non_finite_action_is_named_by_its_flat_index(env_id):
    env = gym.make(env_id, duration=1.0).unwrapped
    env.reset(seed=0)
    act = np.zeros(env.action_space.shape, dtype=np.float32)
    act[[1, 4]] = [np.nan, -np.inf]
    with pytest.raises(ValueError, match=r"^action: non-finite values at indices \[1, 4\]$"):
        env.step(act)
    env.close()


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_gym_reset_options(env_id):
    env = gym.make(env_id, **SHORT[env_id]).unwrapped
    obs_none, _ = env.reset(seed=3)
    obs_any, _ = env.reset(seed=3, options={"options": 1})  # what PettingZoo's API test passes
    obs_empty, _ = env.reset(seed=3, options={})  # what Gymnasium's checker and SB3 pass
    assert np.array_equal(obs_none, obs_any) and np.array_equal(obs_none, obs_empty)
    for bad in (5, "seed=3", [("a", 1)]):
        with pytest.raises(TypeError, match="options must be a dict or None"):
            env.reset(seed=3, options=bad)
    env.close()


def test_parallel_env_rejects_non_real_actions_and_bad_options():
    env = union_boundary_v0.parallel_env(duration=1.0)
    twin = union_boundary_v0.parallel_env(duration=1.0)
    env.reset(seed=2)
    twin.reset(seed=2)
    good = {a: np.full(6, 0.1, dtype=np.float32) for a in env.agents}
    for name, bad in bad_actions((6,)).items():
        with pytest.raises(ValueError, match="action for agent auv_1") as info:
            env.step({**good, "auv_1": bad})
        if name.startswith("complex"):
            assert "complex" in str(info.value)
    obs, rewards, *_ = env.step(good)
    obs_twin, rewards_twin, *_ = twin.step(good)
    assert all(np.array_equal(obs[a], obs_twin[a]) for a in obs) and rewards == rewards_twin
    with pytest.raises(TypeError, match="options must be a dict or None"):
        env.reset(seed=2, options=1)


def test_vec_envs_reject_complex_actions():
    auv = UnionBoundaryVecEnv(2, duration=1.0)
    auv.reset()
    with pytest.raises(ValueError, match="actions: expected real numbers, got complex"):
        auv.step(np.zeros((auv.num_envs, 6), dtype=complex))
    auv.close()
    uvms = UVMSVecEnv(2, "uvms-sim1", duration=0.5)
    uvms.reset()
    with pytest.raises(ValueError, match="action: expected real numbers, got complex"):
        uvms.step(np.zeros((2, uvms.core.n_dof), dtype=complex))
    uvms.close()


def test_check_reset_options_names_the_env():
    check_reset_options(None, "E")
    check_reset_options({"anything": 1}, "E")
    with pytest.raises(TypeError, match=r"^E\.reset: options must be a dict or None, got int$"):
        check_reset_options(3, "E")


@pytest.mark.parametrize("bad", ["0.3", [0.3], True, float("nan"), -0.1])
def test_residual_scale_must_be_a_real_number(bad):
    with pytest.raises(ValueError, match="residual_scale: must be finite and >= 0"):
        gym.make("shoal/UnionBoundaryResidual-v0", residual_scale=bad)


def test_uvms_scenario_options_must_be_a_dict():
    with pytest.raises(TypeError, match="scenario_options: expected a dict, got 5"):
        gym.make("shoal/UVMSSubRegion-v0", scenario_options=5)


def test_worlds_reject_complex_inputs_and_fractional_substeps():
    from shoal.envs.physics.validation import finite_array
    from shoal.envs.tasks.scenarios import get_scenario
    from shoal.envs.uvms_world import UVMSWorld
    from shoal.envs.world import MultiAUVWorld

    world = MultiAUVWorld(get_scenario("ismail2012"), n_envs=2)
    world.reset([0, 1])
    before = world.state.data.copy()
    with pytest.raises(ValueError, match="tau: expected real numbers, got complex numbers: an array of shape"):
        world.step(np.zeros((2, 4, 6), dtype=complex))
    assert np.array_equal(world.state.data, before) and np.all(world.time == 0)
    uvms = UVMSWorld("uvms-sim1", 2)
    uvms.reset()
    x0 = uvms.state.copy()
    with pytest.raises(ValueError, match="tau_extra: expected real numbers, got complex"):
        uvms.step(np.zeros((2, uvms.n_dof), dtype=complex))
    with pytest.raises(ValueError, match="measurement_offset: expected real numbers, got complex"):
        uvms.step(measurement_offset=np.zeros(uvms.state.shape, dtype=complex))
    for bad in (1.5, True, "2", [1], 2.0):
        with pytest.raises(ValueError, match="substeps must be an integer >= 1"):
            uvms.step(substeps=bad)
    assert np.array_equal(uvms.state, x0) and np.all(uvms.steps == 0)
    uvms.step(substeps=np.int64(2))
    assert np.all(uvms.steps == 2)
    with pytest.raises(ValueError, match=r"X\.y: expected real numbers, got complex"):
        finite_array("X", "y", [1 + 1j], (None,))


@pytest.mark.parametrize("render_mode", [None, "rgb_array"])
def test_vec_envs_follow_sb3s_attribute_and_image_contract(render_mode):
    auv = UnionBoundaryVecEnv(2, duration=1.0, render_mode=render_mode)
    uvms = UVMSVecEnv(2, "uvms-sim1", duration=0.5, render_mode=render_mode)
    for venv, name in ((auv, "UnionBoundaryVecEnv"), (uvms, "UVMSVecEnv")):
        venv.reset()
        images = venv.get_images()
        assert len(images) == venv.num_envs  # one entry per slot, as SB3's DummyVecEnv
        assert all(im is None for im in images[1:])
        if render_mode == "rgb_array":
            assert images[0].ndim == 3 and images[0].dtype == np.uint8
        else:
            assert images[0] is None
        with pytest.raises(AttributeError, match=rf"^{name}: no attribute 'nope'$"):
            venv.get_attr("nope")
        with pytest.raises(AttributeError, match=rf"^{name}\.env_method: "):
            venv.env_method("nope")
        venv.close()


@pytest.mark.parametrize("env_id", ALL_IDS)
def test_step_before_reset_says_so_on_every_front_end(env_id):
    env = gym.make(env_id, disable_env_checker=True, **SHORT[env_id]).unwrapped
    with pytest.raises(RuntimeError, match=r"before reset\(\)"):
        env.step(np.zeros(env.action_space.shape, dtype=np.float32))


def test_vec_and_parallel_step_before_reset_say_so():
    par = union_boundary_v0.parallel_env(duration=1.0)
    with pytest.raises(RuntimeError, match=r"before reset\(\)"):
        par.step({a: np.zeros(par.action_space(a).shape, dtype=np.float32) for a in par.possible_agents})
    for vec in (UnionBoundaryVecEnv(2, duration=1.0), UVMSVecEnv(2, "uvms-sim1", duration=0.5)):
        with pytest.raises(RuntimeError, match=r"before reset\(\)"):
            vec.step(np.zeros((vec.num_envs, *vec.action_space.shape), dtype=np.float32))
