"""The systems of the evaluation grid: the multi-AUV one and the UVMS one, behind one interface.

:data:`SYSTEMS` is the small table :func:`shoal.baselines.evaluate.run` (and the Ray backend)
pick a grid's system from (:func:`system_of`: the system whose registry owns every scenario
name). Each :class:`System` says how to build its grid (``resolve``: every name, override and
policy validated before anything runs), run one episode (``episode``: the same numbers on every
backend for the same seed), describe and plot it, and which metrics and table columns it
reports. The multi-AUV pieces are here; the UVMS ones in :mod:`.uvms_rollout` and :mod:`.uvms_eval`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from shoal.envs.tasks.randomization import describe_randomization
from shoal.envs.tasks.scenarios import SCENARIOS, Scenario, auv_scenario, list_scenarios, scenario_system

from . import uvms_rollout
from .metrics import METRICS, episode_metrics
from .results_io import safe_name
from .rollout import POLICIES, check_policy, policy_fingerprint, rollouts
from .uvms_eval import TABLE_COLUMNS as UVMS_TABLE_COLUMNS
from .uvms_eval import UVMS_METRICS
from .uvms_policy import trained_policy_fingerprint

__all__ = ["EPISODE_KEYS", "SYSTEMS", "TABLE_COLUMNS", "System", "auv_listing", "check_grid_arguments",
           "evaluate_episode", "evaluate_episodes", "plot_files", "resolve", "run_episodes", "system_of"]  # fmt: skip

#: Columns of the printed table: (metric, header, format).
TABLE_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("success", "success", ".2f"),
    ("time_to_slot", "t_slot[s]", ".2f"),
    ("fraction_on_boundary", "on_bnd", ".3f"),
    ("final_potential", "P_final", ".3g"),
    ("rms_potential", "P_rms", ".3g"),
    ("region_error", "region_err[s]", ".3g"),
    ("control_energy", "energy", ".4g"),
    ("peak_force", "peak_tau", ".3g"),
    ("min_separation", "min_sep[m]", ".3f"),
    ("collision_steps", "coll_steps", ".3g"),
    ("collided", "coll_episodes", ".2f"),
    ("obstacle_collision_steps", "obst_coll", ".3g"),
    ("filter_active_fraction", "filt_on", ".3f"),
    ("filter_change_max", "filt_dtau[N]", ".3g"),
    ("max_lyapunov_increase", "max_dV", ".2g"),
)

#: Scenario fields that ``--set`` may not change (the name keys results and file names).
FIXED_FIELDS: tuple[str, ...] = ("name",)


def _names(value: str | Scenario | Sequence[str | Scenario] | None, default: str) -> list:
    """A list of names from a name, a comma-separated string or a sequence (deduplicated)."""
    if value is None:
        value = [default]
    if isinstance(value, str | Scenario):
        value = [value]
    out: list = []
    for v in value:
        parts = [v] if isinstance(v, Scenario) else [p.strip() for p in str(v).split(",")]
        for p in parts:
            if (isinstance(p, Scenario) or p) and p not in out:
                out.append(p)
    if not out:
        raise ValueError(f"no names given (e.g. {default!r})")
    return out


def resolve(scenario: Any, policy: Any, overrides: dict[str, Any] | None = None) -> tuple[list[Scenario], list[Any]]:
    """Validate and resolve the grid: scenarios (with ``overrides`` applied) and policies.

    Raises ``ValueError`` listing the valid scenario names, policy names or scenario fields.
    """
    fixed = sorted(set(overrides or {}) & set(FIXED_FIELDS))
    if fixed:
        raise ValueError(f"--set {fixed[0]}: the scenario's {fixed[0]} cannot be overridden (it names the results)")
    scen_names = _names(scenario, "ismail2012")
    unknown = [s for s in scen_names if isinstance(s, str) and s not in SCENARIOS]
    if unknown:
        raise ValueError(f"unknown multi-AUV scenario(s) {unknown}; known: {list_scenarios('multi-auv')}")
    policies = policy if isinstance(policy, list | tuple) else [policy]
    policies = [p for q in policies for p in (_names(q, "adaptive") if isinstance(q, str) else [q])]
    if not policies:
        raise ValueError(f"no policy given; known policies: {list(POLICIES)}")
    for p in policies:
        check_policy(p)
    scenarios = [auv_scenario(s, **(overrides or {})) for s in scen_names]
    return scenarios, policies


def _policy_name(policy: Any) -> str:
    return policy if isinstance(policy, str) else str(getattr(policy, "name", type(policy).__name__))



def _fmt_episode(m: dict[str, Any]) -> str:
    t = m["time_to_slot"]
    return (
        f"success={m['success']} t_slot={'-' if math.isnan(t) else f'{t:.2f}s'} "
        f"P_final={m['final_potential']:.3g} min_sep={m['min_separation']:.3f}m "
        f"max_dV={_or_na(m['max_lyapunov_increase'], '.2g')}"
    )


def _or_na(value: Any, fmt: str) -> str:
    return "n/a" if value is None or (isinstance(value, float) and math.isnan(value)) else format(value, fmt)



def check_grid_arguments(episodes: Any, seed: Any) -> None:
    """``ValueError`` unless ``episodes`` is a positive and ``seed`` a non-negative integer."""
    if not isinstance(episodes, int) or isinstance(episodes, bool) or episodes < 1:
        raise ValueError(f"episodes: must be a positive integer, got {episodes!r}")
    if episodes > 2**32:
        raise ValueError(f"episodes: at most 2**32 (one seed each, seeds are 32-bit), got {episodes}")
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0 or seed + episodes > 2**32:
        raise ValueError(f"seed: must be an integer in [0, 2**32 - episodes] = [0, {2**32 - episodes}], got {seed!r}")




#: Keys of an episode entry that are not metrics.
EPISODE_KEYS: tuple[str, ...] = ("scenario", "policy", "episode", "seed", "diverged", "wall_s")


def evaluate_episode(
    sc: Scenario, policy: Any, episode: int, seed: int, record: bool = False
) -> tuple[dict[str, Any], dict[str, Any]]:
    """One episode of the grid: ``(entry, rec)``, the ``episodes`` entry of ``results.json``
    (:data:`EPISODE_KEYS` and every metric) and the rollout's record. Every backend
    (local, Ray) calls this or :func:`evaluate_episodes`, so the numbers are the same for
    the same seed."""
    return evaluate_episodes(sc, policy, [episode], [seed], record)[0]


def evaluate_episodes(
    sc: Scenario, policy: Any, episodes: Sequence[int], seeds: Sequence[int], record: bool = False
) -> list[tuple[dict[str, Any], dict[str, Any]]]:
    """Episodes ``episodes`` (seeds ``seeds``) of one scenario and policy stepped as one
    batched world (:func:`~.rollout.rollouts`): the ``(entry, rec)`` of each, equal to
    :func:`evaluate_episode`'s except ``wall_s``, which is the batch's wall-clock time
    divided by its episodes."""
    if len(episodes) != len(seeds):
        raise ValueError(f"evaluate_episodes: {len(episodes)} episodes for {len(seeds)} seeds")
    t0 = time.perf_counter()
    recs = rollouts(sc, policy, list(seeds), record=record)
    out = []
    for episode, seed, rec in zip(episodes, seeds, recs, strict=True):
        m = episode_metrics(rec, sc.settle_tolerance, sc.safety_distance)
        if rec["diverged"]:
            m["success"] = False
        entry = {"scenario": sc.name, "policy": _policy_name(policy), "episode": episode, "seed": seed,
                 "diverged": rec["diverged"], "wall_s": 0.0, **m}  # fmt: skip
        out.append((entry, rec))
    wall = round((time.perf_counter() - t0) / len(out), 3)
    for entry, _ in out:
        entry["wall_s"] = wall
    return out


def run_episodes(
    system: System, sc: Any, policy: Any, episodes: Sequence[int], seeds: Sequence[int], record: bool = False
) -> list[tuple[dict[str, Any], dict[str, Any]]]:
    """Episodes of one (scenario, policy) pair of ``system``: batched where the system can
    (:attr:`System.episodes`), else one by one."""
    if system.episodes is not None:
        return system.episodes(sc, policy, episodes, seeds, record)
    return [system.episode(sc, policy, e, s, record=record) for e, s in zip(episodes, seeds, strict=True)]


def check_batch(batch: Any) -> int:
    """``batch`` (episodes stepped as one world) as a positive integer, else ``ValueError``."""
    if isinstance(batch, bool) or not isinstance(batch, int) or batch < 1:
        raise ValueError(f"batch: must be a positive integer, got {batch!r}")
    return batch


def plot_files(rec: dict[str, Any], sc: Scenario, pname: str, out_dir: Path) -> list[str]:
    """The three PNGs of a pair's first episode (paths as strings)."""
    from .plots import plot_episode

    return [str(p) for p in plot_episode(rec, sc, out_dir, prefix=f"{safe_name(sc.name)}__{safe_name(pname)}__")]



