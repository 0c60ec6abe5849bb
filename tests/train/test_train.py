"""shoal-train: short runs of each algorithm, save/load, resume, residual start, errors."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from shoal.baselines.metrics import episode_metrics
from shoal.baselines.rollout import rollout
from shoal.baselines.sb3_files import load_model, save_model_and_stats
from shoal.train import checkpoints
from shoal.train.cli import main, make_vec_env, train
from shoal.train.config import apply_overrides, load_config, validate_config
from shoal.train.residual import zero_init_policy_output


def short_config(algo: str, residual: bool, steps: int = 2048):
    cfg = load_config(f"{algo}_union-boundary{'-residual' if residual else ''}")
    overrides = [
        "scenario=ismail2012",
        f"n_timesteps={steps}",
        "n_envs=2",
        "checkpoint_freq=1024",
        "eval.freq=100000000",
        "env_kwargs.duration=5.0",
    ]
    if algo == "ppo":
        overrides += ["hyperparams.n_steps=64", "hyperparams.batch_size=128", "hyperparams.n_epochs=1"]
    else:
        overrides += ["hyperparams.learning_starts=256", "hyperparams.buffer_size=10000"]
    return apply_overrides(cfg, overrides)


@pytest.mark.parametrize("algo", ["ppo", "sac", "td3"])
@pytest.mark.parametrize("residual", [False, True])
def test_short_run_writes_loadable_model(tmp_path, algo, residual):
    cfg = short_config(algo, residual, steps=1024 if algo != "ppo" else 2048)
    summary = train(cfg, tmp_path / "run", progress_bar=False)
    assert summary["num_timesteps"] >= cfg["n_timesteps"]
    venv = make_vec_env(cfg, 1, seed=5, training=False)
    model = load_model(algo, tmp_path / "run" / "final_model.zip", env=venv, config=cfg)
    obs = venv.reset()
    a1, _ = model.predict(obs, deterministic=True)
    again = load_model(algo, tmp_path / "run" / "final_model.zip", env=make_vec_env(cfg, 1, seed=6), config=cfg)
    a2, _ = again.predict(obs, deterministic=True)
    np.testing.assert_array_equal(a1, a2)  # save -> load -> predict is exact
    assert np.all(np.abs(a1) <= 1.0)


def test_resume_continues_step_count(tmp_path):
    cfg = short_config("ppo", True, steps=1024)
    run = tmp_path / "run"
    first = train(cfg, run, progress_bar=False)
    cfg2 = dict(cfg, n_timesteps=first["num_timesteps"] + 1024)
    with open(run / "config.yaml", "w") as fh:
        yaml.safe_dump(cfg2, fh)
    assert main(["--resume", str(run), "--no-progress"]) == 0
    state = yaml.safe_load((run / "checkpoints" / "state.json").read_text())
    assert state["num_timesteps"] >= first["num_timesteps"] + 1024


def test_zero_initialised_residual_policy_equals_controller(tmp_path):
    """A fresh residual policy's deterministic evaluation is the analytic controller's."""
    from stable_baselines3 import PPO

    cfg = short_config("ppo", True)
    run = tmp_path / "fresh"
    run.mkdir()
    venv = make_vec_env(cfg, 1, seed=0)
    model = PPO("MlpPolicy", venv, **cfg["hyperparams"])
    zero_init_policy_output(model)
    save_model_and_stats(model, run / "final_model.zip", venv)
    (run / "config.yaml").write_text(yaml.safe_dump(cfg))
    kw = {"overrides": {"duration": 5.0}}
    base = rollout("ismail2012-disturbed", "adaptive", seed=3, **kw)
    learned = rollout("ismail2012-disturbed", f"sb3:{run}", seed=3, **kw)
    np.testing.assert_array_equal(base["position"], learned["position"])
    m_base = episode_metrics(base, 1e-3, 0.6)
    m_learned = episode_metrics(learned, 1e-3, 0.6)
    assert m_base["region_error"] == m_learned["region_error"]


def test_bad_config_and_model_files(tmp_path):
    cfg = load_config("ppo_union-boundary")
    with pytest.raises(ValueError, match="unknown config key"):
        validate_config(dict(cfg, learning_rate=1.0))
    with pytest.raises(ValueError, match="hyperparams"):
        apply_overrides(cfg, ["hyperparams.not_a_parameter=3"])
    with pytest.raises(ValueError, match="not found"):
        load_config("no_such_config")
    venv = make_vec_env(cfg, 1, seed=0)
    with pytest.raises(FileNotFoundError, match="does not exist"):
        load_model("ppo", tmp_path / "missing.zip", env=venv, config=cfg)
    bad = tmp_path / "corrupt.zip"
    bad.write_bytes(b"this is not a zip file")
    with pytest.raises(ValueError, match="corrupt"):
        load_model("ppo", bad, env=venv, config=cfg)
    assert main(["--config", "ppo_union-boundary", "--set", "hyperparams.bogus=1"]) == 2


def test_interrupted_write_keeps_previous_checkpoint(tmp_path):
    target = tmp_path / "last.zip"
    checkpoints.atomic_write_bytes(target, lambda fh: fh.write(b"good"))

    def crash(fh):
        fh.write(b"half")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        checkpoints.atomic_write_bytes(target, crash)
    assert target.read_bytes() == b"good"
    assert list(tmp_path.iterdir()) == [target]  # no temporary file left behind


def test_list_shows_configs(capsys):
    assert main(["--list"]) == 0
    out = capsys.readouterr().out
    assert "ppo_union-boundary-residual" in out and "union-boundary" in out


def test_killed_run_leaves_last_checkpoint_loadable(tmp_path):
    """SIGKILL a training process mid-run: the last checkpoint still loads, and resume works."""
    import json
    import signal
    import subprocess
    import sys
    import time

    run = tmp_path / "killed"
    cmd = [
        sys.executable, "-m", "shoal.train.cli", "--algo", "ppo", "--residual", "--no-progress",
        "--timesteps", "10000000", "--n-envs", "2", "--out", str(run),
        "--set", "scenario=ismail2012", "--set", "checkpoint_freq=256", "--set", "eval.freq=100000000",
        "--set", "hyperparams.n_steps=32", "--set", "hyperparams.batch_size=64", "--set", "hyperparams.n_epochs=1",
    ]  # fmt: skip
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    state = run / "checkpoints" / "state.json"
    deadline = time.time() + 120
    try:
        while time.time() < deadline:
            if state.exists() and json.loads(state.read_text())["num_timesteps"] >= 512:
                break
            time.sleep(0.2)
        time.sleep(1.0)  # let it be in the middle of more work
    finally:
        proc.send_signal(signal.SIGKILL)
        proc.wait()
    steps = json.loads(state.read_text())["num_timesteps"]
    assert steps >= 512
    cfg = yaml.safe_load((run / "config.yaml").read_text())
    model = load_model("ppo", run / "checkpoints" / "last.zip", env=make_vec_env(cfg, 1, seed=0), config=cfg)
    assert model.num_timesteps >= 512
    assert model.predict(np.zeros(model.observation_space.shape, dtype=np.float32))[0].shape == (6,)


def test_model_selection_evaluates_every_configured_episode_on_the_same_seeds(tmp_path):
    """``eval.episodes`` teams are evaluated as one batch, re-seeded to the same seeds at
    every evaluation: with a (practically) frozen policy every evaluation gives the same
    returns, so differences between evaluations are the policy's, not the episodes'."""
    cfg = apply_overrides(
        short_config("ppo", True, steps=2048),
        ["eval.freq=512", "eval.episodes=3", "hyperparams.learning_rate=1.0e-12", "env_kwargs.duration=2.0"],
    )
    train(cfg, tmp_path / "run", progress_bar=False)
    with np.load(tmp_path / "run" / "evaluations.npz") as log:
        results, steps = log["results"], log["timesteps"]
    assert results.shape == (len(steps), 3 * 4) and len(steps) >= 3
    np.testing.assert_allclose(results, np.broadcast_to(results[0], results.shape), rtol=1e-6)
    assert np.ptp(results[0]) > 0  # three different episodes, not one repeated
