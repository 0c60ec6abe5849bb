"""The hand-set PD residual on the UVMS (``uvms-robust-pd``): the force it adds, what it does under
the printed scenario's current, batches equal single episodes, and bad gains fail before any work."""

from __future__ import annotations

import numpy as np
import pytest

from shoal.baselines import uvms_rollout as UR
from shoal.baselines.uvms_feedback import UVMS_FEEDBACK, UVMSOffsetFeedback
from shoal.envs.tasks.scenarios import uvms_scenario


def test_the_residual_is_body_frame_pd_on_the_measured_offset() -> None:
    agent = UVMSOffsetFeedback(kp=200.0, kd=100.0, force_limit=40.0)
    agent.start(uvms_scenario("uvms-robust-disturbed", duration=1.0), [11, 12])
    obs = agent._obs.copy()
    obs[:, 0:3] = [[0.01, -0.02, 0.03], [0.5, 0.0, 0.0]]
    obs[:, 6:9] = [[0.1, 0.0, -0.1], [0.0, 0.0, 0.0]]
    a = agent.act(obs)
    assert a.shape == (2, agent.core.n_dof)
    np.testing.assert_allclose(a[0, :3] * 40.0, [-200 * 0.01 - 100 * 0.1, 200 * 0.02, -200 * 0.03 + 100 * 0.1])
    assert a[1, 0] == pytest.approx(-2.5)  # beyond the force limit: clipped to -1 by the driver
    assert np.all(a[:, 3:] == 0.0)  # rotations and joints get nothing
    assert np.all(agent.core.residual_scale[3:] == 0.0) and np.all(agent.core.residual_scale[:3] == 40.0)


def test_the_integral_term_acts_on_the_observed_offset_integral() -> None:
    agent = UVMSOffsetFeedback(kp=200.0, kd=100.0, ki=50.0, integral_time=10.0, force_limit=40.0)
    agent.start(uvms_scenario("uvms-robust-disturbed", duration=1.0), [11])
    assert agent.core.obs_size == 23 + 3 and agent.core.offset_integral_time == 10.0
    obs = np.zeros((1, agent.core.obs_size), dtype=np.float32)
    obs[0, 23:26] = [0.1, 0.0, -0.2]  # I_o (m s) follows the 23 entries of 3 links
    np.testing.assert_allclose(agent.act(obs)[0, :3] * 40.0, [-5.0, 0.0, 10.0], rtol=1e-6)
    for _ in range(3):  # the core integrates the offset: the integral entries move with the episode
        agent.advance(agent.core.world)
    assert np.any(agent._obs[0, 23:26] != 0.0)
    pd = UVMSOffsetFeedback(kp=200.0, kd=100.0)
    pd.start(uvms_scenario("uvms-robust-disturbed", duration=1.0), [11])
    assert pd.core.obs_size == 23  # no integral asked for: none observed


def test_pd_holds_the_vehicle_where_the_printed_law_leaves() -> None:
    sc = uvms_scenario("uvms-robust", duration=15.0)  # the paper's 0.3 m/s current
    printed, _ = UR.evaluate_episode(sc, "uvms-robust", 0, 0)
    pd, _ = UR.evaluate_episode(sc, "uvms-robust-pd", 0, 0)
    assert printed["vehicle_fraction_inside"] < 0.3 and printed["vehicle_exits"] == 1  # leaves after about 3 s
    assert pd["vehicle_fraction_inside"] == 1.0 and pd["vehicle_exits"] == 0
    assert pd["ee_fraction_inside"] >= 0.99 and pd["energy_vehicle"] < 1.1 * printed["energy_vehicle"]


def test_the_baseline_corrects_the_printed_robust_law_on_any_scenario() -> None:
    UR.evaluate_episode(uvms_scenario("uvms-sim1", duration=0.1), "uvms-robust-pd", 0, 0)  # an adaptive-law scenario
    ctrl = UR._agent("uvms-robust-pd").core.world.controller
    assert (ctrl.law, ctrl.regressor) == ("robust", "blockdiag")


def test_batched_pd_episodes_equal_single_ones() -> None:
    sc = uvms_scenario("uvms-robust-disturbed", duration=0.5)
    batch = UR.evaluate_episodes(sc, "uvms-robust-pd", [0, 1], [31, 32])
    for (entry, rec), seed in zip(batch, [31, 32], strict=True):
        one, rec1 = UR.evaluate_episode(sc, "uvms-robust-pd", 0, seed)
        for k, v in rec1.items():
            if isinstance(v, np.ndarray):
                assert np.array_equal(rec[k], v), k
        assert entry["vehicle_final_distance"] == one["vehicle_final_distance"]
    assert batch[0][1]["t"].shape == batch[1][1]["t"].shape


@pytest.mark.parametrize(("kwargs", "match"), [
    ({"kp": 0.0, "kd": 1.0}, "kp: must be finite and > 0"),
    ({"kp": float("nan"), "kd": 1.0}, "kp: must be finite"),
    ({"kp": 1.0, "kd": -1.0}, "kd: must be finite and >= 0"),
    ({"kp": 1.0, "kd": 1.0, "force_limit": float("inf")}, "force_limit: must be finite"),
    ({"kp": 1.0, "kd": 1.0, "ki": -2.0}, "ki: must be finite and >= 0"),
    ({"kp": 1.0, "kd": 1.0, "ki": 1.0, "integral_time": 0.0}, "integral_time: must be finite and > 0"),
])  # fmt: skip
def test_bad_gains_are_refused(kwargs, match) -> None:
    with pytest.raises(ValueError, match=match):
        UVMSOffsetFeedback(**kwargs)


def test_the_baseline_is_a_listed_policy_and_refuses_a_perturbed_plant() -> None:
    assert {"uvms-robust-pd", "uvms-robust-pid"} <= set(UVMS_FEEDBACK)
    assert UR.resolve_policy("robust-pd") == "uvms-robust-pd"
    assert any("uvms-robust-pd" in line for line in UR.listing())
    with pytest.raises(ValueError, match="model_mismatch"):
        UR.evaluate_episode(uvms_scenario("uvms-robust", duration=0.1, model_mismatch=0.1), "uvms-robust-pd", 0, 5)
    with pytest.raises(TypeError):
        UVMSOffsetFeedback(kp=1.0, kd=1.0, gain=3.0)
