"""The restructured UVMS code reproduces the runs recorded before issue 11 (``data/uvms_reference.npz``) to 1e-9.

The reference was written by ``data/make_reference.py`` on the code before the split of
``physics/uvms.py``; every later change of structure or speed must keep these numbers.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from shoal.baselines import uvms_rollout
from shoal.envs.tasks.scenarios import get_scenario, list_scenarios
from shoal.envs.uvms_env import UVMSSubRegionEnv
from shoal.envs.uvms_sim import simulate_uvms

DATA = np.load(Path(__file__).with_name("data") / "uvms_reference.npz")
KEYS = ("vehicle_position", "quaternion", "q", "tau", "manipulability", "e0")
ENV_ACTIONS = np.array([[0.3, -0.2, 0.1, 0.0, 0.5, -0.4, 0.2, -0.1, 0.3]] * 2 + [[-0.5] * 9] * 2)


def _close(prefix: str, rec: dict) -> None:
    for k in KEYS:
        ref = DATA[f"{prefix}__{k}"]
        assert rec[k].shape == ref.shape, k
        np.testing.assert_allclose(rec[k], ref, rtol=0, atol=1e-9 * max(1.0, float(np.max(np.abs(ref)))), err_msg=k)


#: Scenarios added after the reference was written, and the recorded run they must equal: the
#: disturbed scenario without its per-episode draws (applied by the env and the evaluation, not by
#: ``simulate_uvms``) is ``uvms-robust``.
RECORDED_AS = {"uvms-robust-disturbed": "uvms-robust"}


def _cases():
    for name in list_scenarios("uvms"):
        for pol in uvms_rollout.UVMS_POLICIES:
            yield pytest.param(name, pol, id=f"{name}-{pol}")


@pytest.mark.parametrize(("name", "policy"), list(_cases()))
def test_short_runs_match_reference(name: str, policy: str) -> None:
    sc = get_scenario(name)
    over = dict(uvms_rollout.UVMS_POLICIES[policy][0])
    if over.get("current") == "measured":
        over["current"] = sc.current
    _close(f"{RECORDED_AS.get(name, name)}__{policy}", simulate_uvms(sc, duration=0.25, controller_overrides=over))


def test_sim1_10s_matches_reference() -> None:
    sc = get_scenario("uvms-sim1")
    _close("sim1_10s", simulate_uvms(sc, duration=10.0))


def env_record() -> tuple[np.ndarray, np.ndarray]:
    """Observations and rewards of 4 ``UVMSSubRegionEnv`` steps with :data:`ENV_ACTIONS` (also used by
    ``data/make_reference.py`` to write the reference)."""
    env = UVMSSubRegionEnv("uvms-sim1")
    obs, _ = env.reset(seed=0)
    obs_list, rewards = [obs], []
    for a in ENV_ACTIONS:
        obs, r, *_ = env.step(a.astype(np.float32))
        obs_list.append(obs)
        rewards.append(r)
    return np.asarray(obs_list), np.asarray(rewards)


def test_env_steps_match_reference() -> None:
    obs, rewards = env_record()
    np.testing.assert_allclose(obs, DATA["env__obs"], rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(rewards, DATA["env__reward"], rtol=1e-9, atol=1e-9)