#: Disturbance fields of a scenario and their nominal values (shown by ``--list``).
_DISTURBANCES: dict[str, Any] = {
    "model_mismatch": 0.0,
    "current": "none",
    "saturation": False,
    "sensor_noise": 0.0,
    "thruster_fault": "none",
    "initial_position_noise": 0.0,
    "plant_randomization": None,
}



def auv_listing() -> list[str]:
    """Lines of ``shoal-eval --list`` for the multi-AUV scenarios and policies."""
    lines = ["scenarios:"]
    for name in list_scenarios("multi-auv"):
        sc = SCENARIOS[name]
        dist = {k: getattr(sc, k) for k in _DISTURBANCES if getattr(sc, k) != _DISTURBANCES[k]}
        extra = f" [disturbances: {', '.join(f'{k}={v}' for k, v in dist.items())}]" if dist else ""
        lines.append(f"  {name}: {sc.description}{extra}")
        drawn = describe_randomization(sc)
        lines.append("    randomises: " + ("; ".join(drawn) if drawn else "nothing (deterministic)"))
    lines.append("policies:")
    lines.append("  adaptive: adaptive union-of-boundaries law of Ismail 2012 [A 19]-[A 25]")
    lines.append("  pd: PD toward the slot with nominal restoring-force compensation")
    lines.append("  oracle: computed-torque slot tracking with the plant's true parameters")
    lines.append("  zero: no force")
    lines.append("  residual-ppo: shipped residual PPO on the adaptive law, trained on ismail2012-disturbed "
                 "(train extra)")  # fmt: skip
    lines.append("  residual-ppo-cbf: shipped residual PPO trained with the CBF safety filter in the loop; "
                 "evaluate it with --set safety_filter=cbf (train extra)")  # fmt: skip
    lines.append("  sb3:RUN_DIR: a shoal-train run folder (train extra)")
    lines.append("  rllib:CHECKPOINT: an RLlib shoal-train run folder or checkpoint (ray extra)")
    return lines


