"""Ray on more than one node: the evaluation grid and ``shoal-train --backend rllib``
against a two-node cluster (``ray.cluster_utils.Cluster``, one CPU per node, started in a
subprocess by ``cluster_check.py``): tasks run on both nodes and the numbers equal those
of the local backend."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from shoal.baselines import evaluate, ray_backend
from shoal.baselines.evaluate import run
from shoal.baselines.trust import trusting

pytestmark = pytest.mark.ray
pytest.importorskip("ray")

SCRIPT = Path(__file__).with_name("cluster_check.py")
sys.path.insert(0, str(SCRIPT.parent))
from cluster_check import GRID  # noqa: E402


def _cluster(mode: str, out: Path) -> dict:
    out.mkdir()
    proc = subprocess.run([sys.executable, str(SCRIPT), mode, str(out)], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    line = next(x for x in proc.stdout.splitlines() if x.startswith("RESULT "))
    return json.loads(line[len("RESULT ") :])


def _comparable(results: dict) -> dict:
    res = json.loads(json.dumps(results, default=str))
    for ep in res["episodes"]:
        ep.pop("wall_s")
    for key in ("created", "out"):
        res["config"].pop(key)
    res["files"] = [f.rsplit("/", 1)[-1] for f in res["files"]]
    return res


def _text(x) -> str:
    """Canonical JSON: ``NaN`` equals ``NaN``, and the results files write it as ``null``."""
    return json.dumps(x, sort_keys=True).replace("NaN", "null")


def test_eval_grid_spreads_over_both_nodes_and_matches_local(tmp_path):
    info = _cluster("eval", tmp_path / "cluster")
    assert len(info["nodes"]) == 2
    assert info["probe_nodes"] == info["nodes"]  # the first two tasks (the probe's) ran one on each node
    remote = json.loads((tmp_path / "cluster" / "cluster.json").read_text())
    rows = [r for r in remote["rows"] if r["policy"] in ("adaptive", "pd")]
    local = run(**GRID, policy=["adaptive", "pd"], out=tmp_path / "local", progress=False)
    assert _text(_comparable(local)["rows"]) == _text(_comparable({**remote, "rows": rows})["rows"])
    want = [e for e in _comparable(remote)["episodes"] if e["policy"] in ("adaptive", "pd")]
    assert _text(want) == _text(_comparable(local)["episodes"])


def test_shoal_eval_passes_address_to_the_ray_backend(monkeypatch, tmp_path):
    seen = {}

    def fake_run_grid(*args, **kwargs):
        seen.update(kwargs)
        return run(*args, **{k: v for k, v in kwargs.items() if k not in ("address", "num_cpus")}), {}

    monkeypatch.setattr(ray_backend, "run_grid", fake_run_grid)
    rc = evaluate.main(["--backend", "ray", "--address", "ray://head:10001", "--set", "duration=0.5",
                        "--no-plots", "--quiet", "--out", str(tmp_path)])  # fmt: skip
    assert rc == 0 and seen["address"] == "ray://head:10001"


@pytest.mark.slow  # about 2 minutes here: RLlib builds two EnvRunners on the cluster
def test_rllib_on_two_nodes_and_its_checkpoint_evaluates_like_local(tmp_path):
    pytest.importorskip("ray.rllib")
    info = _cluster("rllib", tmp_path / "cluster")
    assert len(info["nodes"]) == 2
    run_dir = tmp_path / "cluster" / "train"
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["iterations"] == 1 and summary["num_timesteps"] >= 80
    on_cluster = json.loads((tmp_path / "cluster" / "eval" / "results.json").read_text())
    policy = [f"rllib:{run_dir}"]
    with trusting("checkpoint"):  # our own checkpoint, trained just now
        local = run("ismail2012", policy, episodes=2, overrides={"duration": 1.0}, plots=False, progress=False)
    assert _text(_comparable(on_cluster)["rows"]) == _text(_comparable(local)["rows"])
