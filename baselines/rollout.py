"""One evaluation episode: a named (or given) policy in :class:`MultiAUVWorld` (one env).

The loop is the world's own ``step``; nothing here integrates dynamics. Per control
instant ``t_k = k dt`` (``k = 0 .. max_steps - 1``) it records the true state before the
step and the force applied over ``[t_k, t_k + dt)``::

    rec = rollout("ismail2012", "adaptive", seed=0)
    rec["union"].shape   # (T, N)

Policies: ``"adaptive"``, ``"pd"``, ``"oracle"`` (:func:`~shoal.controllers.make_controller`)
and ``"zero"`` (no force), or any object with the controller interface
``reset(batch_shape, nominal=...)`` and ``__call__(state, reference, t) -> tau (1, N, 6)``.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from shoal.controllers.adaptive_boundary import lyapunov_value
from shoal.controllers.base import Controller
from shoal.controllers.registry import CONTROLLERS, make_controller
from shoal.envs.tasks.scenarios import Scenario, auv_scenario
from shoal.envs.world import MultiAUVWorld

Array = NDArray[np.float64]


class ZeroController(Controller):
    """No force at all (vehicles drift under restoring forces and currents)."""

    name = "zero"

    def compute(self, state, reference, t) -> Array:
        return np.zeros((*state.batch_shape, 6))


#: Policy names accepted by :func:`rollout` and the evaluation CLI.
POLICIES: tuple[str, ...] = (*sorted(CONTROLLERS), "zero")


def check_policy(policy: Any) -> None:
    """Raise ``ValueError`` listing the known policies for an unknown policy name.

    Besides the analytic ``POLICIES``, ``sb3:RUN_DIR`` (a ``shoal-train`` run folder) and
    the shipped trained policies (:data:`~.sb3_policy.SHIPPED`) are accepted, and
    ``rllib:CHECKPOINT`` (an RLlib ``shoal-train`` run folder or checkpoint)."""
    if isinstance(policy, str) and policy.startswith("rllib:"):
        from .rllib_policy import resolve_checkpoint

        resolve_checkpoint(policy)
    elif isinstance(policy, str) and policy not in POLICIES:
        from .sb3_policy import SHIPPED, read_policy_config, resolve_policy_dir

        folder = resolve_policy_dir(policy)
        if folder is None:
            known = [*POLICIES, *SHIPPED, "sb3:RUN_DIR", "rllib:CHECKPOINT"]
            raise ValueError(f"unknown policy {policy!r}; known policies: {known}")
        env = read_policy_config(folder, policy).get("env", "union-boundary")
        if env != "union-boundary":
            raise ValueError(f"policy {policy!r}: trained on env {env!r}, not on the multi-AUV union-boundary env; "
                             "evaluate it on a scenario of its system (e.g. uvms-robust-disturbed)")  # fmt: skip


def policy_fingerprint(policy: Any) -> str | None:
    """SHA-256 of the files a trained policy (``sb3:``, ``rllib:``, shipped) is loaded from,
    ``None`` for analytic policies and policy objects: the content key of cached results."""
    if isinstance(policy, str) and policy.startswith("rllib:"):
        from .rllib_policy import checkpoint_fingerprint

        return checkpoint_fingerprint(policy)
    if isinstance(policy, str) and policy not in POLICIES:
        from .sb3_policy import policy_fingerprint as sb3_fingerprint
        from .sb3_policy import resolve_policy_dir

        folder = resolve_policy_dir(policy)
        return None if folder is None else sb3_fingerprint(folder)
    return None


def make_policy(
    policy: Any, scenario: Scenario, world: MultiAUVWorld, seed: int | list[int | None] | None = None
) -> tuple[Any, str]:
    """The policy object and its name, reset for ``world``'s episodes (``seed``: the
    episode's seed, or the list of seeds of a batched world, handed to ``attach``)."""
    check_policy(policy)
    if isinstance(policy, str) and policy.startswith("rllib:"):
        from .rllib_policy import RLlibPolicy

        policy = RLlibPolicy(policy[len("rllib:") :], name=policy)
    elif isinstance(policy, str) and policy not in POLICIES:
        from .sb3_policy import SB3Policy, resolve_policy_dir

        policy = SB3Policy(resolve_policy_dir(policy), name=policy)
    if isinstance(policy, str):
        name = policy
        ctrl = ZeroController() if name == "zero" else make_controller(name, scenario, world.plant)
        # The oracle knows the true model; the others get the episode's nominal model.
        ctrl.reset(world.batch_shape, nominal=None if name == "oracle" else world.nominal)
        return ctrl, name
    ctrl = policy
    if hasattr(ctrl, "attach"):
        ctrl.attach(scenario, seed)
    ctrl.reset(world.batch_shape, nominal=world.nominal)
    return ctrl, str(getattr(policy, "name", type(policy).__name__))


