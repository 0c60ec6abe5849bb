"""Evaluation of policies on scenarios: metrics, confidence intervals, files, a table.

Python::

    from shoal.baselines.evaluate import run
    res = run(["ismail2012", "ismail2012-current"], ["adaptive", "pd"], episodes=5, out="results")

Command line (console script ``shoal-eval``, or ``python -m shoal.baselines.evaluate``)::

    shoal-eval --scenario ismail2012,ismail2012-noise --policy adaptive --policy pd \\
        --episodes 5 --seed 0 --set duration=30 --out results/

Episode ``e`` of every (scenario, policy) pair uses seed ``seed + e``, so policies meet
the same initial jitter, model mismatch draw, current and noise streams. Everything is
validated (scenario names, policy names, override keys and values) before anything is
simulated. Files in ``out`` (each written atomically):

* ``results.json``: ``schema_version`` (:data:`SCHEMA_VERSION`), ``config`` (arguments,
  the resolved scenario of each name, metric units), ``rows`` (one per scenario x policy:
  ``scenario``, ``policy``, ``n_episodes`` and ``<metric>_mean``, ``<metric>_ci95``, the
  half width of the 95 % Student-t interval, for every metric of
  :mod:`shoal.baselines.metrics`), ``episodes`` (per episode: ``scenario``, ``policy``,
  ``episode``, ``seed``, ``diverged``, ``wall_s`` and every metric), ``files``;
  ``nan`` is written as ``null``;
* ``results.csv`` (the rows) and ``episodes.csv`` (the episodes);
* with plots, ``<scenario>__<policy>__{trajectories3d,projections,timeseries}.png`` of the
  first episode of each pair (both names made file-name safe by
  :func:`~.results_io.safe_name`, so nothing lands outside ``out``).

``out`` is checked (a writable folder) and locked before the first episode
(:func:`~.results_io.output_folder`: a second process on it fails); the three result
files are published as one set (:func:`~.results_io.publish`, ``results.json`` last with
the SHA-256 of the CSVs under ``sha256``). If writing fails, the computed episodes are
saved to a fallback file under the system's temporary folder and the
:class:`ResultsNotWritten` error names it (its ``results`` attribute holds them too).
(:func:`~.results_io.verify_result_set` checks that the files of a folder belong together.)
Trained policies whose files would be unpickled need the opt-ins of :mod:`.trust`
(``--trust-pickle``, ``--trust-checkpoint``).
"""

from __future__ import annotations

import argparse
import contextlib
import csv
import datetime as _dt
import io
import json
import math
import os
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from shoal.envs.fileio import atomic_write_text
from shoal.envs.tasks.scenarios import Scenario

from .metrics import summarise
from .results_io import (
    FolderLocked,
    ResultsNotWritten,
    output_folder,
    publish_result_set,
)
from .rollout import POLICIES, rollout  # noqa: F401 - rollout re-exported (the AUV episode is in .systems)
from .systems import (  # noqa: F401 - re-exported: the grid pieces callers know from here
    EPISODE_KEYS,
    FIXED_FIELDS,
    SYSTEMS,
    TABLE_COLUMNS,
    System,
    _fmt_episode,
    _or_na,
    _policy_name,
    check_grid_arguments,
    evaluate_episode,
    plot_files,
    resolve,
    system_of,
)
from .trust import KINDS as TRUST_KINDS
from .trust import trusting

#: Version of the ``results.json`` layout.
SCHEMA_VERSION = 1

#: Evaluation backends of ``shoal-eval --backend`` (``ray``: :mod:`shoal.baselines.ray_backend`).
BACKENDS: tuple[str, ...] = ("local", "ray")

def _jsonable(x: Any) -> Any:
    if isinstance(x, dict):
        return {str(k): _jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_jsonable(v) for v in x]
    if isinstance(x, bool) or x is None or isinstance(x, str | int):
        return x
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if hasattr(x, "item"):  # numpy scalar
        return _jsonable(x.item())
    return str(x)


def _write_atomic(path: Path, text: str) -> None:
    atomic_write_text(path, text)


def _csv_text(rows: list[dict[str, Any]]) -> str:
    buf = io.StringIO()
    if rows:
        writer = csv.DictWriter(buf, fieldnames=list(rows[0]), lineterminator="\n")
        writer.writeheader()
        for r in rows:
            writer.writerow({k: ("" if v is None else v) for k, v in r.items()})
    return buf.getvalue()


