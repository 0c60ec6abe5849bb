"""The law's navigation estimate (``law_estimate_time``): its recursion, its spread, and that the
env core and the evaluation's rollout hand the law the same error."""

from __future__ import annotations

import json
import math
from dataclasses import replace

import numpy as np
import pytest

from shoal.baselines.uvms_rollout import evaluate_episode, resolve
from shoal.envs.tasks.scenarios import get_scenario
from shoal.envs.tasks.uvms_randomization import LawEstimateError
from shoal.envs.tasks.uvms_scenarios import make_uvms_scenario
from shoal.envs.uvms_core import UVMSCore

SPEC = make_uvms_scenario("uvms-robust-disturbed").disturbance


def test_zero_time_constant_hands_the_law_the_raw_measurement_error():
    est = LawEstimateError(0.0, 0.05, 2)
    z = np.random.default_rng(0).normal(size=(2, 19))
    np.testing.assert_array_equal(est(z), z)
    np.testing.assert_array_equal(est(2 * z), 2 * z)


def test_recursion_and_restart_at_the_stationary_spread():
    est = LawEstimateError(0.5, 0.05, 3)
    a = math.exp(-0.1)
    c = math.sqrt((1 - a) / (1 + a))
    rng = np.random.default_rng(1)
    z0, z1, z2 = (rng.normal(size=(3, 19)) for _ in range(3))
    np.testing.assert_allclose(est(z0), c * z0, rtol=1e-15)
    np.testing.assert_allclose(est(z1), a * c * z0 + (1 - a) * z1, rtol=1e-12, atol=1e-15)
    before = est.error.copy()
    est.restart(np.array([False, True, False]))
    e2 = est(z2)
    np.testing.assert_allclose(e2[1], c * z2[1], rtol=1e-15)  # the restarted one starts afresh
    np.testing.assert_allclose(e2[[0, 2]], a * before[[0, 2]] + (1 - a) * z2[[0, 2]], rtol=1e-12, atol=1e-15)


def test_spread_is_the_stated_fraction_of_the_measurements():
    est = LawEstimateError(0.5, 0.05, 1)
    z = np.random.default_rng(2).normal(size=(40_000, 1, 4))
    e = np.array([est(zk)[0] for zk in z])
    a = math.exp(-0.1)
    np.testing.assert_allclose(e.std(axis=0), math.sqrt((1 - a) / (1 + a)), rtol=0.05)  # 0.22 of the raw


@pytest.mark.parametrize("value", [-0.1, float("nan"), float("inf")])
def test_bad_time_constants_are_refused(value):
    with pytest.raises(ValueError, match="law_estimate_time"):
        get_scenario("uvms-robust-disturbed", law_estimate_time=value)
    with pytest.raises(ValueError, match="time_constant"):
        LawEstimateError(value, 0.05, 1)


def test_no_estimate_unless_the_law_sees_the_noise():
    assert SPEC.law_estimator(0.05, 4, 3) is None  # default: the law measures the true state
    assert replace(SPEC, law_sensor_noise=True, sensor_noise=0.0).law_estimator(0.05, 4, 3) is None
    est = replace(SPEC, law_sensor_noise=True).law_estimator(0.05, 4, 3)
    assert isinstance(est, LawEstimateError) and est.columns is None  # every measurement reaches it


@pytest.mark.parametrize(
    "fields, columns",
    [
        (("position",), range(0, 3)),
        (("attitude", "q"), [3, 4, 5, 6, 13, 14, 15]),
        (("linear_velocity",), range(7, 10)),
        (("angular_velocity", "q_dot"), [10, 11, 12, 16, 17, 18]),
    ],
)
def test_law_noise_fields_keep_only_those_measurement_errors(fields, columns):
    sc = get_scenario("uvms-robust-disturbed", law_sensor_noise="true", law_noise_fields=json.dumps(list(fields)))
    est = sc.disturbance.law_estimator(sc.env_dt, 2, sc.params.n_links)
    z = np.random.default_rng(3).normal(size=(2, 19))
    e = est(z)
    kept = np.zeros(19, dtype=bool)
    kept[list(columns)] = True
    np.testing.assert_array_equal(e[:, kept], z[:, kept])
    assert np.all(e[:, ~kept] == 0.0)


@pytest.mark.parametrize("value", ['["speed"]', "[]", '["q", "q"]', '"position"', "3"])
def test_bad_law_noise_fields_are_refused(value):
    with pytest.raises(ValueError, match="law_noise_fields"):
        get_scenario("uvms-robust-disturbed", law_noise_fields=value)


def test_the_core_hands_the_law_the_low_passed_measurement_error(monkeypatch):
    opts = {"disturbance": replace(SPEC, law_sensor_noise=True, law_estimate_time=0.5)}
    core = UVMSCore("uvms-robust-disturbed", 2, duration=0.3, scenario_options=opts)
    core.reset_all([np.random.default_rng(s) for s in (5, 6)])
    seen, raw = [], []
    step = core.world.step

    def spy(extra, measurement_offset=None):
        raw.append(core._measured - core.world.state)  # the measurement error the observation was made with
        seen.append(np.array(measurement_offset))
        return step(extra, measurement_offset=measurement_offset)

    monkeypatch.setattr(core.world, "step", spy)
    for _ in range(4):
        core.step(np.zeros((2, 9)))
    ref = LawEstimateError(0.5, core.scenario.env_dt, 2)  # all fields: no column mask
    for z, offset in zip(raw, seen, strict=True):
        np.testing.assert_array_equal(offset, ref(z))
    assert np.max(np.abs(seen[-1])) < np.max(np.abs(raw[-1]))  # averaged: smaller than a raw error


def test_the_evaluation_rollout_reproduces_the_core_with_an_estimate():
    # a trained policy's own core must see exactly the rollout's world (checked every step, else RuntimeError)
    base = {"duration": 0.5, "law_sensor_noise": True}
    (sc,), _ = resolve("uvms-robust-disturbed", "uvms-residual-ppo", {**base, "law_estimate_time": 0.5})
    (raw_sc,), _ = resolve("uvms-robust-disturbed", "uvms-residual-ppo", base)
    _, rec = evaluate_episode(sc, "uvms-residual-ppo", 0, 11, record=True)
    _, rec_raw = evaluate_episode(raw_sc, "uvms-residual-ppo", 0, 11, record=True)
    assert np.all(np.isfinite(rec["tau"]))
    assert not np.array_equal(rec["tau"], rec_raw["tau"])  # the estimate is not the raw measurement
