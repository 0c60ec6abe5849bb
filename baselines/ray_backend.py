"""``shoal-eval --backend ray``: the scenario x policy x seed grid as Ray tasks.

Every episode of the grid is one Ray task that calls
:func:`~shoal.baselines.evaluate.evaluate_episode`, the function the local backend
calls, so the numbers are identical for the same seeds. The driver collects the tasks as
they finish and writes each one at once (atomically) to ``OUT/tasks/<task>.json``
(``<scenario>__<policy>__<seed>.json``); the first episode of each pair also gets its
plots at that moment. A task that raises, or whose worker dies for good (Ray retries
killed workers), loses nothing else: the finished tasks are on disk, the run ends with a
:class:`GridError` naming the failed ones, and running the same command again only runs
the tasks that have no file yet. A task file is reused only when its key matches the
current task exactly: the whole resolved scenario, the policy name, the SHA-256 of the
trained policy's files (``sb3:``, ``rllib:``, shipped; so a retrained folder is
recomputed), episode, seed and plots. ``OUT`` is checked and locked for the run
(:func:`~.results_io.output_folder`). At the end the grid is merged by
:func:`~shoal.baselines.results.assemble_results` into the same ``results.json``,
``results.csv``, ``episodes.csv`` and plots as a local run::

    from shoal.baselines.ray_backend import run
    res = run("ismail2012", ["adaptive", "pd"], episodes=8, out="results", num_cpus=2)

Ray is started for the run (``num_cpus`` CPUs, no dashboard) and shut down after it,
unless ``address`` names a running cluster (``"auto"``, ``"ray://head:10001"``), or Ray is
already initialised in this process (then it is used as it is). A Ray started here is
shut down also when the driver gets SIGTERM, SIGHUP or SIGINT (the signal becomes a
``KeyboardInterrupt`` while the session is open), so no Ray process outlives it. Workers of a remote
cluster need ``shoal`` installed, and ``out`` is written by the driver only.
Importing this module does not import Ray.
"""

from __future__ import annotations

import contextlib
import json
import os
import signal
import sys
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from shoal.envs.fileio import atomic_write_text
from shoal.envs.tasks.scenarios import Scenario

from .results import assemble_results, jsonable
from .results_io import OutputFolderError, check_result_set_absent, code_fingerprint, output_folder, safe_name
from .systems import SYSTEMS, _policy_name, check_batch, check_grid_arguments, run_episodes, system_of
from .trust import granted, trusting

#: Version of the per-task files under ``OUT/tasks``.
TASK_SCHEMA_VERSION = 2


class GridError(RuntimeError):
    """Some tasks of a grid failed; the finished ones are kept in ``OUT/tasks``."""


def import_ray():
    """``import ray`` with a clear message when the ``ray`` extra is missing."""
    try:
        import ray
    except ImportError as exc:
        raise ImportError(
            f"the Ray backend needs the ray extra: pip install -c constraints.txt -e '.[ray]' ({exc})"
        ) from exc
    return ray


@contextlib.contextmanager
def ray_session(address: str | None = None, num_cpus: int | None = None) -> Iterator[Any]:
    """Ray for the duration of a ``with`` block: the cluster at ``address``, else a local
    Ray with ``num_cpus`` CPUs (no dashboard), shut down at the end. An already
    initialised Ray is used as it is (and left running)."""
    if num_cpus is not None and (not isinstance(num_cpus, int) or num_cpus < 1):
        raise ValueError(f"num_cpus: expected a positive integer, got {num_cpus!r}")
    if address is not None and num_cpus is not None:
        raise ValueError("num_cpus applies to a local Ray only, not to a cluster given by address")
    ray = import_ray()
    if ray.is_initialized():
        yield ray
        return
    kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
    if address is None:
        kwargs["num_cpus"] = num_cpus
    with _signals_interrupt():
        # "local": always a new Ray of this process, never a cluster someone else started on this machine.
        ray.init(address="local" if address is None else address, **kwargs)
        try:
            yield ray
        finally:
            ray.shutdown()


def _interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt(f"signal {signal.Signals(signum).name}")