def run(
    scenario: str | Scenario | Sequence[str | Scenario] = "ismail2012",
    policy: Any = "adaptive",
    episodes: int = 1,
    seed: int = 0,
    overrides: dict[str, Any] | None = None,
    out: str | os.PathLike | None = None,
    plots: bool = True,
    progress: bool = True,
) -> dict[str, Any]:
    """Evaluate every policy on every scenario for ``episodes`` seeds (see the module
    docstring for the result layout and the files written into ``out``; ``out=None``
    writes nothing). The system (multi-AUV or UVMS) comes from :func:`~.systems.system_of`."""
    check_grid_arguments(episodes, seed)
    system_of(scenario).resolve(scenario, policy, overrides)  # every name and value checked before the folder
    with contextlib.ExitStack() as stack:
        if out is not None:
            stack.enter_context(output_folder(out, "shoal-eval"))
        return _run_locked(scenario, policy, episodes, seed, overrides, out, plots, progress)


def _run_locked(scenario, policy, episodes, seed, overrides, out, plots, progress) -> dict[str, Any]:
    """The one grid loop of both systems (the Ray backend runs the same episodes as tasks)."""
    system = system_of(scenario)
    scenarios, policies = system.resolve(scenario, policy, overrides)
    out_dir = None if out is None else Path(out)
    files: list[str] = []
    per_episode: list[dict[str, Any]] = []
    total = len(scenarios) * len(policies) * episodes
    done = 0
    for sc in scenarios:
        for pol in policies:
            pname = _policy_name(pol)
            for e in range(episodes):
                want_plot = plots and out_dir is not None and e == 0
                entry, rec = system.episode(sc, pol, e, seed + e, record=want_plot)
                per_episode.append(entry)
                done += 1
                if progress:
                    print(f"[{done}/{total}] {sc.name} {pname} seed={seed + e}: {system.describe(entry)} "
                          f"({entry['wall_s']:.1f} s)", file=sys.stderr, flush=True)  # fmt: skip
                if want_plot:
                    try:
                        files += system.plot(rec, sc, pname, out_dir)
                    except OSError as exc:  # a full disk costs the figure, not the episodes
                        print(f"shoal-eval: warning: the plots of {sc.name} x {pname} were not written: {exc}",
                              file=sys.stderr, flush=True)  # fmt: skip
    return assemble_results(
        scenarios, policies, episodes, seed, overrides, out_dir, plots, per_episode, files, system
    )  # fmt: skip


def assemble_results(
    scenarios: list[Scenario],
    policies: list[Any],
    episodes: int,
    seed: int,
    overrides: dict[str, Any] | None,
    out_dir: Path | None,
    plots: bool,
    per_episode: list[dict[str, Any]],
    files: list[str],
    system: System | None = None,
) -> dict[str, Any]:
    """Rows, config and files of a finished grid (``per_episode`` in scenario, policy,
    episode order); writes ``results.json``, ``results.csv`` and ``episodes.csv`` into
    ``out_dir`` unless it is ``None``. Shared by the local and the Ray backend, for both systems."""
    system = SYSTEMS["auv"] if system is None else system
    rows: list[dict[str, Any]] = []
    for sc in scenarios:
        for pol in policies:
            pname = _policy_name(pol)
            metrics_list = [{k: v for k, v in ep.items() if k in system.metrics} for ep in per_episode
                            if ep["scenario"] == sc.name and ep["policy"] == pname]  # fmt: skip
            rows.append(summary_row(sc.name, pname, episodes, metrics_list, system.metrics))
    extra = {} if system.name == "auv" else {"system": system.name}
    return results_document(
        [sc.name for sc in scenarios], [_policy_name(p) for p in policies], episodes, seed, overrides, out_dir,
        plots, system.metrics, {sc.name: sc.to_dict() for sc in scenarios}, rows, per_episode, files, **extra,
    )  # fmt: skip


def summary_row(
    scenario: str, policy: str, episodes: int, metrics_list: list[dict[str, Any]], metrics: dict[str, str]
) -> dict[str, Any]:
    """One results row: ``<metric>_mean`` and ``<metric>_ci95`` over the episodes of a pair."""
    summary = summarise(metrics_list)
    row: dict[str, Any] = {"scenario": scenario, "policy": policy, "n_episodes": episodes}
    for k in metrics:
        row[f"{k}_mean"] = summary[k]["mean"]
        row[f"{k}_ci95"] = summary[k]["ci95"]
    return row


