"""The UVMS envs' info levels (``shoal.envs.uvms_infos``): ``"numeric"`` has the same float32 keys at
reset and at every step and its reward terms add up to the reward; ``"minimal"`` keeps only the
autoreset keys; the levels change nothing but the infos."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import shoal.envs  # noqa: F401  (registers the ids)
from shoal.envs.registration import UVMS_ENV_IDS, make_vector_env
from shoal.envs.uvms_infos import REWARD_TERMS, UVMS_NUMERIC_KEYS
from shoal.envs.uvms_vec_env import UVMSVecEnv

SHORT = {"duration": 0.3}


@pytest.mark.parametrize("env_id", UVMS_ENV_IDS)
def test_numeric_infos_have_fixed_float32_keys_that_add_up(env_id: str) -> None:
    full = gym.make(env_id, **SHORT)
    numeric = gym.make(env_id, info_level="numeric", **SHORT)
    assert numeric.unwrapped.core.info_keys == UVMS_NUMERIC_KEYS
    obs_f, _ = full.reset(seed=4)
    obs_n, info = numeric.reset(seed=4)
    assert np.array_equal(obs_f, obs_n) and tuple(info) == UVMS_NUMERIC_KEYS
    rng = np.random.default_rng(0)
    done = False
    while not done:
        action = rng.uniform(-1, 1, full.action_space.shape).astype(np.float32)
        obs_f, r_f, term, trunc, info_f = full.step(action)
        obs_n, r_n, _, _, info = numeric.step(action)
        done = term or trunc
        assert np.array_equal(obs_f, obs_n) and r_f == r_n  # the level changes the infos only
        assert tuple(info) == UVMS_NUMERIC_KEYS
        assert all(type(v) is np.float32 and np.isfinite(v) for v in info.values())
        assert sum(float(info[f"reward_{k}"]) for k in REWARD_TERMS) == pytest.approx(r_n, rel=1e-5, abs=1e-5)
        assert info["P_v"] == np.float32(info_f["P_v"]) and info["t"] == np.float32(info_f["t"])


def test_vec_envs_take_every_level() -> None:
    for level in ("full", "numeric", "minimal"):
        venv = UVMSVecEnv(2, "uvms-sim1", info_level=level, **SHORT)
        venv.seed(0)
        venv.reset()
        *_, infos = venv.step(np.zeros((2, venv.core.n_dof), dtype=np.float32))
        expected = {"full": "reward_terms", "numeric": "reward_region", "minimal": None}[level]
        assert all((expected in i) if expected else not i for i in infos)
        venv.close()
        vector = make_vector_env("shoal/UVMSSubRegionResidual-v0", 2, info_level=level, **SHORT)
        _, info = vector.reset(seed=0)
        if level == "numeric":
            assert set(UVMS_NUMERIC_KEYS) <= set(info)
        vector.close()
    with pytest.raises(ValueError, match="info_level: expected one of"):
        UVMSVecEnv(1, info_level="compact")
    with pytest.raises(ValueError, match="info_level: expected one of"):
        gym.make("shoal/UVMSSubRegion-v0", info_level="minimal")  # as the AUV Gymnasium ids: full or numeric
