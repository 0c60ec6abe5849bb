"""``shoal-train --backend ray --sweep FILE.yaml``: a grid of training runs on Ray Tune.

A sweep file names a base config (an SB3 or RLlib config, shipped name or path; its
``backend`` key picks the trainer, SB3 without one), overrides for every trial and a
grid of dotted keys; the trials are the cartesian product of the grid::

    config: ppo_union-boundary
    set:                        # optional, applied to every trial
      - n_timesteps=200000
      - scenario=ismail2012
    grid:                       # dotted key -> list of values
      seed: [0, 1, 2]
      hyperparams.learning_rate: [0.0003, 0.0001]
    cpus_per_trial: 1           # optional (default 1)
    max_concurrent_trials: 4    # optional (default: as many as the cluster holds)

Every trial's config is built and validated before Ray starts. Trial ``k`` trains into
``OUT/trials/<k>-<key=value,...>`` (a normal run folder: ``shoal-eval --policy
sb3:...`` or ``rllib:...`` evaluates it) and reports its ``summary.json``; a trial
whose folder already has a ``summary.json`` of the same resolved config (its
``config_sha256``, the SHA-256 of the whole config) is not trained again, so rerunning a
sweep after a failure only runs the missing trials, and a trial whose config changed
(say ``n_timesteps``) is trained again from scratch in its folder. ``OUT`` is locked for
the sweep (a second sweep on it fails), each trial folder for its trial. ``OUT/sweep.json`` and ``OUT/sweep.csv``
list every trial (its overrides and summary); Tune's own files are under ``OUT/tune``.
"""

from __future__ import annotations

import itertools
import json
import re
from pathlib import Path
from typing import Any

import yaml

from shoal.baselines.results import csv_text
from shoal.baselines.results_io import output_folder
from shoal.envs.fileio import atomic_write_text

from . import rllib_backend, sb3_trainer
from .backends import apply_any_overrides, backend_of, load_any_config
from .checkpoints import config_sha256

SWEEP_KEYS = ("config", "set", "grid", "cpus_per_trial", "max_concurrent_trials")


def _fmt(value: Any) -> str:
    return json.dumps(value) if not isinstance(value, str) else value


