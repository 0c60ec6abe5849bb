"""An unknown keyword is a ``TypeError`` everywhere (and still a ``ValueError``), with
Python's own ``unexpected keyword argument 'NAME'`` phrase that clients probe for."""

from __future__ import annotations

import gymnasium as gym
import pytest

import shoal.envs  # noqa: F401  (registers the ids)
from shoal.controllers import AdaptiveBoundaryController, make_controller
from shoal.envs import union_boundary_v0
from shoal.envs.physics import get_vehicle
from shoal.envs.physics.validation import UnknownKeywordError
from shoal.envs.registration import ENV_IDS, UVMS_ENV_IDS, make_vector_env
from shoal.envs.tasks.scenarios import Scenario, get_scenario
from shoal.envs.uvms_env import UVMSSubRegionEnv
from shoal.envs.uvms_vec_env import UVMSVecEnv
from shoal.envs.uvms_vector_env import UVMSVectorEnv
from shoal.envs.vec_env import UnionBoundaryVecEnv

PHRASE = "unexpected keyword argument 'frameskip'"


def test_unknown_keyword_error_is_both_type_and_value_error():
    assert issubclass(UnknownKeywordError, TypeError) and issubclass(UnknownKeywordError, ValueError)


@pytest.mark.parametrize(
    "call",
    [
        lambda: get_scenario("ismail2012", frameskip=4),
        lambda: get_scenario("ismail2012").with_overrides(frameskip=4),
        lambda: Scenario.from_dict({**get_scenario("ismail2012").to_dict(), "frameskip": 4}),
        lambda: union_boundary_v0.parallel_env(frameskip=4),
        lambda: union_boundary_v0.env(frameskip=4),
        lambda: UnionBoundaryVecEnv(n_envs=2, frameskip=4),
        lambda: UVMSSubRegionEnv(frameskip=4),
        lambda: UVMSVecEnv(1, frameskip=4),
        lambda: UVMSVectorEnv(1, frameskip=4),
        lambda: make_vector_env("shoal/UVMSSubRegion-v0", 1, frameskip=4),
    ],
    ids=["get_scenario", "with_overrides", "from_dict", "parallel_env", "aec_env", "vec_env", "uvms_env",
         "uvms_vec_env", "uvms_vector_env", "make_vector_env"],
)
def test_scenario_and_env_keywords(call):
    with pytest.raises(TypeError, match=PHRASE) as exc:
        call()
    assert isinstance(exc.value, ValueError)  # old callers catching ValueError keep working


@pytest.mark.parametrize("env_id", [*ENV_IDS, *UVMS_ENV_IDS])
def test_gym_make_rejects_unknown_keyword_as_torchrl_expects(env_id):
    """TorchRL's ``GymEnv`` calls ``gym.make(id, frameskip=...)`` and falls back to its own
    frame skipping only on a ``TypeError`` whose message has this phrase."""
    try:
        gym.make(env_id, frameskip=1)
    except TypeError as err:
        assert PHRASE in str(err), str(err)
    else:
        pytest.fail("gym.make accepted frameskip")
    env = gym.make(env_id)  # the fallback
    env.close()


def test_controller_keywords():
    sc = get_scenario("ismail2012")
    with pytest.raises(TypeError, match="unexpected keyword argument"):
        AdaptiveBoundaryController.from_scenario(sc, get_vehicle("odin"), gain_of_everything=1.0)
    with pytest.raises(TypeError, match="unexpected keyword argument"):
        make_controller("adaptive", sc, frameskip=4)


def test_uvms_eval_override():
    with pytest.raises(TypeError, match="unexpected keyword argument 'warp'"):
        get_scenario("uvms-sim1", warp=1)
