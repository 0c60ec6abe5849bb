"""Training runs that cannot be lost, replaced or hijacked (issue 14, items 2-4, 8-11)."""

from __future__ import annotations

import json
import pickle
import shutil
import subprocess
import sys

import numpy as np
import pytest
import yaml

from shoal.baselines.results_io import output_folder
from shoal.train import cli, run_state, sb3_trainer
from shoal.train.cli import main
from shoal.train.config import apply_overrides, load_config
from shoal.train.sweep import run_trial

TINY = ["--scenario", "ismail2012", "--n-envs", "1", "--no-progress", "--set", "checkpoint_freq=256",
        "--set", "env_kwargs.duration=2.0", "--set", "hyperparams.n_steps=64", "--set", "hyperparams.batch_size=64",
        "--set", "hyperparams.n_epochs=1"]  # fmt: skip
EVAL = ["--set", "eval.freq=128", "--set", "eval.episodes=1"]


def _train(out, steps=256, extra=()):
    return main(["--algo", "ppo", "--residual", *TINY, *EVAL, "--timesteps", str(steps), "--out", str(out), *extra])


@pytest.fixture(scope="module")
def base_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "base"
    assert _train(out) == 0
    return out


def _copy(base_run, tmp_path, name="run"):
    dst = tmp_path / name
    shutil.copytree(base_run, dst)
    return dst


def test_existing_run_is_refused_unless_overwrite(base_run, tmp_path, capsys):
    run = _copy(base_run, tmp_path)
    before = {p.name: p.read_bytes() for p in run.iterdir() if p.is_file()}
    assert _train(run) == 2
    err = capsys.readouterr().err
    assert "already holds a shoal-train run" in err and "--resume" in err and "--overwrite" in err
    assert {p.name: p.read_bytes() for p in run.iterdir() if p.is_file()} == before
    (run / "notes.txt").write_text("mine")
    # a config that SB3 refuses fails in one line before anything of the old run is removed
    bad = ["--overwrite", "--set", "hyperparams.policy_kwargs.net_arch=[-5]"]
    assert _train(run, extra=bad) == 2
    assert "SB3 cannot build the model" in capsys.readouterr().err
    assert {p.name: p.read_bytes() for p in run.iterdir() if p.is_file() and p.name != "notes.txt"} == before
    assert (run / "checkpoints" / "last.zip").is_file()
    assert _train(run, extra=["--overwrite"]) == 0
    assert (run / "notes.txt").read_text() == "mine"  # overwrite removes only the run's own files
    assert _train(tmp_path / "fresh_folder_with_file", extra=[]) == 0
    other = tmp_path / "other"
    other.mkdir()
    (other / "data.csv").write_text("x")
    assert _train(other) == 2 and "already holds files" in capsys.readouterr().err