@contextlib.contextmanager
def _signals_interrupt() -> Iterator[None]:
    """SIGTERM and SIGHUP raise ``KeyboardInterrupt`` (like SIGINT) inside the block, so
    its ``finally`` clauses (``ray.shutdown``) run; the old handlers come back after it.
    Only in the main thread (elsewhere signals cannot be handled)."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = {s: signal.signal(s, _interrupt) for s in (signal.SIGTERM, signal.SIGHUP)}
    try:
        yield
    finally:
        for s, handler in old.items():
            signal.signal(s, handler)


@dataclass(frozen=True)
class Task:
    """One episode of the grid."""

    scenario: Any  # a multi-AUV Scenario or a UVMSScenario (both have name and to_dict)
    policy: Any
    episode: int
    seed: int
    record: bool
    #: SHA-256 of the trained policy's files (``None`` for analytic policies).
    policy_sha256: str | None = None
    #: Opt-ins of :mod:`.trust` granted by the driver, granted again in the worker.
    trust: tuple[str, ...] = field(default_factory=granted)
    #: The system of :data:`~.systems.SYSTEMS` whose ``episode`` runs the task.
    system: str = "auv"

    @property
    def policy_name(self) -> str:
        return _policy_name(self.policy)

    @property
    def filename(self) -> str:
        return f"{safe_name(self.scenario.name)}__{safe_name(self.policy_name)}__{self.seed}.json"

    def key(self) -> dict[str, Any]:
        """What identifies the task's result (compared with the key stored in its file)."""
        key = {"scenario": self.scenario.to_dict(), "policy": self.policy_name, "episode": self.episode,
               "seed": self.seed, "plots": self.record, "policy_sha256": self.policy_sha256,
               "code_sha256": code_fingerprint()}  # fmt: skip
        return json.loads(json.dumps(jsonable(key)))


def _episode_task(task: Task) -> tuple[dict[str, Any], dict[str, Any] | None]:
    """The body of a Ray task of one episode: its entry and, for a plotted episode, its record."""
    return _batch_task([task])[0]


def _batch_task(tasks: list[Task]) -> list[tuple[dict[str, Any], dict[str, Any] | None]]:
    """The body of a Ray task of several episodes of one (scenario, policy) pair, stepped
    as one batched world (:func:`~.systems.run_episodes`): per task its entry and, for a
    plotted episode, its record."""
    first = tasks[0]
    with trusting(*first.trust):
        system = SYSTEMS[first.system]
        results = run_episodes(system, first.scenario, first.policy, [t.episode for t in tasks],
                               [t.seed for t in tasks], record=any(t.record for t in tasks))  # fmt: skip
    return [(entry, rec if t.record else None) for t, (entry, rec) in zip(tasks, results, strict=True)]


def chunks(todo: Sequence[int], tasks: Sequence[Task], batch: int) -> list[list[int]]:
    """The task indices ``todo`` cut into runs of at most ``batch`` consecutive tasks of the
    same (scenario, policy) pair: the episodes one Ray task steps together."""
    out: list[list[int]] = []
    for i in todo:
        pair = (tasks[i].scenario.name, tasks[i].policy_name)
        last = out[-1] if out else None
        if last and len(last) < batch and (tasks[last[-1]].scenario.name, tasks[last[-1]].policy_name) == pair:
            last.append(i)
        else:
            out.append([i])
    return out


def _plain(x: Any) -> Any:
    """Plain JSON types (numpy scalars -> Python), keeping ``nan`` and ``inf``."""
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_plain(v) for v in x]
    if hasattr(x, "item") and not isinstance(x, str):
        return x.item()
    return x


def read_task(path: Path, task: Task) -> tuple[dict[str, Any], list[str]] | None:
    """The stored ``(entry, files)`` of ``task``, ``None`` when missing, unreadable or stale."""
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or data.get("schema_version") != TASK_SCHEMA_VERSION or data.get("key") != task.key():
        return None
    files = [str(f) for f in data.get("files", [])]
    if not all(Path(f).is_file() for f in files):
        return None
    return data["entry"], files


def write_task(path: Path, task: Task, entry: dict[str, Any], files: list[str]) -> None:
    """Write one finished task atomically (``nan`` kept as ``NaN``: read back exactly)."""
    data = {"schema_version": TASK_SCHEMA_VERSION, "key": task.key(), "entry": _plain(entry), "files": files}
    atomic_write_text(path, json.dumps(data, indent=1) + "\n")


def run_grid(
    scenario: str | Scenario | Sequence[str | Scenario] = "ismail2012",
    policy: Any = "adaptive",
    episodes: int = 1,
    seed: int = 0,
    overrides: dict[str, Any] | None = None,
    out: str | os.PathLike | None = None,
    plots: bool = True,
    progress: bool = True,
    address: str | None = None,
    num_cpus: int | None = None,
    task_cpus: float = 1.0,
    batch: int = 1,
    overwrite: bool = False,
) -> tuple[dict[str, Any], dict[str, Any]]:
    """Evaluate the grid on Ray: ``(results, stats)``, ``results`` exactly as
    :func:`shoal.baselines.evaluate.run` returns (and writes) it, ``stats`` with
    ``executed`` / ``skipped`` (task file names) and ``tasks`` (their number).

    ``batch``: up to that many episodes of one (scenario, policy) pair that still have no
    file run in one Ray task as one batched world (:func:`chunks`); each still gets its own
    task file, so a resumed run may use another ``batch`` and the files are the same.

    Raises :class:`GridError` after every task has finished or failed if any failed."""
    check_grid_arguments(episodes, seed)
    check_batch(batch)
    system_of(scenario).resolve(scenario, policy, overrides)  # every name and value checked before the folder
    with contextlib.ExitStack() as stack:
        if out is not None:
            stack.enter_context(output_folder(out, "shoal-eval --backend ray"))
            check_result_set_absent(out, overwrite)
        return _run_grid_locked(scenario, policy, episodes, seed, overrides, out, plots, progress, address, num_cpus,
                                task_cpus, batch)  # fmt: skip


