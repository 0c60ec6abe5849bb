"""Metrics on synthetic episode records with known answers."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from shoal.baselines.metrics import (
    METRICS,
    PSI_SCALE,
    episode_metrics,
    intervals,
    mean_ci,
    settle_times,
    summarise,
)

DT = 0.1
T = 100  # 10 s


def _record(**changes):
    t = np.arange(T) * DT
    union = np.zeros((T, 2))
    union[:30, 0] = 1.0  # vehicle 0 settles at t = 3.0 s
    union[:50, 1] = 2.0  # vehicle 1 settles at t = 5.0 s
    tau = np.zeros((T, 2, 6))
    tau[..., 0] = 2.0  # |tau|^2 = 4 per vehicle
    tau[10, 1, 3] = -7.0  # the peak component
    sep = np.full(T, 1.0)
    sep[40] = 0.5  # one step inside the safety distance
    sep[41] = 0.55
    v = np.linspace(10.0, 0.0, T)
    v[60] += 0.25  # one increase of 0.25 + 10/99 ... see below
    euler = np.zeros((T, 2, 3))
    euler[5, 0, 2] = 2 * np.pi - 0.05  # wraps to -0.05
    euler[7, 1, 0] = 0.08
    rec = {"t": t, "union": union, "tau": tau, "min_separation": sep, "V": v, "euler": euler, "dt": DT}
    rec.update(changes)
    return rec


def test_settle_times_and_success():
    rec = _record()
    np.testing.assert_allclose(settle_times(rec["t"], rec["union"], 1e-3), [3.0, 5.0])
    m = episode_metrics(rec, settle_tolerance=1e-3, safety_distance=0.6)
    assert m["success"] is True
    assert m["time_to_slot"] == pytest.approx(4.0)
    assert m["time_to_slot_max"] == pytest.approx(5.0)
    # on the boundary: vehicle 0 for 7 s, vehicle 1 for 5 s of 10 s
    assert m["fraction_on_boundary"] == pytest.approx((0.7 + 0.5) / 2)
    assert m["final_potential"] == 0.0
    assert m["rms_potential"] == pytest.approx(math.sqrt((30 * 1.0 + 50 * 4.0) / (2 * T)))
    expected = 3.0 * math.log1p(1.0 / PSI_SCALE) + 5.0 * math.log1p(2.0 / PSI_SCALE)
    assert m["region_error"] == pytest.approx(expected)
    assert set(m) == set(METRICS)


def test_never_settling_vehicle():
    union = _record()["union"]
    union[-1, 1] = 0.5  # leaves the slot at the last sample
    m = episode_metrics(_record(union=union), 1e-3, 0.6)
    assert m["success"] is False
    assert math.isnan(m["time_to_slot"])
    assert math.isnan(settle_times(np.arange(T) * DT, union, 1e-3)[1])
    assert settle_times(np.arange(T) * DT, np.zeros((T, 1)), 1e-3)[0] == 0.0


def test_energy_peak_separation_collisions():
    tau = np.zeros((T, 2, 6))
    tau[..., 0] = 2.0
    tau[..., 5] = 1.0
    m = episode_metrics(_record(tau=tau), 1e-3, 0.6)
    # (4 + 1) per vehicle, two vehicles, 10 s
    assert m["control_energy"] == pytest.approx(5.0 * 2 * 10.0)
    m = episode_metrics(_record(), 1e-3, 0.6)
    assert m["peak_force"] == 7.0
    assert m["min_separation"] == 0.5
    assert m["collision_steps"] == 2
    assert m["collided"] is True
    m = episode_metrics(_record(), 1e-3, 0.4)
    assert m["collision_steps"] == 0 and m["collided"] is False


def test_lyapunov_and_attitude():
    m = episode_metrics(_record(), 1e-3, 0.6)
    step = 10.0 / (T - 1)
    assert m["max_lyapunov_increase"] == pytest.approx(0.25 - step)
    assert m["max_attitude_error"] == pytest.approx(0.08)
    m = episode_metrics(_record(V=np.linspace(5, 1, T)), 1e-3, 0.6)
    assert m["max_lyapunov_increase"] < 0
    m = episode_metrics(_record(V=None, euler=None), 1e-3, 0.6)
    assert math.isnan(m["max_lyapunov_increase"])
    assert math.isnan(m["max_attitude_error"])


def test_intervals_inferred_and_shape_checks():
    np.testing.assert_allclose(intervals(np.arange(5) * 0.2), np.full(5, 0.2))
    rec = _record()
    del rec["dt"]
    assert episode_metrics(rec, 1e-3, 0.6)["control_energy"] == pytest.approx(
        episode_metrics(_record(), 1e-3, 0.6)["control_energy"]
    )
    with pytest.raises(ValueError, match="tau"):
        episode_metrics(_record(tau=np.zeros((T, 2, 3))), 1e-3, 0.6)
    with pytest.raises(ValueError, match="union"):
        episode_metrics(_record(union=np.zeros((T + 1, 2))), 1e-3, 0.6)


def test_mean_ci_matches_student_t():
    x = [1.0, 2.0, 4.0, 7.0]
    s = mean_ci(x)
    half = stats.t.ppf(0.975, 3) * np.std(x, ddof=1) / 2.0
    assert s["mean"] == pytest.approx(3.5)
    assert s["ci95"] == pytest.approx(half)
    assert s["low"] == pytest.approx(3.5 - half) and s["high"] == pytest.approx(3.5 + half)
    assert s["n"] == 4
    one = mean_ci([2.0])
    assert one["mean"] == 2.0 and math.isnan(one["ci95"])
    none = mean_ci([math.nan])
    assert none["n"] == 0 and math.isnan(none["mean"])


def test_summarise_success_rate_and_nan():
    eps = [
        {"success": True, "time_to_slot": 2.0, "control_energy": 10.0},
        {"success": False, "time_to_slot": math.nan, "control_energy": 20.0},
        {"success": True, "time_to_slot": 4.0, "control_energy": 30.0},
    ]
    s = summarise(eps)
    assert s["success"]["mean"] == pytest.approx(2 / 3)
    assert s["time_to_slot"]["mean"] == pytest.approx(3.0) and s["time_to_slot"]["n"] == 2
    assert s["control_energy"]["ci95"] == pytest.approx(stats.t.ppf(0.975, 2) * 10.0 / math.sqrt(3))
    with pytest.raises(ValueError):
        summarise([])
