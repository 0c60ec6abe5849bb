"""Paired comparison of two ``shoal-eval`` result sets run on the same seeds.

``python -m shoal.baselines.paired WITH WITHOUT [--metric region_error]`` reads the
``results.json`` of two output folders (e.g. with and without ``--set safety_filter=cbf``)
and, per policy, pairs their episodes by (scenario, policy, seed)::

    python -m shoal.baselines.paired runs/acc/disturbed_cbf runs/acc/disturbed_none

For the metric (region error by default) it prints the mean per-episode relative change
``(x_with - x_without) / x_without`` with its 95 % Student-t half width, its range, the
share of episodes above +5 %, and the relative change of the means; for ``success`` the
two rates and the discordant pairs with the exact McNemar p-value; for the collision
counts the episodes with one in each set and the 95 % Wilson interval of that share.
Only episodes present in both sets are compared (their number is printed); the relative
change leaves out pairs without finite values or with a zero baseline (e.g. the time to
slot of an episode that never settled), and says how many.
"""

from __future__ import annotations

import argparse
import json
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from .metrics import mean_ci


def wilson_interval(k: int, n: int, z: float = 1.959963984540054) -> tuple[float, float]:
    """95 % Wilson score interval of a share ``k / n`` (``n >= 1``)."""
    if n < 1 or not 0 <= k <= n:
        raise ValueError(f"wilson_interval: need 0 <= k <= n and n >= 1, got k={k}, n={n}")
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return max(0.0, centre - half), min(1.0, centre + half)


#: What every episode of a (multi-AUV) result set must hold for the comparison, and its type.
EPISODE_FIELDS: dict[str, type] = {"scenario": str, "policy": str, "seed": int, "success": bool, "collision_steps": int}
#: Keys of an episode that identify it; not metrics.
IDENTITY = ("scenario", "policy", "episode", "seed")


def load_episodes(folder: str | Path) -> dict[tuple[str, str, int], dict[str, Any]]:
    """The episodes of ``folder/results.json`` keyed by (scenario, policy, seed); ``ValueError`` naming
    the file and the episode for anything that is not a multi-AUV ``shoal-eval`` episode (a missing or
    mistyped :data:`EPISODE_FIELDS` entry, e.g. ``"success": "false"``, a negative collision count, the
    same episode twice)."""
    path = Path(folder) / "results.json"
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise ValueError(f"{path}: not a shoal-eval results file ({exc})") from None
    episodes = data.get("episodes") if isinstance(data, dict) else None
    if not isinstance(episodes, list):
        raise ValueError(f"{path}: not a shoal-eval results file (no list of episodes)")
    out: dict[tuple[str, str, int], dict[str, Any]] = {}
    for i, e in enumerate(episodes):
        if not isinstance(e, dict):
            raise ValueError(f"{path}: episode {i} is not a mapping")
        for key, kind in EPISODE_FIELDS.items():
            v = e.get(key)
            if not (isinstance(v, bool) if kind is bool else isinstance(v, kind) and not isinstance(v, bool)):
                raise ValueError(f"{path}: episode {i}: {key} must be of type {kind.__name__}, got {v!r} "
                                 "(paired compares multi-AUV result sets)")  # fmt: skip
        if e["collision_steps"] < 0:
            raise ValueError(f"{path}: episode {i}: collision_steps must be >= 0, got {e['collision_steps']}")
        key3 = (e["scenario"], e["policy"], e["seed"])
        if key3 in out:
            raise ValueError(f"{path}: episode {key3} appears twice")
        out[key3] = e
    return out


