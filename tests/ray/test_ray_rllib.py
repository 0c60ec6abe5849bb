"""``shoal-train --backend rllib``: one tiny multi-agent PPO iteration, its checkpoints,
and ``shoal-eval --policy rllib:CHECKPOINT`` on a short episode."""

from __future__ import annotations

import json

import numpy as np
import pytest

from shoal.baselines.evaluate import main as eval_main
from shoal.baselines.evaluate import run
from shoal.baselines.results_io import LOCK_FILE
from shoal.baselines.trust import trusting
from shoal.train import rllib_backend
from shoal.train.cli import main as train_main

pytestmark = pytest.mark.ray
pytest.importorskip("ray.rllib")  # the ray extra (installed by the dev extra, so CI runs these)

TINY = ["--scenario", "ismail2012", "--timesteps", "100", "--n-envs", "1", "--no-progress",
        "--set", "n_env_runners=0", "--set", "env_kwargs.duration=2.0", "--set", "eval.episodes=1",
        "--set", "hyperparams.train_batch_size_per_learner=160", "--set", "hyperparams.minibatch_size=80",
        "--set", "hyperparams.num_epochs=1", "--set", "model.fcnet_hiddens=[16,16]"]  # fmt: skip


@pytest.fixture(scope="module")
def shared_run(ray_local, tmp_path_factory):
    out = tmp_path_factory.mktemp("rllib") / "run"
    assert train_main(["--backend", "rllib", "--algo", "ppo", "--env", "union-boundary", *TINY, "--out", str(out)]) == 0
    return out


def test_one_iteration_writes_checkpoints(shared_run):
    summary = json.loads((shared_run / "summary.json").read_text())
    assert summary["iterations"] == 1 and summary["num_timesteps"] >= 100
    assert np.isfinite(summary["best_mean_reward"])
    state = json.loads((shared_run / "checkpoints" / "state.json").read_text())
    for ckpt in (shared_run / "best", shared_run / "final", shared_run / "checkpoints" / state["checkpoint"]):
        assert (ckpt / "rllib_checkpoint.json").is_file() and (ckpt / "shoal_config.yaml").is_file()
        assert (ckpt / "learner_group" / "learner" / "rl_module" / "shared").is_dir()
    assert json.loads((shared_run / "evaluations.json").read_text())["evaluations"][0]["num_timesteps"] >= 100
    assert not [p for p in shared_run.rglob(".*") if p.name != LOCK_FILE]  # no temporary folders left


def test_shoal_eval_rllib_checkpoint(shared_run, tmp_path, capsys):
    rc = eval_main(["--policy", f"rllib:{shared_run}", "--set", "duration=2", "--no-plots", "--quiet",
                    "--out", str(tmp_path), "--trust-checkpoint"])  # fmt: skip
    assert rc == 0
    assert f"rllib:{shared_run}" in capsys.readouterr().out
    data = json.loads((tmp_path / "results.json").read_text())
    assert data["rows"][0]["n_episodes"] == 1
    # deterministic: the same checkpoint and seed give the same numbers (run folder or its final/)
    with trusting("checkpoint"):
        a = run("ismail2012", [f"rllib:{shared_run}/final"], overrides={"duration": 2.0}, progress=False)
        b = run("ismail2012", [f"rllib:{shared_run}/final"], overrides={"duration": 2.0}, progress=False)
    assert a["rows"][0]["region_error_mean"] == b["rows"][0]["region_error_mean"]


def test_per_agent_policies(ray_local, tmp_path):
    out = tmp_path / "per-agent"
    assert train_main(["--backend", "rllib", *TINY, "--set", "policies=per-agent", "--out", str(out)]) == 0
    module_dir = out / "final" / "learner_group" / "learner" / "rl_module"
    modules = sorted(p.name for p in module_dir.iterdir() if p.is_dir())
    assert modules == ["auv_0", "auv_1", "auv_2", "auv_3"]
    with trusting("checkpoint"):
        res = run("ismail2012", [f"rllib:{out}"], overrides={"duration": 1.0}, progress=False)
    assert res["rows"][0]["n_episodes"] == 1