def load_sweep(path: str | Path) -> dict[str, Any]:
    """Read and validate a sweep file: returns ``base`` (the loaded base config),
    ``backend``, ``trials`` (list of ``{"name", "overrides", "config"}``),
    ``cpus_per_trial`` and ``max_concurrent_trials``. Raises ``ValueError``."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"sweep file {path} does not exist")
    try:
        spec = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:
        raise ValueError(f"sweep file {path}: not valid YAML: {exc}") from exc
    if not isinstance(spec, dict):
        raise ValueError(f"sweep file {path}: expected a mapping with keys {list(SWEEP_KEYS)}")
    unknown = sorted(set(spec) - set(SWEEP_KEYS))
    if unknown:
        raise ValueError(f"sweep file {path}: unknown key(s) {unknown}; valid keys: {list(SWEEP_KEYS)}")
    if "config" not in spec or "grid" not in spec:
        raise ValueError(f"sweep file {path}: needs 'config' (base config) and 'grid' (key -> list of values)")
    common = spec.get("set") or []
    if not isinstance(common, list) or not all(isinstance(s, str) and "=" in s for s in common):
        raise ValueError(f"sweep file {path}: 'set' must be a list of key=value strings, got {common!r}")
    grid = spec["grid"]
    if not isinstance(grid, dict) or not grid:
        raise ValueError(f"sweep file {path}: 'grid' must be a non-empty mapping key -> list of values")
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            raise ValueError(f"sweep file {path}: grid.{key} must be a non-empty list, got {values!r}")
    cpus = spec.get("cpus_per_trial", 1)
    if not isinstance(cpus, int | float) or isinstance(cpus, bool) or cpus <= 0:
        raise ValueError(f"sweep file {path}: cpus_per_trial must be a positive number, got {cpus!r}")
    concurrent = spec.get("max_concurrent_trials")
    if concurrent is not None and (not isinstance(concurrent, int) or concurrent < 1):
        raise ValueError(f"sweep file {path}: max_concurrent_trials must be a positive integer, got {concurrent!r}")
    base = load_any_config(str(spec["config"]))
    backend = backend_of(base)
    trials = []
    for k, combo in enumerate(itertools.product(*grid.values())):
        pairs = [f"{key}={_fmt(v)}" for key, v in zip(grid, combo, strict=True)]
        try:
            config = apply_any_overrides(base, [*common, *pairs])
        except ValueError as exc:
            raise ValueError(f"sweep file {path}: trial {k} ({', '.join(pairs)}): {exc}") from exc
        name = f"{k:03d}-" + re.sub(r"[^A-Za-z0-9._=,+-]", "_", ",".join(pairs))[:100]
        trials.append({"name": name, "overrides": [*common, *pairs], "config": config})
    return {"base": base, "backend": backend, "trials": trials, "cpus_per_trial": cpus,
            "max_concurrent_trials": concurrent}  # fmt: skip


def run_trial(trial: dict[str, Any], run_dir: str) -> dict[str, Any]:
    """Train one trial into ``run_dir``, or read its ``summary.json`` when it is done with
    the same config (else the folder's old run is replaced)."""
    config = trial["config"]
    summary_file = Path(run_dir) / "summary.json"
    try:
        done = json.loads(summary_file.read_text())
    except (OSError, ValueError):
        done = None
    if isinstance(done, dict) and done.get("config_sha256") == config_sha256(config):
        return dict(done, skipped=True)
    if backend_of(config) == "rllib":
        summary = rllib_backend.train(config, run_dir, overwrite=True)
    else:
        summary = sb3_trainer.train(config, run_dir, progress_bar=False, overwrite=True)
    return dict(summary, skipped=False)


def _trainable(params: dict[str, Any]) -> None:
    from ray import tune

    trial = params["trial"]
    summary = run_trial(trial, str(Path(params["out"]) / "trials" / trial["name"]))
    tune.report({k: v for k, v in summary.items() if isinstance(v, int | float | bool)})


def run_sweep(
    sweep_file: str | Path,
    out: str | Path,
    address: str | None = None,
    num_cpus: int | None = None,
) -> dict[str, Any]:
    """Run every trial of ``sweep_file`` on Ray Tune; returns (and writes as
    ``OUT/sweep.json``) ``{"sweep_file", "backend", "trials": [{name, overrides,
    run_dir, error, <summary>}]}``. Raises ``RuntimeError`` after all trials if any failed."""
    sweep = load_sweep(sweep_file)
    out = Path(out).resolve()
    with output_folder(out, "shoal-train --sweep"):
        rows = _run_tune(sweep, out, address, num_cpus)
        result = {"sweep_file": str(sweep_file), "backend": sweep["backend"], "trials": rows}
        atomic_write_text(out / "sweep.json", json.dumps(result, indent=2) + "\n")
        atomic_write_text(out / "sweep.csv", csv_text(rows))
    failed = [r["name"] for r in rows if r["error"]]
    if failed:
        raise RuntimeError(f"{len(failed)} of {len(rows)} trials failed ({failed}); finished trials are kept in "
                           f"{out / 'trials'}, rerun the sweep to run only the rest")  # fmt: skip
    return result


def _run_tune(sweep: dict[str, Any], out: Path, address: str | None, num_cpus: int | None) -> list[dict[str, Any]]:
    """The trials of ``sweep`` as a Ray Tune grid; one row per trial (its summary or error)."""
    from shoal.baselines.ray_backend import ray_session

    with ray_session(address, num_cpus):
        from ray import tune

        trainable = tune.with_resources(_trainable, {"cpu": sweep["cpus_per_trial"]})
        tuner = tune.Tuner(
            trainable,
            param_space={"trial": tune.grid_search(sweep["trials"]), "out": str(out)},
            tune_config=tune.TuneConfig(max_concurrent_trials=sweep["max_concurrent_trials"]),
            run_config=tune.RunConfig(storage_path=str(out / "tune"), name="sweep", verbose=0),
        )
        grid = tuner.fit()
        by_name: dict[str, Any] = {}
        for res in grid:
            name = res.config["trial"]["name"]
            by_name[name] = {"error": None if res.error is None else str(res.error).splitlines()[0],
                             **(res.metrics or {})}  # fmt: skip
    keep = ("num_timesteps", "wall_clock_s", "iterations", "best_mean_reward", "skipped")
    rows = []
    for trial in sweep["trials"]:
        got = by_name.get(trial["name"], {"error": "not run"})
        rows.append({"name": trial["name"], "overrides": " ".join(trial["overrides"]),
                     "run_dir": str(out / "trials" / trial["name"]), "error": got.get("error"),
                     **{k: got[k] for k in keep if k in got}})  # fmt: skip
    return rows
