"""The evaluation entry points: run(), files, the CLI, validation and the paper reproduction."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

from shoal.baselines import evaluate, systems
from shoal.baselines.evaluate import SCHEMA_VERSION, main, run
from shoal.baselines.metrics import METRICS, episode_metrics
from shoal.baselines.results_io import LOCK_FILE
from shoal.baselines.rollout import POLICIES, rollout
from shoal.baselines.sb3_policy import SHIPPED
from shoal.envs.tasks.scenarios import get_scenario, list_scenarios

SHORT = {"duration": 5.0}


@pytest.fixture(scope="module")
def short_results(tmp_path_factory):
    out = tmp_path_factory.mktemp("eval")
    res = run("ismail2012", ["adaptive", "zero"], episodes=1, overrides=SHORT, out=out, progress=False)
    return out, res


def test_results_layout(short_results):
    out, res = short_results
    assert res["schema_version"] == SCHEMA_VERSION == 1
    assert {"schema_version", "config", "rows", "episodes"} <= set(res)
    data = json.loads((out / "results.json").read_text())
    assert data["schema_version"] == 1
    assert data["config"]["scenarios"] == ["ismail2012"]
    assert data["config"]["policies"] == ["adaptive", "zero"]
    assert data["config"]["scenario_configs"]["ismail2012"]["duration"] == 5.0
    assert [(r["scenario"], r["policy"]) for r in data["rows"]] == [("ismail2012", "adaptive"), ("ismail2012", "zero")]
    for row in data["rows"]:
        for k in METRICS:
            assert f"{k}_mean" in row and f"{k}_ci95" in row
    assert len(data["episodes"]) == 2
    assert set(METRICS) <= set(data["episodes"][0])
    with open(out / "results.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == 2 and rows[0]["policy"] == "adaptive"
    for pol in ("adaptive", "zero"):
        for kind in ("trajectories3d", "projections", "timeseries"):
            png = out / f"ismail2012__{pol}__{kind}.png"
            assert png.exists() and png.read_bytes()[:4] == b"\x89PNG"
    assert not [p for p in out.iterdir() if p.name.startswith(".") and p.name != LOCK_FILE]  # no temporary files left
    zero = data["rows"][1]
    assert zero["control_energy_mean"] == 0.0 and zero["success_mean"] == 0.0


def test_zero_policy_and_record_shapes():
    sc = get_scenario("ismail2012", duration=1.0)
    rec = rollout(sc, "adaptive", seed=0)
    n, steps = sc.n_vehicles, sc.max_steps
    assert rec["union"].shape == (steps, n) and rec["tau"].shape == (steps, n, 6)
    assert rec["V"].shape == (steps,) and rec["theta_hat"].shape[:2] == (steps, n)
    np.testing.assert_allclose(rec["t"], np.arange(steps) * sc.dt)
    zero = rollout(sc, "zero", seed=0)
    assert zero["V"] is None and np.all(zero["tau"] == 0.0)
    np.testing.assert_allclose(zero["position"][0], rec["position"][0])


def test_cli_end_to_end(tmp_path, capsys):
    out = tmp_path / "cli"
    rc = main(["--scenario", "ismail2012", "--policy", "adaptive,zero", "--episodes", "2", "--set", "duration=2",
               "--out", str(out), "--no-plots", "--seed", "3"])  # fmt: skip
    assert rc == 0
    captured = capsys.readouterr()
    assert "adaptive" in captured.out and "zero" in captured.out and "min_sep" in captured.out
    assert captured.err.count("ismail2012") >= 4  # one progress line per episode
    data = json.loads((out / "results.json").read_text())
    assert data["config"]["seeds"] == [3, 4]
    assert data["rows"][0]["n_episodes"] == 2
    assert (out / "results.csv").exists()
    assert not list(out.glob("*.png"))


def test_cli_list(capsys):
    assert main(["--list"]) == 0
    text = capsys.readouterr().out
    for name in [*list_scenarios(), *POLICIES]:
        assert name in text
    for name in SHIPPED:  # every shipped trained policy, each on a line of its own
        assert f"  {name}: " in text


def test_validation_before_simulation(monkeypatch, tmp_path):
    def boom(*args, **kwargs):
        raise AssertionError("simulated before validating")

    monkeypatch.setattr(evaluate, "rollout", boom)
    monkeypatch.setattr(systems, "rollouts", boom)  # where the AUV episodes run
    with pytest.raises(ValueError, match="ismail2012-mismatch"):
        run(["ismail2012", "nope"], "adaptive", out=tmp_path)
    with pytest.raises(ValueError, match="oracle"):
        run("ismail2012", ["adaptive", "nope"], out=tmp_path)
    with pytest.raises(ValueError, match="settle_tolerance"):
        run("ismail2012", "adaptive", overrides={"no_such_field": 1}, out=tmp_path)
    with pytest.raises(ValueError):
        run("ismail2012", "adaptive", episodes=0)
    with pytest.raises(ValueError, match=r"episodes: at most 2\*\*32"):
        run("ismail2012", "adaptive", episodes=2**32 + 1)
    with pytest.raises(ValueError, match=r"seed: must be an integer in \[0, 2\*\*32 - episodes\] = \[0, 4294967286\]"):
        run("ismail2012", "adaptive", episodes=10, seed=2**32 - 5)
    assert not list(tmp_path.iterdir())
    with pytest.raises(SystemExit):
        main(["--scenario", "nope", "--out", str(tmp_path)])


def test_reproduction_ismail2012_nominal():
    """MATH.md section 5: every vehicle reaches its slot and stays, no collision, V(t)
    non-increasing in the nominal case, attitude within 0.1 rad (60 s, adaptive)."""
    sc = get_scenario("ismail2012")
    rec = rollout(sc, "adaptive", seed=0, record=False)
    assert rec["n_steps"] == sc.max_steps and not rec["diverged"]
    m = episode_metrics(rec, sc.settle_tolerance, sc.safety_distance)
    assert m["success"] is True
    assert np.all(rec["union"][-1] <= sc.settle_tolerance)
    assert m["min_separation"] >= sc.safety_distance == 0.6
    assert m["collided"] is False
    assert m["max_lyapunov_increase"] <= 1e-6
    assert m["max_attitude_error"] <= 0.1