def _has_lyapunov(ctrl: Any) -> bool:
    d = getattr(ctrl, "diagnostics", None) or {}
    return (
        all(k in d for k in ("r", "theta_hat", "potential"))
        and hasattr(ctrl, "structure")
        and hasattr(ctrl, "adaptation_gain")
    )


def rollout(
    scenario: Scenario | str,
    policy: Any = "adaptive",
    seed: int | None = 0,
    record: bool = True,
    overrides: dict[str, Any] | None = None,
) -> dict[str, Any]:
    """Run one episode of ``scenario`` with ``policy`` and return its time series.

    Returns a dict with metadata ``scenario`` (name), ``policy``, ``seed``, ``dt``,
    ``settle_tolerance``, ``safety_distance``, ``n_steps`` (completed), ``diverged``
    (the state became non-finite and the episode stopped early) and the arrays:
    ``t (T,)``, ``union (T, N)`` (raw ``P_T``), ``potential (T, N)`` (``P``),
    ``position (T, N, 3)``, ``euler (T, N, 3)``, ``tau (T, N, 6)`` (applied),
    ``min_separation (T,)``, ``V (T,)`` or ``None`` (the adaptive law's [A 27], true
    model), ``obstacle_distance (T,)`` (smallest vehicle-to-obstacle-surface distance, m)
    or ``None`` without obstacles, ``filter_active (T, N)``, ``filter_change (T, N)``
    (``|tau - tau_demanded|`` of the safety filter, N) and ``filter_infeasible (T, N)``
    or ``None`` without a filter (the world filters the policy's force, on the measured
    state the policy saw, when the scenario has ``safety_filter="cbf"``); and with
    ``record=True`` also ``tau_demanded (T, N, 6)``,
    ``reference_position (T, 3)``, ``theta_hat (T, N, k)`` or ``None``,
    ``final_position (N, 3)`` and ``final_reference (3,)`` (after the last step).

    The same as ``rollouts(scenario, policy, [seed], ...)[0]`` (one loop, :func:`rollouts`).
    """
    return rollouts(scenario, policy, [seed], record, overrides)[0]


class _Diverged(Exception):
    """An environment of a batch of several became non-finite (:func:`rollouts` then
    runs that batch's episodes one by one)."""


def rollouts(
    scenario: Scenario | str,
    policy: Any = "adaptive",
    seeds: Sequence[int | None] = (0,),
    record: bool = True,
    overrides: dict[str, Any] | None = None,
) -> list[dict[str, Any]]:
    """The episodes of ``seeds`` stepped as one batched world, one record per seed.

    Record ``b`` equals :func:`rollout` of ``seeds[b]`` bit for bit (environment ``b`` of a
    :class:`MultiAUVWorld` batch is the single world of that seed, and the controllers and
    the safety filter act row by row; tested): running ``B`` episodes together only
    shares the per-step overhead of numpy. A batch in which an episode diverges (its
    state or its policy's force becomes non-finite, which ends that episode early) is run again one episode at
    a time, so its records are those of the single-episode loop as well.

    A policy object is reset for the whole batch (``reset((B, N), ...)``) and, if it has
    ``attach``, attached with the seed for one episode and with the list of seeds for
    several (:class:`~.env_policy.EnvBackedPolicy` drives a batch of its own env cores).
    """
    seeds = list(seeds)
    if not seeds:
        raise ValueError("rollouts: no seeds given")
    if isinstance(scenario, str):
        scenario = auv_scenario(scenario, **(overrides or {}))
    elif overrides:
        scenario = scenario.with_overrides(**overrides)
    check_policy(policy)
    try:
        return _batch(scenario, policy, seeds, record)
    except _Diverged:
        return [_batch(scenario, policy, [seed], record)[0] for seed in seeds]