def test_resume_keeps_history_and_a_better_best_model(base_run, tmp_path):
    run = _copy(base_run, tmp_path)
    log = run_state.read_evaluations(run)
    state = run_state.read_state(run)
    assert len(log["timesteps"]) >= 2 and np.isfinite(state["best_mean_reward"])
    # Pretend the stored best is excellent: no evaluation of the resumed run may replace it.
    state["best_mean_reward"] = 1e9
    (run / "checkpoints" / "state.json").write_text(json.dumps(state))
    best_zip = (run / "best_model.zip").read_bytes()
    stale = run / "checkpoints" / ".last.zip.k2j4_9xa.shoal-tmp"  # what a SIGKILL mid-write leaves
    stale.write_bytes(b"half")
    assert main(["--resume", str(run), "--timesteps", str(state["num_timesteps"] + 256), "--no-progress"]) == 0
    after = run_state.read_evaluations(run)
    n = len(log["timesteps"])
    assert len(after["timesteps"]) > n  # appended ...
    np.testing.assert_array_equal(after["timesteps"][:n], log["timesteps"])  # ... the history kept
    np.testing.assert_array_equal(after["results"][:n], log["results"])
    assert np.all(np.diff(after["timesteps"]) > 0)
    assert (run / "best_model.zip").read_bytes() == best_zip
    assert not stale.exists()
    new_state = run_state.read_state(run)
    assert new_state["best_mean_reward"] == 1e9 and new_state["num_timesteps"] >= state["num_timesteps"] + 256
    assert yaml.safe_load((run / "config.yaml").read_text())["n_timesteps"] == state["num_timesteps"] + 256


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--set", "hyperparams.learning_rate=0.1"], "--set cannot be given on resume"),
        (["--algo", "sac"], "--algo cannot be given on resume"),
        (["--scenario", "nope"], "--scenario cannot be given on resume"),
        (["--seed", "3"], "--seed cannot be given on resume"),
        (["--n-envs", "4"], "--n-envs cannot be given on resume"),
        (["--timesteps", "10"], "--timesteps must be larger"),
        (["--out", "/tmp/elsewhere"], "differs"),
    ],
)
def test_resume_refuses_what_may_not_change(base_run, tmp_path, capsys, extra, message):
    run = _copy(base_run, tmp_path)
    before = (run / "checkpoints" / "state.json").read_text()
    assert main(["--resume", str(run), "--no-progress", *extra]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err
    assert (run / "checkpoints" / "state.json").read_text() == before


def _edit_config(run):
    cfg = yaml.safe_load((run / "config.yaml").read_text())
    cfg["scenario"], cfg["hyperparams"]["learning_rate"] = "ismail2012-disturbed", 0.5
    (run / "config.yaml").write_text(yaml.safe_dump(cfg, sort_keys=False))


def _edit_state_steps(run):
    state = json.loads((run / "checkpoints" / "state.json").read_text())
    state["num_timesteps"] = 99_999_999
    (run / "checkpoints" / "state.json").write_text(json.dumps(state))


def _other_model_as_last(run):
    shutil.copyfile(run / "best_model.zip", run / "checkpoints" / "last.zip")


@pytest.mark.parametrize(
    "tamper, message",
    [(_edit_config, "config.yaml was changed after the last checkpoint"),
     (_edit_state_steps, "99999999"),
     (_other_model_as_last, "last.zip is not the model state.json records")],
)  # fmt: skip
def test_resume_refuses_a_run_folder_whose_files_do_not_match(base_run, tmp_path, capsys, tamper, message):
    """An edited config.yaml, a state.json whose step count is not last.zip's, or a last.zip of another save
    is refused before training (one line, exit 2), instead of training on what the files say."""
    run = _copy(base_run, tmp_path)
    tamper(run)
    steps = json.loads((run / "checkpoints" / "state.json").read_text())["num_timesteps"]
    assert main(["--resume", str(run), "--timesteps", str(int(steps) + 128), "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err


def test_a_model_and_statistics_of_different_saves_are_refused(base_run, tmp_path, capsys):
    """The model records the SHA-256 of its statistics file: another save's file beside it is an error, not a
    silently mismatched pair (a crash between the two writes leaves that)."""
    from shoal.baselines.sb3_files import PAIR_ENTRY, find_normalization

    run = _copy(base_run, tmp_path)
    assert find_normalization(run / "best_model.zip") == run / "best_vecnormalize.npz"
    import zipfile

    with zipfile.ZipFile(run / "best_model.zip") as archive:
        record = json.loads(archive.read(PAIR_ENTRY))
    assert record["file"] == "best_vecnormalize.npz" and len(record["sha256"]) == 64
    with np.load(run / "best_vecnormalize.npz", allow_pickle=False) as data:  # another save's statistics
        arrays = {k: data[k] for k in data.files}
    arrays["obs_mean"] = arrays["obs_mean"] + 1.0
    np.savez(run / "best_vecnormalize.npz", **arrays)
    with pytest.raises(ValueError, match="different saves"):
        find_normalization(run / "best_model.zip")
    (run / "best_vecnormalize.npz").unlink()
    with pytest.raises(ValueError, match="are missing"):
        find_normalization(run / "best_model.zip")
    from shoal.baselines.evaluate import main as eval_main

    with pytest.raises(SystemExit) as exit_info:  # shoal-eval: a one-line error before any episode
        eval_main(["--policy", f"sb3:{run}", "--no-plots", "--quiet", "--out", str(tmp_path / "o")])
    assert exit_info.value.code == 2 and "are missing" in capsys.readouterr().err


def test_resume_of_an_older_run_recovers_its_best_score(base_run, tmp_path):
    """A state.json without the best score (older shoal): the evaluation log supplies it."""
    run = _copy(base_run, tmp_path)
    state = run_state.read_state(run)
    log = run_state.read_evaluations(run)
    for key in ("best_mean_reward", "best_num_timesteps"):
        state.pop(key)
    run_state.recover_best(run, state)
    assert state["best_mean_reward"] == pytest.approx(log["results"].mean(axis=1).max())


def test_api_resume_with_changed_config_is_refused(base_run, tmp_path):
    run = _copy(base_run, tmp_path)
    cfg = yaml.safe_load((run / "config.yaml").read_text())
    with pytest.raises(ValueError, match="seed cannot change on resume"):
        sb3_trainer.train(dict(cfg, seed=5, n_timesteps=10_000), run, resume=True, progress_bar=False)


def test_moved_run_logs_tensorboard_under_its_new_path(base_run, tmp_path):
    old = _copy(base_run, tmp_path, "old")
    new = tmp_path / "moved"
    shutil.move(old, new)
    steps = run_state.read_state(new)["num_timesteps"]
    assert main(["--resume", str(new), "--timesteps", str(steps + 128), "--no-progress"]) == 0
    assert not old.exists()
    assert len(list((new / "tb").rglob("events.out.tfevents*"))) >= 2


def test_hostile_checkpoint_pickle_is_refused_on_resume(base_run, tmp_path, capsys):
    run = _copy(base_run, tmp_path)
    marker = tmp_path / "marker"

    class Marker:
        def __reduce__(self):
            return (open, (str(marker), "w"))

    (run / "checkpoints" / "vecnormalize.npz").unlink()
    (run / "checkpoints" / "vecnormalize.pkl").write_bytes(pickle.dumps(Marker()))
    steps = run_state.read_state(run)["num_timesteps"]
    # this shoal's checkpoint records its .npz: a .pkl in its place is not its statistics
    assert main(["--resume", str(run), "--timesteps", str(steps + 128), "--no-progress"]) == 2
    assert "vecnormalize.npz are missing" in capsys.readouterr().err and not marker.exists()
    # a checkpoint of an older shoal (no records in the model or the state): the .pkl needs the opt-in
    _strip_records(run)
    assert main(["--resume", str(run), "--timesteps", str(steps + 128), "--no-progress"]) == 2
    assert "--trust-pickle" in capsys.readouterr().err
    assert not marker.exists()


def _strip_records(run):
    """Make ``run``'s checkpoint look like one written before the model/statistics records."""
    import zipfile

    from shoal.baselines.sb3_files import PAIR_ENTRY

    last = run / "checkpoints" / "last.zip"
    with zipfile.ZipFile(last) as src:
        entries = {name: src.read(name) for name in src.namelist() if name != PAIR_ENTRY}
    with zipfile.ZipFile(last, "w") as dst:
        for name, data in entries.items():
            dst.writestr(name, data)
    state = json.loads((run / "checkpoints" / "state.json").read_text())
    for key in ("model_sha256", "config_sha256"):
        state.pop(key)
    (run / "checkpoints" / "state.json").write_text(json.dumps(state))


def test_second_training_process_on_one_folder_fails(tmp_path, capsys):
    out = tmp_path / "busy"
    with output_folder(out, "another shoal-train"):
        assert _train(out) == 1
    assert "in use by another process" in capsys.readouterr().err
    assert not (out / "config.yaml").exists()


def test_evaluations_are_logged_as_lines_when_redirected(tmp_path):
    log = tmp_path / "log.txt"
    cmd = [sys.executable, "-m", "shoal.train.cli", "--algo", "ppo", "--residual", *TINY, *EVAL,
           "--timesteps", "256", "--out", str(tmp_path / "run")]  # fmt: skip
    with open(log, "w") as fh:
        assert subprocess.run(cmd, stdout=fh, stderr=subprocess.STDOUT, timeout=300).returncode == 0
    lines = [line for line in log.read_text().splitlines() if line.startswith("eval step ")]
    assert len(lines) >= 2
    assert "mean return" in lines[0] and "95 % CI" in lines[0] and "best" in lines[0]


BAD_TRAIN_ARGS = [
    (["--set", "eval.seed=-1"], "config.eval.seed"),
    (["--set", "eval.freq=0"], "config.eval.freq"),
    (["--set", "eval.episodes=0"], "config.eval.episodes"),
    (["--set", "n_envs=true"], "config.n_envs"),
    (["--set", "residual=maybe"], "config.residual"),
    (["--set", "hyperparams.gamma=2"], "config.hyperparams.gamma"),
    (["--set", "hyperparams.vf_coef=-1"], "config.hyperparams.vf_coef"),
    (["--set", "hyperparams.ent_coef=-0.1"], "config.hyperparams.ent_coef"),
    (["--set", "hyperparams.target_kl=-1"], "config.hyperparams.target_kl"),
    (["--set", "hyperparams.clip_range_vf=-1"], "config.hyperparams.clip_range_vf"),
    (["--set", "hyperparams.learning_rate=abc"], "config.hyperparams.learning_rate"),
    (["--set", "hyperparams.device=cuda"], "config.hyperparams.device"),
    (["--set", "hyperparams.seed=1"], "config.hyperparams.seed"),
    (["--set", "hyperparams.tensorboard_log=/tmp/x"], "config.hyperparams.tensorboard_log"),
    (["--set", "env_kwargs.duration=true"], "scenario.duration"),
    (["--set", "env_kwargs.duration=0.01"], "scenario.duration"),
    (["--set", "env_kwargs.initial_position_noise=.nan"], "scenario.initial_position_noise"),
    (["--set", "env_kwargs.k_v=.nan"], "scenario.k_v"),
    (["--set", "env_kwargs.sensor_noise=.inf"], "scenario.sensor_noise"),
    (["--set", "eval=[1"], "not valid YAML"),
    (["--torch-threads", "0"], "--torch-threads"),
    (["--max-minutes", "-1"], "--max-minutes"),
    (["--max-minutes", "nan"], "--max-minutes"),
]


@pytest.mark.parametrize(("extra", "field"), BAD_TRAIN_ARGS)
def test_bad_values_fail_before_any_work(tmp_path, capsys, extra, field):
    out = tmp_path / "run"
    assert main(["--algo", "ppo", "--no-progress", "--out", str(out), *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert field in err and "Traceback" not in err and len(err.splitlines()) == 1
    assert not out.exists()


def test_bad_files_and_paths_are_one_line_errors(tmp_path, capsys):
    cases = {}
    (tmp_path / "folder.yaml").mkdir()
    cases["is a folder"] = ["--config", str(tmp_path / "folder.yaml")]
    (tmp_path / "broken.yaml").write_text("algo: ppo\n  bad: [indent\n")
    cases["not valid YAML"] = ["--config", str(tmp_path / "broken.yaml")]
    (tmp_path / "tag.yaml").write_text("algo: !!python/object/apply:os.system ['touch marker']\n")
    cases["not valid YAML "] = ["--config", str(tmp_path / "tag.yaml")]
    (tmp_path / "file").write_text("x")
    cases["is a file"] = ["--out", str(tmp_path / "file")]
    cases["an empty name"] = ["--out", " "]
    for message, argv in cases.items():
        assert main(["--no-progress", *argv]) == 2, message
        err = capsys.readouterr().err.strip()
        assert message.strip() in err and "Traceback" not in err and len(err.splitlines()) == 1
    assert not (tmp_path / "marker").exists()


def test_ctrl_c_is_one_line(tmp_path, monkeypatch, capsys):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "train", interrupted)
    assert main(["--algo", "ppo", "--no-progress", "--out", str(tmp_path / "r")]) == 130
    err = capsys.readouterr().err.strip()
    assert err.startswith("shoal-train: interrupted") and "--resume" in err and len(err.splitlines()) == 1


def test_sweep_trial_cache_follows_the_config(tmp_path):
    """A finished trial is reused only for the same resolved config (n_timesteps 256 -> 384 retrains)."""
    base = apply_overrides(load_config("ppo_union-boundary"), [a for a in TINY if "=" in a and a != "--set"]
                           + ["scenario=ismail2012", "n_envs=1", "n_timesteps=256", "eval.freq=100000000"])  # fmt: skip
    trial = {"name": "t", "overrides": [], "config": base}
    first = run_trial(trial, str(tmp_path / "t"))
    assert not first["skipped"]
    assert run_trial(trial, str(tmp_path / "t"))["skipped"]
    longer = dict(trial, config=dict(base, n_timesteps=384))
    again = run_trial(longer, str(tmp_path / "t"))
    assert not again["skipped"] and again["num_timesteps"] >= 384
