"""The results document of ``shoal-eval`` for both systems and both backends.

``results.json`` (``schema_version``, ``config``, ``rows``, ``episodes``, ``files``),
``results.csv`` and ``episodes.csv``: assembled here from the episodes of a finished grid,
whichever backend (local loop or Ray tasks) computed them, and published as one set by
:func:`~.results_io.publish_result_set`; plus the terminal table.
"""

from __future__ import annotations

import csv
import datetime as _dt
import io
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from shoal.envs.tasks.scenarios import Scenario

from .metrics import summarise
from .results_io import RESULT_FILES, publish_result_set
from .systems import SYSTEMS, System, _policy_name

#: Version of the ``results.json`` layout.
SCHEMA_VERSION = 1


def jsonable(x: Any) -> Any:
    """``x`` with numpy scalars as Python numbers, tuples as lists, keys as strings and
    non-finite floats as ``None`` (JSON has no NaN)."""
    if isinstance(x, dict):
        return {str(k): jsonable(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [jsonable(v) for v in x]
    if isinstance(x, bool) or x is None or isinstance(x, str | int):
        return x
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if hasattr(x, "item"):  # numpy scalar
        return jsonable(x.item())
    return str(x)


def csv_text(rows: list[dict[str, Any]]) -> str:
    """CSV text of ``rows``: the columns are every key in first-seen order, a missing or
    ``None`` value is an empty cell."""
    buf = io.StringIO()
    if rows:
        fields = list(dict.fromkeys(k for r in rows for k in r))
        writer = csv.DictWriter(buf, fieldnames=fields, lineterminator="\n")
        writer.writeheader()
        for r in rows:
            writer.writerow({k: ("" if v is None else v) for k, v in r.items()})
    return buf.getvalue()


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
    """Publish ``results.csv`` (rows), ``episodes.csv``, the figures and ``results.json`` into
    ``out_dir`` as one set (:func:`~.results_io.publish_result_set`: ``results.json`` last, with the
    SHA-256 of the other files under ``sha256``). ``results["files"]`` comes in holding the figures
    where the backend drew them (a staging folder, the Ray task cache) and goes out holding the
    published paths, the three result files first. On an ``OSError`` the previous set is left intact
    and :class:`~.results_io.ResultsNotWritten` says where the computed episodes were saved."""
    figures = [Path(f) for f in results["files"]]
    results["files"] = [str(out_dir / n) for n in RESULT_FILES] + [str(out_dir / f.name) for f in figures]
    csvs = {"results.csv": csv_text(jsonable(results["rows"])),
            "episodes.csv": csv_text(jsonable(results["episodes"]))}  # fmt: skip
    publish_result_set(out_dir, results, csvs, lambda r: json.dumps(jsonable(r), indent=2, allow_nan=False) + "\n",
                       figures)  # fmt: skip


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