def compare(with_: dict, without: dict, metric: str = "region_error") -> list[dict[str, Any]]:
    """Per (scenario, policy) present in both sets: the paired statistics of the module docstring."""
    if metric in IDENTITY:
        raise ValueError(f"--metric {metric!r}: identifies an episode, it is not a metric")
    pairs = sorted({k[:2] for k in with_} & {k[:2] for k in without})
    out = []
    for scenario, policy in pairs:
        seeds = sorted(k[2] for k in with_ if k[:2] == (scenario, policy) and k in without)
        if not seeds:  # the same scenario and policy, but run on other seeds
            continue
        a = [with_[(scenario, policy, s)] for s in seeds]
        b = [without[(scenario, policy, s)] for s in seeds]
        if any(metric not in e for e in (*a, *b)):
            raise ValueError(f"unknown metric {metric!r}; the episodes have {sorted(a[0])}")
        xa, xb = (_values(eps, metric) for eps in (a, b))
        defined = np.isfinite(xa) & np.isfinite(xb) & (xb != 0)
        rel = (xa[defined] - xb[defined]) / xb[defined]
        sa = np.array([bool(e["success"]) for e in a])
        sb = np.array([bool(e["success"]) for e in b])
        lost, gained = int((~sa & sb).sum()), int((sa & ~sb).sum())
        p = stats.binomtest(min(lost, gained), lost + gained).pvalue if lost + gained else 1.0
        coll = [int(sum(e["collision_steps"] > 0 for e in eps)) for eps in (a, b)]
        ci = mean_ci(rel) if rel.size else {"mean": math.nan, "ci95": math.nan}
        some = bool(rel.size)
        out.append({
            "scenario": scenario, "policy": policy, "n": len(seeds), "metric": metric,
            "relative_mean": ci["mean"], "relative_ci95": ci["ci95"],
            "relative_min": float(np.min(rel)) if some else math.nan,
            "relative_max": float(np.max(rel)) if some else math.nan,
            "n_relative": int(defined.sum()),
            "share_above_5pct": float(np.mean(rel > 0.05)) if some else math.nan,
            "ratio_of_means": float(xa[defined].mean() / xb[defined].mean() - 1) if some else math.nan,
            "success_with": float(sa.mean()), "success_without": float(sb.mean()),
            "success_lost": lost, "success_gained": gained, "mcnemar_p": float(p),
            "collided_with": coll[0], "collided_without": coll[1],
            "collided_with_wilson95": wilson_interval(coll[0], len(seeds)),
        })  # fmt: skip
    return out


def _values(episodes: list[dict[str, Any]], metric: str) -> np.ndarray:
    """The metric of each episode as floats (``None``, e.g. the time to slot of an episode
    that never settled, is ``nan``); ``ValueError`` for a value that is not a number."""
    try:
        return np.array([np.nan if e[metric] is None else float(e[metric]) for e in episodes])
    except (TypeError, ValueError) as exc:
        raise ValueError(f"metric {metric!r}: not a number in every episode ({exc})") from None


def format_comparison(row: dict[str, Any]) -> str:
    lo, hi = row["collided_with_wilson95"]
    missing = row["n"] - row["n_relative"]
    if not row["n_relative"]:
        change = "undefined (no pair with finite values and a nonzero baseline)"
    else:
        change = (
            f"{100 * row['relative_mean']:+.2f} % +/- {100 * row['relative_ci95']:.2f} % per episode "
            f"({100 * row['relative_min']:+.1f} % .. {100 * row['relative_max']:+.1f} %, "
            f"{100 * row['share_above_5pct']:.1f} % of episodes above +5 %), ratio of the means "
            f"{100 * row['ratio_of_means']:+.2f} %"
        )
        if missing:
            change += f" (over {row['n_relative']} pairs; {missing} without finite values or with a zero baseline)"
    return (
        f"{row['scenario']} {row['policy']} (n = {row['n']} paired): {row['metric']} {change}; "
        f"success {row['success_with']:.3f} vs {row['success_without']:.3f} "
        f"(lost {row['success_lost']}, gained {row['success_gained']}, exact McNemar p = {row['mcnemar_p']:.3g}); "
        f"episodes with a collision {row['collided_with']} vs {row['collided_without']} "
        f"(first set: 95 % Wilson [{lo:.4f}, {hi:.4f}])"
    )


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m shoal.baselines.paired", description=__doc__.splitlines()[0])
    parser.add_argument("with_", metavar="WITH", help="results folder of the treated runs (e.g. with the filter)")
    parser.add_argument("without", metavar="WITHOUT", help="results folder of the baseline runs, same seeds")
    parser.add_argument("--metric", default="region_error", help="metric compared per episode (default region_error)")
    args = parser.parse_args(None if argv is None else list(argv))
    try:
        rows = compare(load_episodes(args.with_), load_episodes(args.without), args.metric)
    except ValueError as exc:
        parser.error(str(exc))
    if not rows:
        parser.error("the two result sets share no episode (the same scenario, policy and seed)")
    for row in rows:
        print(format_comparison(row))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
