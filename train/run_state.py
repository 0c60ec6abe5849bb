"""A training run folder: created, refused, overwritten or resumed, and its state.

Shared by the SB3 and the RLlib trainer. A run folder is *a run* once it holds
``config.yaml`` or ``checkpoints/``. :func:`prepare` decides what happens to it:

* a new run into a folder that holds a run (or any other visible file) is refused
  (:class:`RunExists`) unless ``overwrite``; then the trainer removes the run's own
  entries (:func:`clear_run`; files shoal did not write stay) only once the new model is
  built, so a config that SB3 or RLlib refuses leaves the old run intact;
* ``resume`` needs ``checkpoints/state.json``; the config of the resumed run must be the
  stored ``config.yaml`` except for :data:`RESUMABLE` keys (:func:`check_resume`).

``checkpoints/state.json`` holds the step count of the last checkpoint and the best
evaluation so far (``best_mean_reward``, ``best_num_timesteps``), so a resumed run
replaces ``best_model`` only by a better one; ``evaluations.npz`` (SB3's layout:
``timesteps``, ``results``, ``ep_lengths``) holds every evaluation of the run, resumed or
not (:func:`append_evaluation`), written atomically and read with ``allow_pickle=False``.
"""

from __future__ import annotations

import io
import json
import math
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from shoal.baselines.metrics import mean_ci
from shoal.baselines.results_io import sha256_file
from shoal.envs.fileio import atomic_write

from .checkpoints import config_sha256

#: Entries a trainer writes into a run folder (removed by ``overwrite``).
RUN_ENTRIES = ("config.yaml", "checkpoints", "tb", "best", "final", "best_model.zip", "best_vecnormalize.npz",
               "best_vecnormalize.pkl", "final_model.zip", "final_vecnormalize.npz", "final_vecnormalize.pkl",
               "evaluations.npz", "evaluations.json", "summary.json")  # fmt: skip
#: Config keys a resume may change (everything else is fixed by the run).
RESUMABLE = ("n_timesteps",)


class RunExists(ValueError):
    """A new run was pointed at a folder that already holds one."""


def is_run(run_dir: Path) -> bool:
    return (run_dir / "config.yaml").exists() or (run_dir / "checkpoints").exists()


def precheck(run_dir: str | Path, resume: bool, overwrite: bool) -> Path:
    """What can be checked before the folder is created and locked (changes nothing)."""
    run_dir = Path(run_dir)
    if resume and overwrite:
        raise ValueError("--resume and --overwrite exclude each other")
    if run_dir.exists() and not run_dir.is_dir():
        raise ValueError(f"--out {run_dir}: is a file, not a folder")
    if resume and not (run_dir / "checkpoints" / "state.json").is_file():
        raise FileNotFoundError(f"--resume {run_dir}: no checkpoint in {run_dir / 'checkpoints'} "
                                "(not a shoal-train run folder)")  # fmt: skip
    return run_dir


def prepare(run_dir: str | Path, resume: bool, overwrite: bool) -> Path:
    """Check ``run_dir`` for a new (``resume=False``) or resumed run (``RunExists`` for a new run into a
    run without ``overwrite``); see the module docstring. Changes nothing. Call it holding the folder's
    lock, and :func:`clear_run` once the new model is built."""
    run_dir = precheck(run_dir, resume, overwrite)
    if resume:
        return run_dir
    visible = sorted(p.name for p in run_dir.iterdir() if not p.name.startswith(".")) if run_dir.is_dir() else []
    if visible and not overwrite:
        what = "a shoal-train run" if is_run(run_dir) else f"files ({', '.join(visible[:3])}...)"
        raise RunExists(f"--out {run_dir} already holds {what}; pass --resume {run_dir} to continue it, "
                        "--overwrite to replace it, or choose another --out")  # fmt: skip
    return run_dir


def clear_run(run_dir: Path) -> None:
    """Remove the entries a trainer wrote into ``run_dir`` (:data:`RUN_ENTRIES`; a symbolic link is removed,
    not followed), for ``overwrite``, once the new run's model exists."""
    for name in RUN_ENTRIES:
        p = run_dir / name
        if p.is_dir() and not p.is_symlink():
            shutil.rmtree(p)
        elif p.exists() or p.is_symlink():
            p.unlink()


def fixed_config_sha256(config: dict[str, Any]) -> str:
    """SHA-256 of a run's config without its :data:`RESUMABLE` keys (what a resume may not change)."""
    return config_sha256({k: v for k, v in config.items() if k not in RESUMABLE})


