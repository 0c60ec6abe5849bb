"""UVMS episodes of the evaluation grid: policies, the grid's scenarios and one episode.

The UVMS entry of the system table of :func:`shoal.baselines.evaluate.run` (the one grid
runner, local or on Ray): :func:`resolve` validates and builds the grid, :func:`evaluate_episodes`
runs episodes as one batched world (:func:`~shoal.envs.uvms_sim.simulate_uvms_batch`, the one loop of
:class:`~shoal.envs.uvms_world.UVMSWorld`; :func:`evaluate_episode` is one of them) and returns their
``results.json`` entries,
:func:`plot_files` writes its plots. Scenarios and ``--set`` overrides:
:mod:`shoal.envs.tasks.uvms_registry`; metrics and plots: :mod:`.uvms_eval`.

Policies (:data:`UVMS_POLICIES`; the analytic controllers of :mod:`shoal.controllers.uvms`;
the prefix ``uvms-`` may be left out, and the default policy ``adaptive`` means ``uvms-adaptive``):

* ``uvms-adaptive``: [B 30]-[B 31] with the paper's block-diagonal regressor [B 89];
* ``uvms-adaptive-coupled``: the same law with the exact coupled regressor;
* ``uvms-robust``: the adaptive-robust law [B 49]-[B 56] as printed (block-diagonal);
* ``uvms-robust-stable``: [B 54] with the stabilising sign (``robust_sign=+1``);
* ``uvms-robust-current-ff``: a documented variant, not the paper's robust simulation: the
  controller measures the current and puts it in the regressor (the dynamic compensation of
  [B 96]), the exact coupled regressor, and ``Phi_lower`` = the nominal vehicle parameters;
* ``uvms-robust-pd``, ``uvms-robust-pid`` (:data:`~.uvms_feedback.UVMS_FEEDBACK`): the printed robust law
  plus a hand-set body-frame PD (PID) residual on the measured vehicle offset
  (:class:`~.uvms_feedback.UVMSOffsetFeedback`, not from the papers: what a linear correction does);
* ``sb3:RUN_DIR`` (a ``shoal-train --env uvms --residual`` run folder) and the shipped trained
  policies of :data:`~.uvms_policy.UVMS_SHIPPED`: the scenario's law plus the trained residual
  (:class:`~.uvms_policy.UVMSTrainedPolicy`).

Disturbed scenarios (``uvms-robust-disturbed``): episode ``e`` draws its current, the
controller's nominal model and the thruster limits from ``numpy.random.default_rng(seed + e)``
(:meth:`~shoal.envs.tasks.uvms_randomization.UVMSDisturbance.draw`), then one measurement-noise
draw per step from the same generator (the law's measurement error, when ``law_sensor_noise``):
the draws an env seeded ``seed + e`` makes, so every policy meets the same episodes.
"""

from __future__ import annotations

import functools
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from shoal.envs.tasks.scenarios import list_scenarios, uvms_scenario
from shoal.envs.tasks.uvms_registry import UVMS_OVERRIDES, UVMS_SCENARIO_TABLE
from shoal.envs.tasks.uvms_scenarios import UVMSScenario, episode_scenario
from shoal.envs.uvms_sim import simulate_uvms_batch

from .results_io import safe_name
from .uvms_agent import DivergedInBatch, UVMSResidualAgent
from .uvms_eval import plot_uvms_episode, uvms_episode_metrics
from .uvms_feedback import UVMS_FEEDBACK, UVMSOffsetFeedback
from .uvms_policy import (
    UVMS_SHIPPED_ABOUT,
    UVMSTrainedPolicy,
    is_trained_policy,
    resolve_trained_policy,
    shipped_uvms,
)

__all__ = ["UVMS_POLICIES", "evaluate_episode", "evaluate_episodes", "format_episode", "listing", "plot_files",
           "resolve", "resolve_policy"]  # fmt: skip

#: Policies: name -> (controller overrides, description).
UVMS_POLICIES: dict[str, tuple[dict[str, Any], str]] = {
    "uvms-adaptive": ({"law": "adaptive", "regressor": "blockdiag"}, "[B 30]-[B 31], block-diagonal regressor [B 89]"),
    "uvms-adaptive-coupled": ({"law": "adaptive", "regressor": "coupled"}, "[B 30]-[B 31], exact coupled regressor"),
    "uvms-robust": ({"law": "robust", "regressor": "blockdiag"}, "[B 49]-[B 56] as printed (block-diagonal)"),
    "uvms-robust-stable": (
        {"law": "robust", "regressor": "blockdiag", "robust_sign": 1.0},
        "[B 49]-[B 56] with the stabilising sign of [B 54] (robust_sign=+1)",
    ),
    "uvms-robust-current-ff": (
        {"law": "robust", "regressor": "coupled", "phi_lower": "nominal", "current": "measured"},
        "[B 49]-[B 56] (printed sign), current measured in the regressor [B 96], exact coupled regressor, "
        "Phi_lower = nominal vehicle parameters",
    ),
}