@dataclass(frozen=True)
class System:
    """One system of the evaluation: how to build its grid, run and describe an episode, plot it,
    and which metrics and table columns it reports. Both backends (local, Ray) run every system."""

    name: str
    owns: Callable[[Any], bool]
    resolve: Callable[..., tuple[list[Any], list[Any]]]
    episode: Callable[..., tuple[dict[str, Any], dict[str, Any]]]
    plot: Callable[..., list[str]]
    describe: Callable[[dict[str, Any]], str]
    metrics: dict[str, str]
    columns: tuple[tuple[str, str, str], ...]
    listing: Callable[[], list[str]]
    #: ``policy -> SHA-256`` of the files a trained policy is loaded from (``None`` for analytic ones): part of
    #: the key of cached (Ray) results.
    fingerprint: Callable[[Any], str | None]
    #: ``(sc, policy, episodes, seeds, record) -> [(entry, rec)]``: several episodes as one
    #: batched world, identical to ``episode`` per episode (``None``: one by one).
    episodes: Callable[..., list[tuple[dict[str, Any], dict[str, Any]]]] | None = None


def _system(scenario: Any) -> str | None:
    """The registry's system of a scenario or name (:func:`~shoal.envs.tasks.scenarios.scenario_system`);
    ``None`` for an unknown one."""
    try:
        return scenario_system(scenario)
    except ValueError:
        return None


#: The systems ``shoal-eval`` evaluates (:func:`system_of` picks one per grid from the registry's
#: :func:`~shoal.envs.tasks.scenarios.scenario_system`).
SYSTEMS: dict[str, System] = {
    "auv": System("auv", lambda s: _system(s) == "multi-auv", resolve, evaluate_episode,
                  plot_files, _fmt_episode, METRICS, TABLE_COLUMNS, auv_listing, policy_fingerprint, evaluate_episodes),
    "uvms": System("uvms", lambda s: _system(s) == "uvms", uvms_rollout.resolve, uvms_rollout.evaluate_episode,
                   uvms_rollout.plot_files,
                   uvms_rollout.format_episode, UVMS_METRICS, UVMS_TABLE_COLUMNS, uvms_rollout.listing,
                   trained_policy_fingerprint, uvms_rollout.evaluate_episodes),
}  # fmt: skip


def system_of(scenario: Any) -> System:
    """The one system that owns every scenario of a grid; ``ValueError`` for unknown or mixed names."""
    if scenario is None:
        return SYSTEMS["auv"]
    names = [scenario] if isinstance(scenario, str) or not isinstance(scenario, Sequence) else list(scenario)
    names = [p for v in names for p in ([v] if not isinstance(v, str) else [x.strip() for x in v.split(",")]) if p]
    owners = [(n, [s for s in SYSTEMS.values() if s.owns(n)]) for n in names]
    unknown = [n for n, o in owners if not o]
    if unknown:
        raise ValueError(f"unknown scenario(s) {unknown}; known scenarios: {list_scenarios()}")
    found = {o[0].name for _, o in owners}
    if len(found) > 1:
        raise ValueError(f"scenarios of different systems {sorted(found)} cannot be mixed in one run: {names}")
    return SYSTEMS[found.pop() if found else "auv"]