def check_checkpoint(run_dir: Path, state: dict[str, Any], stored: dict[str, Any]) -> None:
    """``ValueError`` unless ``config.yaml`` (``stored``) and ``checkpoints/last.zip`` are the ones
    ``state.json`` recorded at the last checkpoint (an edited config, or files of another save);
    checkpoints written before these records are taken as they are."""
    want = state.get("config_sha256")
    if want is not None and want != fixed_config_sha256(stored):
        raise ValueError(f"--resume {run_dir}: config.yaml was changed after the last checkpoint (it is not the "
                         "config state.json records); restore it, or start a new run with the new config")  # fmt: skip
    want = state.get("model_sha256")
    last = Path(run_dir) / "checkpoints" / "last.zip"
    if want is not None and last.is_file() and want != sha256_file(last):
        raise ValueError(f"--resume {run_dir}: checkpoints/last.zip is not the model state.json records (a crash "
                         "between the two writes, or a file from elsewhere)")  # fmt: skip


def check_resume(stored: dict[str, Any], config: dict[str, Any], steps_done: int) -> None:
    """``ValueError`` unless ``config`` differs from the run's ``stored`` config only in
    :data:`RESUMABLE` keys, and asks for more steps than ``steps_done``."""
    changed = sorted(k for k in set(stored) | set(config) if k not in RESUMABLE and stored.get(k) != config.get(k))
    if changed:
        k = changed[0]
        raise ValueError(f"--resume: {k} cannot change on resume (the run has {k}={stored.get(k)!r}, asked for "
                         f"{config.get(k)!r}); only {list(RESUMABLE)} may (--timesteps); start a new run "
                         "with another --out")  # fmt: skip
    if int(config["n_timesteps"]) <= steps_done:
        raise ValueError(f"--resume: the run already has {steps_done} steps; --timesteps must be larger "
                         f"(got {config['n_timesteps']})")  # fmt: skip


def read_state(run_dir: Path) -> dict[str, Any]:
    """``checkpoints/state.json`` (``{}`` when missing)."""
    path = Path(run_dir) / "checkpoints" / "state.json"
    try:
        state = json.loads(path.read_text())
    except FileNotFoundError:
        return {}
    except (OSError, ValueError) as exc:
        raise ValueError(f"run state {path} is corrupt: {exc}") from None
    if not isinstance(state, dict):
        raise ValueError(f"run state {path} is corrupt: not a mapping")
    return state


def best_of(state: dict[str, Any]) -> float:
    """The best mean evaluation return recorded in ``state`` (``-inf`` when none)."""
    best = state.get("best_mean_reward")
    return -math.inf if best is None else float(best)


def recover_best(run_dir: Path, state: dict[str, Any]) -> None:
    """For a run written before the state held its best score: take the best mean of its
    evaluation log, so a resume does not replace ``best_model`` with a worse model."""
    if "best_mean_reward" in state:
        return
    log = read_evaluations(run_dir)
    if log["results"].size:
        means = log["results"].mean(axis=1)
        k = int(np.argmax(means))
        state["best_mean_reward"], state["best_num_timesteps"] = float(means[k]), int(log["timesteps"][k])


def read_evaluations(run_dir: Path) -> dict[str, np.ndarray]:
    """The evaluation log ``evaluations.npz`` (empty arrays when missing)."""
    path = Path(run_dir) / "evaluations.npz"
    if not path.is_file():
        return {"timesteps": np.zeros(0, dtype=np.int64), "results": np.zeros((0, 0)), "ep_lengths": np.zeros((0, 0))}
    try:
        with np.load(path, allow_pickle=False) as data:
            return {k: data[k] for k in ("timesteps", "results", "ep_lengths")}
    except Exception as exc:
        raise ValueError(f"evaluation log {path} is corrupt: {exc}") from None


def append_evaluation(run_dir: Path, step: int, returns: list[float], lengths: list[int]) -> dict[str, np.ndarray]:
    """Append one evaluation to ``evaluations.npz`` (atomically); returns the whole log."""
    log = read_evaluations(run_dir)
    n = len(returns)
    results, lengths_arr = log["results"], log["ep_lengths"]
    if results.size and results.shape[1] != n:
        raise ValueError(f"evaluation log {run_dir / 'evaluations.npz'}: {results.shape[1]} episodes per evaluation, "
                         f"this one has {n}")  # fmt: skip
    log = {"timesteps": np.append(log["timesteps"], int(step)),
           "results": np.vstack([results.reshape(-1, n), np.asarray(returns, dtype=float)[None]]),
           "ep_lengths": np.vstack([lengths_arr.reshape(-1, n), np.asarray(lengths, dtype=float)[None]])}  # fmt: skip
    buf = io.BytesIO()
    np.savez(buf, **log)
    atomic_write(Path(run_dir) / "evaluations.npz", lambda fh: fh.write(buf.getvalue()))
    return log


def evaluation_line(step: int, returns: list[float], best: float, best_step: int | None) -> str:
    """The log line of one evaluation: step, mean with its 95 % interval, the best so far."""
    stats = mean_ci(list(map(float, returns)))
    ci = stats["ci95"]
    ci_text = "" if not math.isfinite(ci) else f" +- {ci:.3g}"
    best_text = "none" if not math.isfinite(best) else f"{best:.4g} (step {best_step})"
    return (f"eval step {step}: mean return {stats['mean']:.4g}{ci_text} (95 % CI, {len(returns)} episodes); "
            f"best {best_text}")  # fmt: skip