def test_config_errors(capsys):
    cfg = rllib_backend.load_config("rllib_ppo_union-boundary")
    with pytest.raises(ValueError, match="hyperparams"):
        rllib_backend.apply_overrides(cfg, ["hyperparams.learning_rate=1e-3"])  # SB3's name, RLlib's is lr
    with pytest.raises(ValueError, match="policies"):
        rllib_backend.apply_overrides(cfg, ["policies=everyone"])
    with pytest.raises(ValueError, match="model"):
        rllib_backend.apply_overrides(cfg, ["model.layers=3"])
    with pytest.raises(ValueError, match="unknown"):
        rllib_backend.apply_overrides(cfg, ["env_kwargs.no_such_field=1"])
    assert train_main(["--backend", "rllib", "--algo", "sac"]) == 2
    assert "--algo must be one of" in capsys.readouterr().err
    assert train_main(["--backend", "rllib", "--config", "ppo_union-boundary"]) == 2
    assert "SB3 config" in capsys.readouterr().err
    assert train_main(["--backend", "rllib", "--resume", "/no/such/run"]) == 2


def test_rllib_checkpoints_need_trust(shared_run, tmp_path, capsys):
    """RLlib unpickles its checkpoints: without --trust-checkpoint nothing is read."""
    with pytest.raises(SystemExit) as exit_info:
        eval_main(["--policy", f"rllib:{shared_run}", "--no-plots", "--quiet", "--out", str(tmp_path)])
    assert exit_info.value.code == 2
    err = capsys.readouterr().err
    assert "--trust-checkpoint" in err and "Traceback" not in err
    assert not (tmp_path / "results.json").exists()


def test_hostile_rllib_checkpoint_runs_no_code(shared_run, tmp_path, capsys):
    """A crafted class_and_ctor_args.pkl that would create a marker file: refused untrusted."""
    import os
    import pickle
    import shutil

    crafted = tmp_path / "crafted"
    shutil.copytree(shared_run / "final", crafted)
    marker = tmp_path / "marker"

    class Evil:
        def __reduce__(self):
            return (os.system, (f"touch {marker}",))

    pkls = list(crafted.rglob("class_and_ctor_args.pkl"))
    assert pkls  # RLlib writes them: the fixture really is hostile
    for pkl in pkls:
        pkl.write_bytes(pickle.dumps(Evil()))
    with pytest.raises(SystemExit) as exit_info:
        eval_main(["--policy", f"rllib:{crafted}", "--no-plots", "--quiet", "--out", str(tmp_path / "o")])
    assert exit_info.value.code == 2
    assert "--trust-checkpoint" in capsys.readouterr().err
    assert not marker.exists()


def test_rllib_resume_needs_trust_and_keeps_history(shared_run, tmp_path, capsys):
    import shutil

    run_dir = tmp_path / "run"
    shutil.copytree(shared_run, run_dir)
    steps = json.loads((run_dir / "checkpoints" / "state.json").read_text())["num_timesteps"]
    assert train_main(["--resume", str(run_dir), "--timesteps", str(steps + 100), "--no-progress"]) == 2
    assert "--trust-checkpoint" in capsys.readouterr().err
    assert train_main(["--resume", str(run_dir), "--set", "seed=3"]) == 2
    assert "cannot be given on resume" in capsys.readouterr().err
    n_before = len(json.loads((run_dir / "evaluations.json").read_text())["evaluations"])
    rc = train_main(["--resume", str(run_dir), "--timesteps", str(steps + 100), "--no-progress", "--trust-checkpoint"])
    assert rc == 0
    evaluations = json.loads((run_dir / "evaluations.json").read_text())["evaluations"]
    assert len(evaluations) >= n_before  # appended, never truncated
    assert json.loads((run_dir / "checkpoints" / "state.json").read_text())["num_timesteps"] >= steps + 100
