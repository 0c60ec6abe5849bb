"""UVMSWorld (the one UVMS loop) and the UVMS VecEnv: batch == single, bit for bit; auto-reset; conformance."""

from __future__ import annotations

import numpy as np
import pytest

from shoal.envs.tasks.scenarios import get_scenario
from shoal.envs.uvms_env import UVMSSubRegionEnv
from shoal.envs.uvms_vec_env import UVMSVecEnv
from shoal.envs.uvms_world import UVMSWorld

FAST = {"env_dt": 0.005}


@pytest.mark.parametrize("scenario", ["uvms-sim1", "uvms-robust", "uvms-robust/semi-implicit-euler"])
def test_env_b_of_a_batch_is_bit_identical_to_a_single_world(scenario):
    name, _, integrator = scenario.partition("/")
    scenario = get_scenario(name, integrator=integrator or "rk4")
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
    # an explicit reset without a new seed continues each generator, as reset(seed=None) does
    # (and as SB3's DummyVecEnv passes it), instead of drawing fresh entropy
    obs = venv.reset()
    assert np.array_equal(obs, np.stack([e.reset()[0] for e in envs]))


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
    with pytest.raises(ValueError, match="measurement_offset: expected shape"):
        w.step(measurement_offset=np.zeros((2, 5)))
    with pytest.raises(ValueError, match="measurement_offset: contains non-finite"):
        w.step(measurement_offset=np.full(w.state.shape, np.nan))
    for bad, match in (([1.0] * 8, "shape"), ([np.nan] * 9, "positive"), ([0.0] * 9, "positive")):
        with pytest.raises(ValueError, match=match):
            w.set_force_limits(bad)
    np.testing.assert_array_equal(w.force_limit, np.inf)  # nothing changed by the refused calls


def test_no_limits_and_a_zero_offset_leave_the_loop_bit_identical():
    def run(**kw):
        w = UVMSWorld("uvms-robust", 2)
        w.reset()
        if kw.pop("limits", False):
            w.set_force_limits([1e9] * 9)
        for _ in range(2):
            w.step(np.ones((2, 9)), substeps=20, **kw)
        return w.state.copy(), w.last_tau.copy()

    base = run()
    for kw in ({"measurement_offset": np.zeros((2, 19))}, {"limits": True}):
        got = run(**kw)
        assert np.array_equal(got[0], base[0]) and np.array_equal(got[1], base[1]), kw


def test_force_limits_clip_the_applied_force_per_env_and_the_offset_moves_the_law():
    w = UVMSWorld("uvms-robust", 2)
    w.reset()
    w.set_force_limits([2.0] * 6 + [np.inf] * 3, mask=[True, False])
    w.step(np.full((2, 9), 50.0), substeps=1)
    np.testing.assert_array_equal(w.last_tau[0, :6], 2.0)
    assert np.all(w.last_tau[1, :6] > 40.0) and np.all(w.last_tau[0, 6:] > 40.0)  # env 1 and the joints: free
    a, b = UVMSWorld("uvms-robust", 1), UVMSWorld("uvms-robust", 1)
    a.reset()
    b.reset()
    offset = np.zeros((1, 19))
    offset[0, 0] = 1.0  # 1 m of position error in north: outside the vehicle's sub-regions
    a.step(substeps=1)
    b.step(substeps=1, measurement_offset=offset)
    assert np.array_equal(a.step_start[1], b.step_start[1])  # the same true state ...
    assert a.step_start[2][0, 0] - b.step_start[2][0, 0] > 0.1  # ... and the law pushes back against the error


@pytest.mark.parametrize("key, value", [("robust_delta", -1.0), ("robust_delta", 0.0), ("phi0_scale", -1.0),
                                        ("phi0_scale", float("nan"))])  # fmt: skip
def test_robust_smoothing_and_the_initial_estimates_are_validated(key, value):
    from shoal.controllers.uvms import UVMSSubRegionController

    with pytest.raises(ValueError, match=key):
        UVMSSubRegionController.from_scenario(get_scenario("uvms-robust"), **{key: value})