def _run_grid_locked(scenario, policy, episodes, seed, overrides, out, plots, progress, address, num_cpus, task_cpus,
                     batch=1):  # fmt: skip
    system = system_of(scenario)
    scenarios, policies = system.resolve(scenario, policy, overrides)
    out_dir = None if out is None else Path(out)
    task_dir = None if out_dir is None else out_dir / "tasks"
    if task_dir is not None:
        if task_dir.exists() and not task_dir.is_dir():
            raise OutputFolderError(f"--out {out_dir}: {task_dir.name} is a file; the Ray backend keeps its tasks "
                                    "in that folder")  # fmt: skip
        task_dir.mkdir(parents=True, exist_ok=True)
    sha = {_policy_name(p): system.fingerprint(p) for p in policies}
    tasks = [Task(sc, pol, e, seed + e, plots and out_dir is not None and e == 0, sha[_policy_name(pol)],
                  system=system.name)
             for sc in scenarios for pol in policies for e in range(episodes)]  # fmt: skip
    done: dict[int, tuple[dict[str, Any], list[str]]] = {}
    if task_dir is not None:
        for i, task in enumerate(tasks):
            stored = read_task(task_dir / task.filename, task)
            if stored is not None:
                done[i] = stored
    skipped = [tasks[i].filename for i in sorted(done)]
    todo = [i for i in range(len(tasks)) if i not in done]
    executed: list[str] = []
    failed: list[tuple[str, str]] = []
    if progress and skipped:
        print(f"{len(skipped)} of {len(tasks)} tasks already done in {task_dir}", file=sys.stderr, flush=True)
    if todo:
        with ray_session(address, num_cpus) as ray:
            remote = ray.remote(num_cpus=task_cpus)(_batch_task)
            pending = {remote.remote([tasks[i] for i in chunk]): chunk for chunk in chunks(todo, tasks, batch)}
            while pending:
                ready, _ = ray.wait(list(pending), num_returns=1)
                for ref in ready:
                    chunk = pending.pop(ref)
                    try:
                        results = ray.get(ref)
                    except Exception as exc:  # a raising task or a worker that died for good
                        why = f"{type(exc).__name__}: {exc}".splitlines()[0]
                        failed += [(tasks[i].filename, why) for i in chunk]
                        continue
                    for i, (entry, rec) in zip(chunk, results, strict=True):
                        task = tasks[i]
                        # figures beside the task file (kept with it), published with the set at the end
                        figures = None if task_dir is None else task_dir / "figures" / Path(task.filename).stem
                        files = system.plot(rec, task.scenario, task.policy_name, figures) if task.record else []
                        if task_dir is not None:
                            write_task(task_dir / task.filename, task, entry, files)
                        done[i] = (entry, files)
                        executed.append(task.filename)
                        if progress:
                            head = f"[{len(done)}/{len(tasks)}] {task.scenario.name} {task.policy_name} "
                            head += f"seed={task.seed}"
                            line = f"{head}: {system.describe(entry)} ({entry['wall_s']:.1f} s)"
                            print(line, file=sys.stderr, flush=True)
    stats = {"tasks": len(tasks), "executed": executed, "skipped": skipped, "failed": failed}
    if failed:
        where = f"; the {len(done)} finished ones are kept in {task_dir}; rerun to run the rest" if task_dir else ""
        raise GridError(f"{len(failed)} of {len(tasks)} tasks failed (first: {failed[0][0]}: {failed[0][1]}){where}")
    per_episode = [done[i][0] for i in range(len(tasks))]
    files = [f for i in range(len(tasks)) for f in done[i][1]]
    results = assemble_results(
        scenarios, policies, episodes, seed, overrides, out_dir, plots, per_episode, files, system
    )  # fmt: skip
    return results, stats


def run(*args: Any, **kwargs: Any) -> dict[str, Any]:
    """:func:`run_grid` without the stats: the same dict as the local
    :func:`shoal.baselines.evaluate.run`."""
    return run_grid(*args, **kwargs)[0]
