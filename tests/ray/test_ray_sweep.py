"""``shoal-train --backend ray --sweep FILE``: sweep-file validation and a 2-trial Ray Tune grid."""

from __future__ import annotations

import json

import pytest
import yaml

from shoal.train.cli import main
from shoal.train.sweep import load_sweep

pytestmark = pytest.mark.ray
pytest.importorskip("ray.tune")  # the ray extra (installed by the dev extra, so CI runs these)

TINY_SB3 = ["scenario=ismail2012", "n_timesteps=512", "n_envs=2", "checkpoint_freq=100000", "eval.freq=100000000",
            "env_kwargs.duration=2.0", "hyperparams.n_steps=64", "hyperparams.batch_size=128",
            "hyperparams.n_epochs=1"]  # fmt: skip


def _write(tmp_path, spec) -> str:
    path = tmp_path / "sweep.yaml"
    path.write_text(yaml.safe_dump(spec, sort_keys=False) if not isinstance(spec, str) else spec)
    return str(path)


@pytest.mark.parametrize(
    ("spec", "message"),
    [
        ({"config": "ppo_union-boundary"}, "needs 'config'"),
        ({"config": "ppo_union-boundary", "grid": {"seed": []}}, "non-empty list"),
        ({"config": "ppo_union-boundary", "grid": {"seed": [0]}, "trials": 3}, "unknown key"),
        ({"config": "no-such-config", "grid": {"seed": [0]}}, "not found"),
        ({"config": "ppo_union-boundary", "grid": {"hyperparams.lr": [0.1]}}, r"trial 0 \(hyperparams.lr=0.1\)"),
        ({"config": "ppo_union-boundary", "grid": {"seed": [0]}, "set": "seed=1"}, "list of key=value"),
        ("grid: [unclosed", "not valid YAML"),
    ],
)
def test_bad_sweep_files(tmp_path, spec, message):
    with pytest.raises(ValueError, match=message):
        load_sweep(_write(tmp_path, spec))


def test_trials_are_the_grid_product(tmp_path):
    spec = {"config": "rllib_ppo_union-boundary", "set": ["scenario=ismail2012"],
            "grid": {"seed": [0, 1], "policies": ["shared", "per-agent"]}}  # fmt: skip
    sweep = load_sweep(_write(tmp_path, spec))
    assert sweep["backend"] == "rllib"
    assert [t["name"] for t in sweep["trials"]] == [
        "000-seed=0,policies=shared",
        "001-seed=0,policies=per-agent",
        "002-seed=1,policies=shared",
        "003-seed=1,policies=per-agent",
    ]
    assert sweep["trials"][3]["config"]["policies"] == "per-agent" and sweep["trials"][3]["config"]["seed"] == 1


def test_two_trial_sweep_and_rerun(ray_local, tmp_path, capsys):
    path = _write(tmp_path, {"config": "ppo_union-boundary", "set": TINY_SB3, "grid": {"seed": [0, 1]}})
    out = tmp_path / "out"
    assert main(["--backend", "ray", "--sweep", path, "--out", str(out)]) == 0
    result = json.loads((out / "sweep.json").read_text())
    assert [t["error"] for t in result["trials"]] == [None, None]
    assert all(t["num_timesteps"] >= 512 and not t["skipped"] for t in result["trials"])
    for t in result["trials"]:
        assert (tmp_path / "out" / "trials" / t["name"] / "final_model.zip").is_file()
    assert (out / "sweep.csv").read_text().startswith("name,")
    # a rerun trains nothing again
    assert main(["--backend", "ray", "--sweep", path, "--out", str(out)]) == 0
    assert all(t["skipped"] for t in json.loads((out / "sweep.json").read_text())["trials"])
    assert "already done" in capsys.readouterr().out


def test_sweep_needs_backend_ray(tmp_path, capsys):
    assert main(["--sweep", "x.yaml"]) == 2
    assert main(["--backend", "ray"]) == 2
    assert "go together" in capsys.readouterr().err
