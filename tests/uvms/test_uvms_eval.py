"""UVMS evaluation (``shoal-eval --scenario uvms-...``): metrics, files, validation."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from shoal.baselines import evaluate as ev
from shoal.baselines import uvms_eval as UE
from shoal.controllers.uvms import UVMSSubRegionController
from shoal.envs.tasks.scenarios import get_scenario


def _record(outside_v, outside_ee=None, q=None):
    t = np.arange(len(outside_v)) * 0.05
    outside_v = np.asarray(outside_v, dtype=float)
    outside_ee = np.zeros_like(outside_v) if outside_ee is None else np.asarray(outside_ee, dtype=float)
    n = len(t)
    q = np.tile([0.5, -1.8, 0.2], (n, 1)) if q is None else np.asarray(q, dtype=float)
    return {
        "t": t,
        "vehicle_outside": outside_v,
        "vehicle_distance": 0.1 + outside_v,
        "ee_outside": outside_ee,
        "ee_distance": 0.05 + outside_ee,
        "manipulability": np.linspace(0.05, 0.08, n),
        "e0": np.linspace(0.999, 1.0, n),
        "q": q,
        "tau": np.ones((n, 9)),
        "summary": {"energy_vehicle": 12.0, "energy_arm": 3.0, "diverged": False},
    }


def test_metrics_on_synthetic_record():
    # inside, out (2 cm), back in, chatter below the 1 mm hysteresis, out again till the end
    v = [0, 0, 0.02, 0.03, 0, 0, 0.0005, 0, 0.01, 0.02]
    m = UE.uvms_episode_metrics(_record(v), q_limits=(-2.1, 2.1))
    assert m["vehicle_entry_time"] == 0.0
    assert (m["vehicle_exits"], m["vehicle_reentries"]) == (2, 1)
    assert m["vehicle_final_outside"] == pytest.approx(0.02)
    assert m["vehicle_max_outside"] == pytest.approx(0.03)
    assert m["vehicle_fraction_inside"] == pytest.approx(5 / 10)  # 0.0005 counts as outside
    assert m["vehicle_final_distance"] == pytest.approx(0.12)
    assert m["ee_exits"] == 0 and m["ee_fraction_inside"] == 1.0
    assert m["min_manipulability"] == pytest.approx(0.05) and m["final_manipulability"] == pytest.approx(0.08)
    assert m["min_e0"] == pytest.approx(0.999) and m["final_e0"] == 1.0
    assert m["q2_min"] == m["q2_max"] == pytest.approx(-1.8)
    assert m["joint_limit_margin"] == pytest.approx(0.3)  # q2 = -1.8 is 0.3 rad from -2.1
    assert m["energy_vehicle"] == 12.0 and m["energy_arm"] == 3.0 and m["diverged"] == 0.0
    assert m["energy_vehicle_dynamic"] == 0.0  # constant forces: all of it is the static hold
    assert set(m) == set(UE.UVMS_METRICS)


def test_metrics_entry_time_and_limit_violation():
    v = [0.5, 0.3, 0.1, 0.0, 0.0]
    q = np.tile([0.5, -1.8, 0.2], (5, 1))
    q[2, 1] = -2.2  # past q_min
    m = UE.uvms_episode_metrics(_record(v, outside_ee=[0.1] * 5, q=q))
    assert m["vehicle_entry_time"] == pytest.approx(0.15)
    assert (m["vehicle_exits"], m["vehicle_reentries"]) == (0, 0)  # starts outside: entering is not a re-entry
    assert math.isnan(m["ee_entry_time"])  # never inside
    assert m["joint_limit_margin"] == pytest.approx(-0.1)


def test_shoal_eval_uvms_writes_schema(tmp_path, capsys):
    out = tmp_path / "uvms"
    rc = ev.main(["--scenario", "uvms-sim1", "--policy", "uvms-adaptive,adaptive-coupled", "--set", "duration=0.1",
                  "--out", str(out), "--quiet"])  # fmt: skip
    assert rc == 0
    table = capsys.readouterr().out
    assert "uvms-adaptive-coupled" in table and "det_min" in table
    res = json.loads((out / "results.json").read_text())
    assert res["schema_version"] == ev.SCHEMA_VERSION
    assert res["config"]["system"] == "uvms" and res["config"]["policies"] == ["uvms-adaptive", "uvms-adaptive-coupled"]
    assert res["config"]["scenario_configs"]["uvms-sim1"]["duration"] == pytest.approx(0.1)
    assert set(res["config"]["metric_units"]) == set(UE.UVMS_METRICS)
    assert len(res["rows"]) == 2 and len(res["episodes"]) == 2
    row = res["rows"][0]
    for k in UE.UVMS_METRICS:
        assert f"{k}_mean" in row and f"{k}_ci95" in row
    assert row["ee_final_distance_mean"] < 0.09 and row["min_e0_mean"] > 0.999
    with open(out / "episodes.csv") as fh:
        eps = list(csv.DictReader(fh))
    assert [e["policy"] for e in eps] == ["uvms-adaptive", "uvms-adaptive-coupled"]
    assert {"scenario", "policy", "episode", "seed", "diverged", "wall_s"} <= set(eps[0])
    with open(out / "results.csv") as fh:
        assert len(list(csv.DictReader(fh))) == 2
    for f in res["files"]:
        assert Path(f).exists()
    pngs = sorted(p.name for p in out.glob("*.png"))
    assert "uvms-sim1__uvms-adaptive__vertical_plane.png" in pngs and len(pngs) == 4
    assert not list(out.glob(".*.shoal-tmp"))  # atomic writes leave no temporaries


def test_uvms_eval_validation():
    with pytest.raises(ValueError, match="unknown UVMS policy"):
        ev.run("uvms-sim1", "pd", out=None)
    with pytest.raises(ValueError, match="valid keys"):
        ev.run("uvms-sim1", "adaptive", overrides={"divide_by_gain": "false"}, out=None)
    with pytest.raises(ValueError, match="true/false"):
        ev.run("uvms-sim1", "adaptive", overrides={"manipulability": "maybe"}, out=None)
    with pytest.raises(ValueError, match="cannot be mixed"):
        ev.run(["uvms-sim1", "ismail2012"], "adaptive", out=None)
    with pytest.raises(ValueError, match=r"unknown scenario.*uvms-sim1-nosubtask"):
        ev.run("uvms-sim9", "adaptive", out=None)
    assert "uvms-robust-stable" in ev._listing()


def test_uvms_eval_overrides_reach_the_run():
    sc = get_scenario("uvms-robust", duration="0.1", robust_sign="1", rho=5)
    assert sc.duration == pytest.approx(0.1) and sc.controller_overrides == {"robust_sign": 1.0, "rho": 5.0}
    assert sc.model_mismatch == 0.0
    ctrl = UVMSSubRegionController.from_scenario(sc, robust_sign=-1.0, rho=1.0)  # the scenario's settings win
    assert ctrl.robust_sign == 1.0 and ctrl.rho == 5.0
    sc = get_scenario("uvms-sim1-nosubtask", k_sub="3")
    assert not sc.subtask.active and sc.gains.k_sub == 3.0 and sc.name == "uvms-sim1-nosubtask"
    res = ev.run("uvms-sim2", "adaptive", episodes=2, seed=4, overrides={"duration": 0.05, "model_mismatch": 0.2},
                 out=None, progress=False)  # fmt: skip
    e0, e1 = res["episodes"]
    assert (e0["seed"], e1["seed"]) == (4, 5)
    assert e0["energy_vehicle"] != e1["energy_vehicle"]  # different plants drawn from the seeds
    assert res["rows"][0]["n_episodes"] == 2 and not math.isnan(res["rows"][0]["energy_vehicle_ci95"])
