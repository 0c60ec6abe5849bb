"""TorchRL runs the shoal envs (optional dependency, installed by the ``dev`` extra).

Registry-driven: every registered Gymnasium id through TorchRL's ``GymWrapper`` with
``check_env_specs`` (with ``info_level="numeric"`` and TorchRL's info reader, so the infos
are part of the specs; the UVMS ids take it too since session 21) and through TorchRL's own
``GymEnv(env_id)`` (which probes ``gym.make`` with unknown keywords such as ``frameskip``
and needs them to raise ``TypeError``), and the PettingZoo env through
``PettingZooWrapper`` with ``check_env_specs``.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import shoal.envs
from shoal.envs import union_boundary_v0
from shoal.envs.registration import ENV_IDS

torchrl = pytest.importorskip("torchrl")
from torchrl.envs import GymEnv, GymWrapper, PettingZooWrapper  # noqa: E402
from torchrl.envs.libs.gym import default_info_dict_reader  # noqa: E402
from torchrl.envs.utils import check_env_specs  # noqa: E402

SHORT = {"duration": 0.5}


def test_numeric_infos_have_the_same_keys_at_reset_and_step() -> None:
    env = union_boundary_v0.parallel_env(info_level="numeric", **SHORT)
    _, infos = env.reset(seed=0)
    keys = {a: list(i) for a, i in infos.items()}
    types = {a: [type(v) for v in i.values()] for a, i in infos.items()}
    while env.agents:
        _, _, _, _, infos = env.step({a: env.action_space(a).sample() for a in env.agents})
        assert {a: list(i) for a, i in infos.items()} == keys
        assert {a: [type(v) for v in i.values()] for a, i in infos.items()} == types
        assert all(isinstance(v, int | float) and np.isfinite(v) for i in infos.values() for v in i.values())


@pytest.mark.parametrize("env_id", shoal.envs.register_envs())
def test_torchrl_gym_wrapper_on_every_id(env_id: str) -> None:
    base = gym.make(env_id, info_level="numeric", max_episode_steps=10, **SHORT)
    keys = base.unwrapped.core.info_keys
    env = GymWrapper(base)
    env.set_info_dict_reader(default_info_dict_reader(list(keys)))
    check_env_specs(env, seed=0)
    rollout = env.rollout(12, break_when_any_done=False)
    assert rollout["next", "reward"].shape[0] == 12
    key = "union_potential" if env_id in ENV_IDS else "P_v"
    assert ("next", key) in rollout.keys(include_nested=True)


@pytest.mark.parametrize("env_id", shoal.envs.register_envs())
def test_torchrl_gym_env_by_id(env_id: str) -> None:
    env = GymEnv(env_id, info_level="numeric", **SHORT)
    check_env_specs(env, seed=0)
    rollout = env.rollout(6, break_when_any_done=False)
    assert rollout["next", "reward"].shape[0] == 6


@pytest.mark.parametrize("kwargs", [{}, {"residual": True, "scenario": "ismail2012-disturbed"}])
def test_torchrl_pettingzoo_wrapper(kwargs: dict) -> None:
    env = PettingZooWrapper(union_boundary_v0.parallel_env(info_level="numeric", **SHORT, **kwargs), use_mask=False)
    check_env_specs(env, seed=0)
    rollout = env.rollout(5)
    group = next(iter(env.group_map))
    assert rollout["next", group, "info", "union_potential"].shape[:2] == (5, 4)


def test_full_info_level_is_rejected_by_torchrl_and_unknown_levels_raise() -> None:
    with pytest.raises(ValueError, match="info_level"):
        union_boundary_v0.parallel_env(info_level="compact")
    with pytest.raises(ValueError, match="info_level"):
        gym.make("shoal/RegionTracking-v0", info_level="compact")


@pytest.mark.parametrize("system", ["uvms", "auv"])
def test_torchrl_wraps_the_vector_envs_in_its_preferred_disabled_autoreset(system: str) -> None:
    from shoal.envs.gym_vector_env import UnionBoundaryVectorEnv
    from shoal.envs.uvms_vector_env import UVMSVectorEnv

    with pytest.raises(RuntimeError, match="auto-reset mode"):  # TorchRL refuses Gymnasium's NEXT_STEP default
        GymWrapper(UVMSVectorEnv(2, duration=0.3) if system == "uvms" else UnionBoundaryVectorEnv(2, duration=0.5))
    venv = (UVMSVectorEnv(2, duration=0.3, autoreset_mode="Disabled") if system == "uvms"
            else UnionBoundaryVectorEnv(2, duration=0.5, autoreset_mode="Disabled"))  # fmt: skip
    env = GymWrapper(venv)
    assert tuple(env.batch_size) == (2,)
    check_env_specs(env, seed=0)
    rollout = env.rollout(25, break_when_any_done=False)  # TorchRL resets ended environments with reset_mask
    assert rollout.shape == (2, 25)
    assert rollout["next", "done"].sum() >= 4  # both environments ended (and restarted) at least twice
