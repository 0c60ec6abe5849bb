"""Constructor options, seeds and indices of every front end: a clear error naming the option, never a
silent coercion (``bool("False")`` is true), and the SB3 index contract."""

from __future__ import annotations

import gc
import weakref

import gymnasium as gym
import numpy as np
import pytest

import shoal.envs
from shoal.envs import union_boundary_v0
from shoal.envs.gym_vector_env import RegionTrackingVectorEnv
from shoal.envs.uvms_vec_env import UVMSVecEnv
from shoal.envs.vec_env import UnionBoundaryVecEnv

shoal.envs.register_envs()


@pytest.mark.parametrize("name", ["residual", "team_reward", "terminate_on_collision"])
def test_boolean_options_parse_strings_instead_of_taking_their_truth(name):
    core = union_boundary_v0.parallel_env(**{name: "False"}).core
    on = union_boundary_v0.parallel_env(**{name: "true"}).core
    value = {"residual": lambda c: c.residual, "team_reward": lambda c: c.rewards.team,
             "terminate_on_collision": lambda c: c.terminate_on_collision}[name]  # fmt: skip
    assert value(core) is False and value(on) is True
    with pytest.raises(ValueError, match=name):
        union_boundary_v0.parallel_env(**{name: "maybe"})


def test_a_string_false_residual_keeps_the_plain_observation():
    plain = gym.make("shoal/UnionBoundary-v0").observation_space.shape
    assert gym.make("shoal/UnionBoundary-v0", residual="False").observation_space.shape == plain
    assert gym.make("shoal/UnionBoundary-v0", residual=True).observation_space.shape != plain


@pytest.mark.parametrize(
    "kwargs, name",
    [({"gamma": "a"}, "gamma"), ({"p0": None}, "p0"), ({"effort_weight": np.nan}, "effort_weight"),
     ({"max_offset": 0}, "max_offset"), ({"max_cycles": True}, "max_cycles"), ({"max_cycles": 2.5}, "max_cycles"),
     ({"n_neighbours": True}, "n_neighbours"), ({"n_neighbours": "2"}, "n_neighbours")],
)  # fmt: skip
def test_auv_options_name_what_is_wrong(kwargs, name):
    with pytest.raises(ValueError, match=name):
        union_boundary_v0.parallel_env(**kwargs)


@pytest.mark.parametrize(
    "kwargs, name",
    [({"duration": True}, "duration"), ({"action_cost": "x"}, "action_cost"), ({"init_noise": -1.0}, "init_noise"),
     ({"max_vehicle_distance": 0}, "max_vehicle_distance"), ({"reward_scale": np.inf}, "reward_scale")],
)  # fmt: skip
def test_uvms_options_name_what_is_wrong(kwargs, name):
    with pytest.raises(ValueError, match=f"UVMSSubRegionEnv.{name}"):
        gym.make("shoal/UVMSSubRegion-v0", **kwargs)


@pytest.mark.parametrize("make", [lambda n: UnionBoundaryVecEnv(n), lambda n: UVMSVecEnv(n)], ids=["auv", "uvms"])
def test_sb3_vec_envs_check_counts_seeds_and_indices(make):
    for bad in (2.0, True, 0, "2"):
        with pytest.raises(ValueError, match="n_envs"):
            make(bad)
    venv = make(1)
    for bad in (-1, 1.5, "3"):
        with pytest.raises(ValueError, match="seed"):
            venv.seed(bad)
    n = venv.num_envs
    assert venv.get_attr("render_mode", n - 1) == [None] and venv.get_attr("render_mode", -1) == [None]
    with pytest.raises(IndexError, match="out of range"):
        venv.get_attr("render_mode", n)  # as DummyVecEnv raises
    with pytest.raises(IndexError):
        venv.env_is_wrapped(gym.Wrapper, [0, n + 5])


def test_union_boundary_vec_env_attributes_address_every_slot_of_the_shared_core():
    venv = UnionBoundaryVecEnv(2)
    venv.reset()
    with pytest.raises(IndexError):
        venv.env_method("state", 0, indices=[venv.num_envs])
    with pytest.raises(ValueError, match="share one core"):
        venv.set_attr("max_cycles", 5, indices=[1])
    out = venv.env_method("state", 0)  # all slots: one call, its result for each
    assert len(out) == venv.num_envs and all(np.array_equal(o, venv.core.state(0)) for o in out)
    venv.set_attr("max_cycles", 5)
    assert venv.core.max_cycles == 5


def test_region_tracking_vehicle_is_an_index_and_the_model_has_its_own_name():
    with pytest.raises(ValueError, match="vehicle_model"):
        gym.make("shoal/RegionTracking-v0", vehicle="remus100")
    for bad in (3.0, True, -1, 4):
        with pytest.raises(ValueError, match="vehicle"):
            gym.make("shoal/RegionTracking-v0", vehicle=bad)
    assert gym.make("shoal/RegionTracking-v0", vehicle_model="remus100").unwrapped.core.scenario.vehicle == "remus100"
    assert RegionTrackingVectorEnv(2, vehicle_model="remus100").core.scenario.vehicle == "remus100"
    assert gym.make("shoal/RegionTracking-v0").unwrapped.core.scenario.vehicle != "remus100"


def test_parallel_env_state_needs_a_reset_and_its_spaces_do_not_keep_it_alive():
    env = union_boundary_v0.parallel_env()
    with pytest.raises(RuntimeError, match="reset"):
        env.state()
    assert env.observation_space("auv_0") is env.observation_space("auv_0")
    assert env.action_space("auv_1") is env.action_space("auv_1")
    ref = weakref.ref(env)
    del env
    gc.collect()
    assert ref() is None
