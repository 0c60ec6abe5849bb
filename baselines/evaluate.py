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
(:func:`~.results_io.output_folder`: a second process on it fails); a folder that already holds
a result set is refused unless ``overwrite`` (:func:`~.results_io.check_result_set_absent`), and
then the figures of the old set that the new one lacks are removed after it is published. The
figures are drawn into a hidden staging folder, and the three result files and the figures are
published as one set (:func:`~.results_io.publish`, ``results.json`` last with the SHA-256 of
the others under ``sha256``): an interrupted run leaves ``out`` as it was. If writing fails, the
computed episodes are saved to a fallback file under the system's temporary folder and the
:class:`ResultsNotWritten` error names it (its ``results`` attribute holds them too).
(:func:`~.results_io.verify_result_set` checks that the files of a folder belong together.)
Trained policies whose files would be unpickled need the opt-ins of :mod:`.trust`
(``--trust-pickle``, ``--trust-checkpoint``).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import shutil
import sys
import tempfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from shoal.envs.tasks.scenarios import Scenario

from .results import (  # noqa: F401 - re-exported: the results document callers know from here
    SCHEMA_VERSION,
    assemble_results,
    format_rows,
    format_table,
    results_document,
    summary_row,
    write_result_files,
)
from .results_io import (
    FolderLocked,
    ResultsNotWritten,
    check_result_set_absent,
    output_folder,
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
    check_batch,
    check_grid_arguments,
    evaluate_episode,
    evaluate_episodes,
    plot_files,
    resolve,
    run_episodes,
    system_of,
)
from .trust import KINDS as TRUST_KINDS
from .trust import trusting

#: Evaluation backends of ``shoal-eval --backend`` (``ray``: :mod:`shoal.baselines.ray_backend`).
BACKENDS: tuple[str, ...] = ("local", "ray")


def run(
    scenario: str | Scenario | Sequence[str | Scenario] = "ismail2012",
    policy: Any = "adaptive",
    episodes: int = 1,
    seed: int = 0,
    overrides: dict[str, Any] | None = None,
    out: str | os.PathLike | None = None,
    plots: bool = True,
    progress: bool = True,
    batch: int = 1,
    overwrite: bool = False,
) -> dict[str, Any]:
    """Evaluate every policy on every scenario for ``episodes`` seeds (see the module
    docstring for the result layout and the files written into ``out``; ``out=None``
    writes nothing; a result set already in ``out`` needs ``overwrite``). The system
    (multi-AUV or UVMS) comes from :func:`~.systems.system_of`.

    ``batch``: episodes of a (scenario, policy) pair stepped together as one batched
    world (:func:`~.systems.evaluate_episodes`; the multi-AUV system, the UVMS one runs
    them one by one). Every number but ``wall_s`` is the same for any ``batch`` (tested
    bit for bit); ``wall_s`` is then the batch's time divided by its episodes."""
    check_grid_arguments(episodes, seed)
    check_batch(batch)
    system_of(scenario).resolve(scenario, policy, overrides)  # every name and value checked before the folder
    with contextlib.ExitStack() as stack:
        figures = None
        if out is not None:
            stack.enter_context(output_folder(out, "shoal-eval"))
            check_result_set_absent(out, overwrite)
            if plots:
                figures = Path(tempfile.mkdtemp(prefix=".publish-", dir=out))  # published with the set, else removed
                stack.callback(shutil.rmtree, figures, True)
        return _run_locked(scenario, policy, episodes, seed, overrides, out, plots, progress, batch, figures)


def _run_locked(scenario, policy, episodes, seed, overrides, out, plots, progress, batch=1,
                figures: Path | None = None) -> dict[str, Any]:  # fmt: skip
    """The one grid loop of both systems (the Ray backend runs the same episodes as tasks); the figures
    are drawn into ``figures`` (a staging folder in ``out``) and published with the result files."""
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
            for first in range(0, episodes, batch):
                chunk = list(range(first, min(first + batch, episodes)))
                want_plot = plots and out_dir is not None and first == 0
                results = run_episodes(system, sc, pol, chunk, [seed + e for e in chunk], record=want_plot)
                for e, (entry, _) in zip(chunk, results, strict=True):
                    per_episode.append(entry)
                    done += 1
                    if progress:
                        print(f"[{done}/{total}] {sc.name} {pname} seed={seed + e}: {system.describe(entry)} "
                              f"({entry['wall_s']:.1f} s)", file=sys.stderr, flush=True)  # fmt: skip
                rec = results[0][1]
                if want_plot:
                    try:
                        files += system.plot(rec, sc, pname, figures)
                    except OSError as exc:  # a full disk costs the figure, not the episodes
                        print(f"shoal-eval: warning: the plots of {sc.name} x {pname} were not written: {exc}",
                              file=sys.stderr, flush=True)  # fmt: skip
    return assemble_results(
        scenarios, policies, episodes, seed, overrides, out_dir, plots, per_episode, files, system
    )  # fmt: skip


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
        prog="shoal-eval", description="Evaluate controllers on the shoal scenarios (multi-AUV and UVMS; --list "
        "shows them and their policies)."
    )
    parser.add_argument("--scenario", action="append", help="scenario name(s); repeatable or comma-separated "
                        "(default ismail2012)")  # fmt: skip
    parser.add_argument("--policy", action="append", help=f"policy name(s) out of {list(POLICIES)}, the shipped "
                        "residual-ppo and residual-ppo-cbf, sb3:RUN_DIR or rllib:CHECKPOINT, or for the uvms-* "
                        "scenarios the uvms-* policies of --list; repeatable or comma-separated "
                        "(default adaptive, uvms-adaptive for uvms-*)")  # fmt: skip
    parser.add_argument("--episodes", type=int, default=1, help="episodes per pair (default 1)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the first episode (default 0)")
    parser.add_argument("--out", default="results/", help="output folder (default results/)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="override a scenario field (repeatable), e.g. --set duration=30")  # fmt: skip
    parser.add_argument("--batch", type=int, default=1, help="episodes of a scenario x policy pair stepped as one "
                        "batched world (default 1; the numbers are the same for any batch, only faster)")  # fmt: skip
    parser.add_argument("--list", action="store_true", help="list scenarios and policies, then exit")
    parser.add_argument("--no-plots", action="store_true", help="do not write PNG figures")
    parser.add_argument("--overwrite", action="store_true", help="replace the result set already in --out (refused "
                        "without it)")  # fmt: skip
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
    if args.batch < 1:
        parser.error(f"--batch: must be a positive integer, got {args.batch}")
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
            batch=args.batch,
            overwrite=args.overwrite,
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
        print(f"shoal-eval: interrupted; nothing of the result set was written to {args.out} (a Ray run keeps its "
              "finished tasks under OUT/tasks)", file=sys.stderr)  # fmt: skip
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