def results_document(
    scenarios: list[str],
    policies: list[str],
    episodes: int,
    seed: int,
    overrides: dict[str, Any] | None,
    out_dir: Path | None,
    plots: bool,
    metrics: dict[str, str],
    scenario_configs: dict[str, Any],
    rows: list[dict[str, Any]],
    per_episode: list[dict[str, Any]],
    files: list[str],
    **config_extra: Any,
) -> dict[str, Any]:
    """The results mapping of the module docstring (``schema_version``, ``config``, ``rows``,
    ``episodes``, ``files``), written by :func:`write_result_files` unless ``out_dir`` is
    ``None``; ``config_extra`` goes first into ``config`` (e.g. ``system="uvms"``)."""
    config = {
        **config_extra,
        "scenarios": scenarios,
        "policies": policies,
        "episodes": episodes,
        "seed": seed,
        "seeds": list(range(seed, seed + episodes)),
        "overrides": dict(overrides or {}),
        "out": None if out_dir is None else str(out_dir),
        "plots": bool(plots),
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "metric_units": dict(metrics),
        "scenario_configs": scenario_configs,
    }
    results: dict[str, Any] = {
        "schema_version": SCHEMA_VERSION,
        "config": config,
        "rows": rows,
        "episodes": per_episode,
        "files": files,
    }
    if out_dir is not None:
        write_result_files(results, out_dir)
    return results


def write_result_files(results: dict[str, Any], out_dir: Path) -> None:
    """Publish ``results.csv`` (rows), ``episodes.csv`` and ``results.json`` into ``out_dir``
    as one set (:func:`~.results_io.publish_result_set`: ``results.json`` last, with the
    SHA-256 of the CSVs under ``sha256``), and list them first in ``results["files"]``
    (before the plots). On an ``OSError`` the previous set is left intact and
    :class:`~.results_io.ResultsNotWritten` says where the computed episodes were saved."""
    names = ("results.json", "results.csv", "episodes.csv")
    results["files"] = [str(out_dir / n) for n in names] + list(results["files"])
    csvs = {"results.csv": _csv_text(_jsonable(results["rows"])),
            "episodes.csv": _csv_text(_jsonable(results["episodes"]))}  # fmt: skip
    publish_result_set(out_dir, results, csvs, lambda r: json.dumps(_jsonable(r), indent=2, allow_nan=False) + "\n")


def format_rows(
    rows: Sequence[dict[str, Any]], columns: Sequence[tuple[str, str, str]], hide_zero_ci: bool = False
) -> str:
    """A fixed-width table, one line per row: scenario, policy, episodes and, for each
    ``(key, header, format)`` column, ``mean±ci95`` (the mean alone without an interval,
    or with a zero one when ``hide_zero_ci``)."""
    header = ["scenario", "policy", "n", *[h for _, h, _ in columns]]
    lines = []
    for row in rows:
        cells = [row["scenario"], row["policy"], str(row["n_episodes"])]
        for key, _, fmt in columns:
            m, ci = row[f"{key}_mean"], row[f"{key}_ci95"]
            if m is None or (isinstance(m, float) and math.isnan(m)):
                cells.append("n/a")  # undefined for this row (e.g. max_dV of a policy without a Lyapunov function)
            elif ci is None or (isinstance(ci, float) and math.isnan(ci)) or (hide_zero_ci and ci == 0):
                cells.append(format(m, fmt))
            else:
                cells.append(f"{format(m, fmt)}±{format(ci, fmt)}")
        lines.append(cells)
    widths = [max(len(header[i]), *(len(c[i]) for c in lines)) for i in range(len(header))]
    fmt_line = "  ".join(f"{{:<{w}}}" for w in widths)
    out = [fmt_line.format(*header), fmt_line.format(*("-" * w for w in widths))]
    out += [fmt_line.format(*c) for c in lines]
    return "\n".join(out)


def format_table(results: dict[str, Any]) -> str:
    """One line per (policy, scenario): ``mean +- ci95`` (``mean`` alone with one episode)."""
    system = SYSTEMS[results.get("config", {}).get("system", "auv")]
    return format_rows(results["rows"], system.columns, hide_zero_ci=system.name != "auv")


def _listing() -> str:
    return "\n".join(line for system in SYSTEMS.values() for line in system.listing())


