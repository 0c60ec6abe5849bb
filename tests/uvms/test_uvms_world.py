"""UVMSWorld (the one UVMS loop) and the UVMS VecEnv: batch == single, bit for bit; auto-reset; conformance."""

from __future__ import annotations

import numpy as np
import pytest

from shoal.envs.uvms_env import UVMSSubRegionEnv
from shoal.envs.uvms_vec_env import UVMSVecEnv
from shoal.envs.uvms_world import UVMSWorld

FAST = {"env_dt": 0.005}


@pytest.mark.parametrize("scenario", ["uvms-sim1", "uvms-robust"])
def test_env_b_of_a_batch_is_bit_identical_to_a_single_world(scenario):
    batch = UVMSWorld(scenario, 3)
    rng = np.random.default_rng(0)
    x0 = batch.scenario.initial_state((3,))
    x0[:, :3] += 0.02 * rng.normal(size=(3, 3))
    batch.reset(x0)
    extra = 5.0 * rng.normal(size=(3, batch.n_dof))
    singles = [UVMSWorld(scenario, 1) for _ in range(3)]
    for b, w in enumerate(singles):
        w.reset(x0[b : b + 1])
    for _ in range(2):
        batch.step(extra, substeps=20)
        for b, w in enumerate(singles):
            w.step(extra[b : b + 1], substeps=20)
    for b, w in enumerate(singles):
        assert np.array_equal(batch.state[b], w.state[0]), b
        assert np.array_equal(batch.controller.phi_hat[b], w.controller.phi_hat[0]), b


def test_vec_env_slot_b_matches_a_single_env_seeded_s_plus_b():
    kw = {"duration": 0.05, "init_noise": 0.01, "scenario_options": FAST}
    venv = UVMSVecEnv(3, "uvms-sim1", **kw)
    venv.seed(10)
    obs = venv.reset()
    envs = [UVMSSubRegionEnv("uvms-sim1", **kw) for _ in range(3)]
    singles = [e.reset(seed=10 + b)[0] for b, e in enumerate(envs)]
    assert np.array_equal(obs, np.stack(singles))
    rng = np.random.default_rng(1)
    for k in range(12):  # 10 steps per episode: crosses an automatic reset
        act = rng.uniform(-1, 1, (3, 9)).astype(np.float32)
        obs, rew, done, infos = venv.step(act)
        for b, e in enumerate(envs):
            o, r, term, trunc, _ = e.step(act[b])
            if term or trunc:
                assert done[b] and infos[b]["TimeLimit.truncated"] == trunc
                assert np.array_equal(infos[b]["terminal_observation"], o)
                o, _ = e.reset()
            assert np.array_equal(obs[b], o), (k, b)
            assert rew[b] == np.float32(r)
    assert k == 11


def test_vec_env_checks_and_rejects_bad_actions():
    from stable_baselines3.common.vec_env import VecCheckNan

    venv = VecCheckNan(UVMSVecEnv(2, "uvms-sim1", duration=0.05, scenario_options=FAST), raise_exception=True)
    venv.reset()
    venv.step(np.zeros((2, 9), dtype=np.float32))
    with pytest.raises(ValueError):
        venv.venv.step(np.zeros((3, 9)))
    with pytest.raises(ValueError, match="NaN or inf"):
        venv.venv.step(np.full((2, 9), np.inf))


def test_world_validates_inputs():
    w = UVMSWorld("uvms-sim1", 2)
    with pytest.raises(ValueError, match="shape"):
        w.reset(np.zeros((3, 19)))
    w.reset()
    with pytest.raises(ValueError, match="tau_extra"):
        w.step(np.zeros((2, 8)))
    with pytest.raises(ValueError, match="n_envs"):
        UVMSWorld("uvms-sim1", 0)