def _batch(scenario: Scenario, policy: Any, seeds: list[int | None], record: bool) -> list[dict[str, Any]]:
    """The loop of :func:`rollouts` (raises :class:`_Diverged` when an episode of a batch
    of several diverges; a single episode stops there and is marked ``diverged``)."""
    n = len(seeds)
    world = MultiAUVWorld(scenario, n_envs=n)
    world.reset(seeds)
    ctrl, name = make_policy(policy, scenario, world, seeds[0] if n == 1 else seeds)

    keys = ["t", "union", "potential", "position", "euler", "tau", "min_separation", "V", "P_t"]
    keys += ["obstacle_distance", "filter_active", "filter_change", "filter_infeasible"]
    if record:
        keys += ["tau_demanded", "reference_position", "theta_hat"]
    series: dict[str, list] = {k: [] for k in keys}
    diverged = False
    for _ in range(scenario.max_steps):
        if not np.all(np.isfinite(world.state.data)):
            if n > 1:
                raise _Diverged
            diverged = True
            break
        # Everything at t_k is read before the step replaces world.state.
        t = float(world.time[0])
        ref = world.reference()
        ev = world.evaluate_task()
        measured = world.measure()
        tau = np.asarray(ctrl(measured, ref, world.time), dtype=float)
        if not np.all(np.isfinite(tau)):  # the law overflowed (e.g. a gain of 1e300): the episode diverged
            if n > 1:
                raise _Diverged
            if not series["t"]:
                raise ValueError(
                    f"policy {name!r} gave a non-finite force at the start of scenario {scenario.name!r} "
                    f"(seed {seeds[0]}): check the scenario's gains, noise and limits"
                )
            diverged = True
            break
        series["t"].append(t)
        series["union"].append(ev.union)
        series["potential"].append(ev.potential)
        if ev.potential_t is not None:  # a time-varying (scaled) task
            series["P_t"].append(np.sum(ev.potential_t, axis=-1))
        series["position"].append(world.state.position.copy())
        series["euler"].append(world.state.euler.copy())
        series["min_separation"].append(np.min(world.separations(), axis=(1, 2)))
        geometry = world.obstacle_geometry()
        if geometry is not None:
            series["obstacle_distance"].append(np.min(geometry.distance.reshape(n, -1), axis=1))
        if _has_lyapunov(ctrl):
            d = ctrl.diagnostics
            v = lyapunov_value(
                world.plant, ctrl.structure, d["r"], d["theta_hat"], d["potential"],
                ctrl.adaptation_gain,
            )  # fmt: skip
            series["V"].append(np.asarray(v, dtype=float).reshape(n))
        if record:
            series["tau_demanded"].append(np.broadcast_to(tau, (n, world.n_vehicles, 6)).copy())
            series["reference_position"].append(np.broadcast_to(ref.position, (n, 1, 3))[:, 0].copy())
            th = getattr(ctrl, "diagnostics", {}).get("theta_hat")
            if th is not None:
                series["theta_hat"].append(np.asarray(th).copy())
        result = world.step(tau, measured)
        series["tau"].append(result.tau_applied)
        if result.filtered is not None:
            series["filter_active"].append(result.filtered.active)
            series["filter_change"].append(result.filtered.change)
            series["filter_infeasible"].append(result.filtered.infeasible)

    stacked = {k: np.asarray(v, dtype=float) if v else None for k, v in series.items()}
    if stacked["t"] is None:
        raise RuntimeError(f"rollout: scenario {scenario.name!r} has no steps")
    records = []
    for b, seed in enumerate(seeds):
        out: dict[str, Any] = {
            "scenario": scenario.name,
            "policy": name,
            "seed": seed,
            "dt": scenario.dt,
            "settle_tolerance": scenario.settle_tolerance,
            "safety_distance": scenario.safety_distance,
            "hull_radius": scenario.safety_distance / 2,
            "n_steps": len(series["t"]),
            "diverged": diverged,
        }
        for k, v in stacked.items():
            out[k] = None if v is None else v.copy() if k == "t" else v[:, b].copy()
        if out["V"] is not None and out["P_t"] is not None:
            # A time-varying potential adds dP/dt to V_dot: the Lyapunov check is on
            # V - integral(dP/dt) (trapezoid rule), which [A 29] makes non-increasing.
            p_t = out["P_t"][: len(out["V"])]
            work = np.concatenate(([0.0], np.cumsum(0.5 * (p_t[1:] + p_t[:-1]) * scenario.dt)))
            out["V_raw"] = out["V"]
            out["V"] = out["V"] - work
        if record:
            out["final_position"] = world.state.position[b].copy()
            out["final_reference"] = np.broadcast_to(world.reference().position, (n, 1, 3))[b, 0].copy()
        records.append(out)
    return records