def resolve_policy(name: Any) -> str:
    """Canonical policy name (``adaptive`` -> ``uvms-adaptive``; trained policies as given, their folder
    checked); ``ValueError`` listing the valid ones."""
    if is_trained_policy(name):
        resolve_trained_policy(name)
        return name
    if not isinstance(name, str):
        raise ValueError(f"UVMS scenarios take a policy name out of {list(UVMS_POLICIES)}, got {name!r}")
    full = name if name in UVMS_POLICIES or name in UVMS_FEEDBACK else f"uvms-{name}"
    if full not in UVMS_POLICIES and full not in UVMS_FEEDBACK:
        known = [*UVMS_POLICIES, *UVMS_FEEDBACK, *shipped_uvms(), "sb3:RUN_DIR"]
        raise ValueError(f"unknown UVMS policy {name!r}; known UVMS policies: {known}")
    return full


def _names(value: Any) -> list[str]:
    values = [value] if isinstance(value, str) else list(value)
    out: list[str] = []
    for v in values:
        for p in str(v).split(","):
            p = p.strip()
            if p and p not in out:
                out.append(p)
    return out


def resolve(
    scenario: Any, policy: Any, overrides: dict[str, Any] | None = None
) -> tuple[list[UVMSScenario], list[str]]:
    """Validate and build the grid (every scenario, from the one registry with ``overrides``, and every
    policy, before anything is simulated)."""
    names = _names(scenario)
    if not names:
        raise ValueError("no scenario given")
    policies = [resolve_policy(p) for q in ([policy] if isinstance(policy, str) else list(policy)) for p in _names(q)]
    if not policies:
        raise ValueError(f"no policy given; known UVMS policies: {list(UVMS_POLICIES)}")
    unknown = [n for n in names if n not in UVMS_SCENARIO_TABLE]
    if unknown:
        raise ValueError(f"unknown UVMS scenario(s) {unknown}; known: {list_scenarios('uvms')}")
    return [uvms_scenario(name, **(overrides or {})) for name in names], policies


def evaluate_episode(
    sc: UVMSScenario, policy: str, episode: int, seed: int, record: bool = False
) -> tuple[dict[str, Any], dict[str, Any]]:
    """One episode: ``(entry, rec)``, the ``results.json`` episode entry and the simulation record
    (:func:`evaluate_episodes` of one episode)."""
    return evaluate_episodes(sc, policy, [episode], [seed], record)[0]


def evaluate_episodes(
    sc: UVMSScenario, policy: str, episodes: Sequence[int], seeds: Sequence[int], record: bool = False
) -> list[tuple[dict[str, Any], dict[str, Any]]]:
    """Episodes ``episodes`` (seeds ``seeds``) of one scenario and policy stepped as one batched world
    (:func:`~shoal.envs.uvms_sim.simulate_uvms_batch`): the ``(entry, rec)`` of each, equal to those of
    one episode at a time except ``wall_s`` (the batch's wall-clock time divided by its episodes;
    tested). The policy's controller settings apply under the scenario's ``controller_overrides``; a
    disturbed scenario draws episode ``e`` from ``seeds[e]`` (module docstring). Run one by one
    instead: a scenario with ``model_mismatch > 0`` (one perturbed plant per seed, and a world has one
    plant), and a batch in which an episode diverges (so its records are the single-episode loop's)."""
    if len(episodes) != len(seeds):
        raise ValueError(f"evaluate_episodes: {len(episodes)} episodes for {len(seeds)} seeds")
    seeds = [int(s) for s in seeds]
    t0 = time.perf_counter()
    recs = _batch(sc, policy, seeds) if len(seeds) == 1 or sc.model_mismatch == 0 else None
    if recs is None:
        recs = [_simulate(sc, policy, [s])[0] for s in seeds]
    wall = round((time.perf_counter() - t0) / len(seeds), 3)
    out = []
    for episode, seed, rec in zip(episodes, seeds, recs, strict=True):
        m = uvms_episode_metrics(rec, (sc.subtask.q_min, sc.subtask.q_max))
        entry = {"scenario": sc.name, "policy": policy, "episode": episode, "seed": seed,
                 "diverged": bool(rec["summary"]["diverged"]), "wall_s": wall, **m}  # fmt: skip
        out.append((entry, rec))
    return out


def _batch(sc: UVMSScenario, policy: str, seeds: list[int]) -> list[dict[str, Any]] | None:
    """The records of ``seeds`` as one world; ``None`` when an episode of a batch of several diverged."""
    try:
        recs = _simulate(sc, policy, seeds)
    except DivergedInBatch:
        return None
    return None if len(seeds) > 1 and any(r["summary"]["diverged"] for r in recs) else recs