def _parse_sets(items: Sequence[str]) -> dict[str, str]:
    out: dict[str, str] = {}
    for item in items:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ValueError(f"--set: expected key=value, got {item!r}")
        out[key.strip()] = value.strip()
    return out


def main(argv: Sequence[str] | None = None) -> int:
    """``shoal-eval``: evaluate policies on scenarios and print a table."""
    parser = argparse.ArgumentParser(
        prog="shoal-eval", description="Evaluate controllers on the shoal multi-AUV scenarios."
    )
    parser.add_argument("--scenario", action="append", help="scenario name(s); repeatable or comma-separated "
                        "(default ismail2012)")  # fmt: skip
    parser.add_argument("--policy", action="append", help=f"policy name(s) out of {list(POLICIES)}, "
                        "residual-ppo, sb3:RUN_DIR or rllib:CHECKPOINT; repeatable or comma-separated "
                        "(default adaptive)")  # fmt: skip
    parser.add_argument("--episodes", type=int, default=1, help="episodes per pair (default 1)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the first episode (default 0)")
    parser.add_argument("--out", default="results/", help="output folder (default results/)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a scenario field (repeatable), e.g. --set duration=30")  # fmt: skip
    parser.add_argument("--list", action="store_true", help="list scenarios and policies, then exit")
    parser.add_argument("--no-plots", action="store_true", help="do not write PNG figures")
    parser.add_argument("--quiet", action="store_true", help="no per-episode progress on stderr")
    parser.add_argument("--backend", default="local", help="local (default): this process; ray: one Ray task "
                        "per episode, results kept per task under OUT/tasks/ (needs the ray extra)")  # fmt: skip
    parser.add_argument("--address", help="Ray cluster address for --backend ray (default: a local Ray "
                        "started for the run)")  # fmt: skip
    parser.add_argument("--num-cpus", type=int, help="CPUs of the local Ray started for --backend ray "
                        "(default: all)")  # fmt: skip
    parser.add_argument("--trust-pickle", action="store_true", help="allow reading the pickled *vecnormalize.pkl "
                        "of sb3: folders written by an older shoal (pickles can run code; convert them once with "
                        "python -m shoal.baselines.sb3_files instead)")  # fmt: skip
    parser.add_argument("--trust-checkpoint", action="store_true", help="allow loading rllib: checkpoints, which "
                        "RLlib reads with pickle (they can run code): only for checkpoints you trust")  # fmt: skip
    args = parser.parse_args(None if argv is None else list(argv))
    if args.list:
        print(_listing())
        return 0
    if args.backend not in BACKENDS:
        parser.error(f"--backend: unknown backend {args.backend!r}; known backends: {list(BACKENDS)}")
    if args.backend == "local" and (args.address is not None or args.num_cpus is not None):
        parser.error("--address and --num-cpus apply to --backend ray only")
    try:
        kwargs: dict[str, Any] = dict(
            scenario=args.scenario or "ismail2012",
            policy=args.policy or "adaptive",
            episodes=args.episodes,
            seed=args.seed,
            overrides=_parse_sets(args.set),
            out=args.out,
            plots=not args.no_plots,
            progress=not args.quiet,
        )
        trust = [k for k in TRUST_KINDS if getattr(args, f"trust_{k}")]
        with trusting(*trust):
            if args.backend == "ray":
                from .ray_backend import run as run_ray

                results = run_ray(**kwargs, address=args.address, num_cpus=args.num_cpus)
            else:
                results = run(**kwargs)
    except (ValueError, ImportError) as exc:  # bad input (OutputFolderError, UntrustedFile included)
        parser.error(str(exc))
    except ResultsNotWritten as exc:  # the numbers were computed: show them, then say what was not saved
        print(format_table(exc.results))
        print(f"shoal-eval: error: {exc}", file=sys.stderr)
        return 1
    except FolderLocked as exc:
        print(f"shoal-eval: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print(f"shoal-eval: interrupted; no result files were written to {args.out} (figures of finished pairs "
              "may be there; a Ray run keeps its finished tasks under OUT/tasks)", file=sys.stderr)  # fmt: skip
        return 130
    except RuntimeError as exc:  # GridError of the Ray backend: some tasks failed, the others are kept
        if args.backend != "ray":
            raise
        print(f"shoal-eval: error: {exc}", file=sys.stderr)
        return 1
    print(format_table(results))
    print(f"results written to {args.out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
