"""The physics, tasks and controllers are pure numpy; the Gymnasium ids still register."""

from __future__ import annotations

import subprocess
import sys

import pytest

HEAVY = ("gymnasium", "pettingzoo", "torch", "ray", "stable_baselines3")


def _run(code: str) -> str:
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr
    return out.stdout


def test_physics_tasks_and_controllers_load_no_rl_library():
    code = f"""
import sys
import shoal.envs.physics, shoal.envs.tasks, shoal.controllers
from shoal.envs.tasks.scenarios import get_scenario
from shoal.controllers import make_controller
make_controller("adaptive", get_scenario("ismail2012"))
heavy = {HEAVY!r}
print("LOADED", sorted(m for m in sys.modules if m.split(".")[0] in heavy))
"""
    assert "LOADED []" in _run(code)


@pytest.mark.parametrize("gym_first", [False, True])
def test_gym_make_works_after_import_shoal_envs(gym_first):
    first, second = "import gymnasium as gym", "import shoal.envs"
    imports = f"{first}\n{second}" if gym_first else f"{second}\n{first}"
    code = f"""
{imports}
env = gym.make("shoal/RegionTracking-v0", duration=1.0)
obs, info = env.reset(seed=0)
env.step(env.action_space.sample())
print("IDS", sorted(i for i in gym.registry if i.startswith("shoal/")))
print("TABLE", sorted(shoal.envs.ENV_IDS))
"""
    out = _run(code)
    assert "shoal/UnionBoundary-v0" in out and "shoal/UVMSSubRegion-v0" in out
    assert "TABLE ['shoal/RegionTracking-v0'" in out


#: Every module of ``shoal.envs`` that imports gymnasium or the registration (in a fresh process the first
#: gymnasium import runs the registration hook, which imports :mod:`shoal.envs.registration`).
FIRST_IMPORTS = ["registration", "gym_envs", "gym_vector_env", "uvms_env", "uvms_vector_env", "vector_base",
                 "vec_env", "uvms_vec_env", "union_boundary_v0", "training_envs"]  # fmt: skip


@pytest.mark.parametrize("module", FIRST_IMPORTS)
def test_any_env_module_can_be_the_first_import_of_a_process(module):
    # `from shoal.envs.registration import ...` first used to fail: importing gymnasium at its top ran the
    # hook, which imported the half-initialised module again (ImportError, "partially initialized module")
    code = f"""
import importlib
importlib.import_module("shoal.envs.{module}")
import gymnasium as gym
from shoal.envs.registration import make_vector_env
venv = make_vector_env("shoal/RegionTracking-v0", 2, duration=0.5)
venv.reset(seed=0)
print("IDS", len([i for i in gym.registry if i.startswith("shoal/")]))
"""
    assert "IDS 6" in _run(code)
