"""Each shipped residual-PPO model (multi-AUV and UVMS), its evaluation log and its RESULTS.md tell one story:
the model's recorded step count is the best evaluation of the log, and RESULTS.md states
that run's steps, evaluations and best step (no file is unpickled here)."""

from __future__ import annotations

import json
import re
import zipfile

import numpy as np
import pytest
import yaml

from shoal.baselines.sb3_policy import model_file, shipped_dir
from shoal.baselines.uvms_policy import UVMS_SHIPPED, resolve_trained_policy
from shoal.envs.training_envs import training_env

NAMES = ["residual-ppo", "residual-ppo-cbf", *UVMS_SHIPPED]


@pytest.fixture(params=NAMES)
def folder(request):
    return resolve_trained_policy(request.param) if request.param in UVMS_SHIPPED else shipped_dir(request.param)


def _slots(folder) -> int:
    """Policy slots per evaluation episode: the vehicles of a multi-AUV scenario, 1 for the UVMS."""
    config = yaml.safe_load((folder / "config.yaml").read_text())
    return training_env(config.get("env")).slots(config["scenario"])


def _model_steps(folder) -> int:
    with zipfile.ZipFile(model_file(folder)) as zf:
        return int(json.loads(zf.read("data"))["num_timesteps"])


def _log(folder):
    with np.load(folder / "evaluations.npz", allow_pickle=False) as data:
        return data["timesteps"].astype(int), data["results"].astype(float)


def _number(folder, pattern: str) -> int:
    match = re.search(pattern, (folder / "RESULTS.md").read_text())
    assert match, f"RESULTS.md has no line matching {pattern!r}"
    return int(match.group(1).replace(",", ""))


def test_model_is_the_best_evaluation_or_the_stated_snapshot(folder):
    """``best_model.zip``: the best evaluation of the log; ``model.zip``: a kept snapshot
    (``keep_checkpoints``) that RESULTS.md names, selected after the run, within the run's stated steps."""
    steps, results = _log(folder)
    assert steps.ndim == 1 and results.shape[0] == len(steps) and np.all(np.diff(steps) > 0)
    best = int(np.argmax(results.mean(axis=1)))  # EvalCallback keeps the first strict maximum
    if model_file(folder).name == "best_model.zip":
        assert steps[best] == _model_steps(folder)
    else:
        trained = _number(folder, r"trained: ([\d,]+) agent-steps")  # the final snapshot may follow the last evaluation
        assert _number(folder, r"selected snapshot: ([\d,]+) agent-steps") == _model_steps(folder) <= trained
        assert yaml.safe_load((folder / "config.yaml").read_text())["keep_checkpoints"] is True


def test_log_uses_the_configured_evaluation_episodes(folder):
    config = yaml.safe_load((folder / "config.yaml").read_text())
    _, results = _log(folder)
    assert results.shape[1] == int(config["eval"]["episodes"]) * _slots(folder)
    assert int(config["eval"]["episodes"]) >= 8  # selection on more than a handful of episodes


def test_results_md_states_the_same_run(folder):
    steps, results = _log(folder)
    assert _number(folder, r"best model: ([\d,]+) agent-steps") == steps[int(np.argmax(results.mean(axis=1)))]
    assert _number(folder, r"evaluations: (\d+) ") == len(steps)
    total = _number(folder, r"trained: ([\d,]+) agent-steps")
    assert steps[-1] <= total < steps[-1] + int(yaml.safe_load((folder / "config.yaml").read_text())["eval"]["freq"])
    assert _number(folder, r"(\d+) evaluation episodes per point") * _slots(folder) == results.shape[1]


def test_training_curve_data_is_shipped(folder):
    rows = (folder / "training_curve.csv").read_text().splitlines()
    assert rows[0].startswith("step,") and len(rows) > 10
    last_step = int(rows[-1].split(",")[0])
    assert last_step >= _model_steps(folder)