def _simulate(sc: UVMSScenario, policy: str, seeds: list[int]) -> list[dict[str, Any]]:
    """The records of the episodes of ``seeds`` as one world (one plant: several seeds need
    ``model_mismatch == 0``)."""
    n = len(seeds)
    mismatch = sc.model_mismatch
    # a residual policy's env core draws the episodes (the same draws) and is the world recorded
    if is_trained_policy(policy) or policy in UVMS_FEEDBACK:
        if mismatch:
            raise ValueError(f"policy {policy!r}: a residual policy's env core simulates the nominal plant; "
                             f"model_mismatch={mismatch} (a perturbed plant) is not supported for it")
        agent = _agent(policy)  # a feedback baseline corrects the printed robust law, whatever the scenario's
        agent.start(sc, seeds, UVMS_POLICIES["uvms-robust"][0] if policy in UVMS_FEEDBACK else None)
        world = agent.core.world
        return simulate_uvms_batch(world.scenario, n, world=world, advance=agent.advance)
    over = dict(UVMS_POLICIES[policy][0])
    plant = None if mismatch == 0 else sc.params.perturbed(np.random.default_rng(seeds[0]), mismatch)
    options: dict[str, Any] = {}
    run = sc
    if sc.disturbance is not None:  # the draws of envs seeded ``seeds`` (UVMSCore), in their order
        dist = sc.disturbance
        run = episode_scenario(sc, n)
        rngs = [np.random.default_rng(s) for s in seeds]
        draws = [dist.draw(rng, sc.params, run.current.duration) for rng in rngs]
        run.current.set_envs(list(range(n)), draws)
        over["tau_max"] = np.concatenate((dist.thruster_limit, np.full(sc.params.n_dof - 6, np.inf)))
        options["nominal"] = [d.nominal for d in draws]
        options["force_limit"] = np.stack([d.tau_max for d in draws])
        law = dist.law_estimator(sc.env_dt, n, sc.params.n_links)
        if law is not None:
            def measurement(world: Any) -> np.ndarray:  # the law's error, from the env's draws in its order
                return law(dist.measurement_noise(sc.params, world.state, rngs) - world.state)

            options["measurement"] = measurement
    return simulate_uvms_batch(run, n, controller_overrides=over, plant=plant, **options)


@functools.lru_cache(maxsize=4)
def _agent(name: str) -> UVMSResidualAgent:
    """The residual policy of ``name``: a feedback baseline of :data:`~.uvms_feedback.UVMS_FEEDBACK`, or a
    trained policy loaded once per process."""
    if name in UVMS_FEEDBACK:
        return UVMSOffsetFeedback(**UVMS_FEEDBACK[name][0], name=name)
    return UVMSTrainedPolicy(resolve_trained_policy(name), name=name)


def plot_files(rec: dict[str, Any], sc: UVMSScenario, pname: str, out_dir: Path) -> list[str]:
    """The two PNGs of a pair's first episode (paths as strings)."""
    return [str(p) for p in plot_uvms_episode(rec, sc, out_dir, prefix=f"{safe_name(sc.name)}__{safe_name(pname)}__")]


def format_episode(m: dict[str, Any]) -> str:
    """The progress line of one episode."""
    return (f"v_in={m['vehicle_fraction_inside']:.3f} v_in_30s={m['vehicle_fraction_inside_final']:.3f} "
            f"d_v_end={m['vehicle_final_distance']:.3f}m d_ee_end={m['ee_final_distance']:.4f}m "
            f"det_min={m['min_manipulability']:.4f} E_v={m['energy_vehicle']:.4g} "
            f"dV_max={m['lyapunov_max_increase']:.3g}")  # fmt: skip


def listing() -> list[str]:
    """Lines for ``shoal-eval --list``."""
    keys = sorted({k for v in UVMS_OVERRIDES.values() for k in v} | {"model_mismatch"})
    lines = ["uvms scenarios (--set keys: " + ", ".join(keys) + "):"]
    for name, (_, _, desc) in UVMS_SCENARIO_TABLE.items():
        lines.append(f"  {name}: {desc}")
        drawn = uvms_scenario(name).disturbance
        lines.append("    randomises: " + ("; ".join(drawn.describe()) if drawn else "nothing (deterministic)"))
    lines.append("uvms policies (for uvms-* scenarios; the uvms- prefix is optional):")
    lines += [f"  {name}: {desc}" for name, (_, desc) in UVMS_POLICIES.items()]
    lines += [f"  {name}: {desc}" for name, (_, desc) in UVMS_FEEDBACK.items()]
    lines += [f"  {name}: {UVMS_SHIPPED_ABOUT.get(name, 'shipped residual PPO')}" for name in shipped_uvms()]
    lines.append("  sb3:RUN_DIR: a shoal-train --env uvms --residual run folder (train extra)")
    return lines
