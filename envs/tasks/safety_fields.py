"""Validation of a scenario's safety fields: filter, obstacles, slot assignment, links.

Called by :class:`~.scenarios.Scenario` after its own checks; every error names the
field (``scenario.safety_margin``, ``scenario.obstacles[k]``, ...). The fields:

Safety (:mod:`shoal.controllers.safety_filter`, all off by default): ``safety_filter``
(``"none"`` or ``"cbf"``), ``safety_margin`` (m added to ``safety_distance`` and to the
hull radius ``safety_distance / 2`` for obstacles), ``cbf_k1``, ``cbf_k2`` (1/s, the
class-K gains of the exponential CBF), ``cbf_solver`` (``"projection"`` or ``"qp"``);
``obstacles`` (:class:`~.obstacles.ObstacleSpec`, absolute NED); ``slot_assignment``
(``"fixed"`` as in the paper, ``"optimal"``: vehicles relabelled at each reset so that
the summed squared distance from start to slot is least). Acoustic links between the
vehicles (:mod:`shoal.envs.links`; defaults are perfect): ``link_rate`` (Hz; ``None``:
every control step), ``link_latency`` (s), ``link_drop`` (packet-drop probability),
``link_range`` (m; ``None``: unlimited), ``link_accel_bound`` (m/s^2, the bound on a
neighbour's acceleration that the filter's margin for stale link data assumes; 0.1 by
default, an assumption; ``None``: the thrusters' reach ``tau_max / m``, a true bound
but so large that with second-old data the vehicles cannot hold adjacent slots).
Starts: ``start_clearance`` (m; ``None`` by default: the jittered starts are used as drawn)
makes the ``initial_position_noise`` draw conditional on a start without contact: it is
drawn again (from the same generator) until every pair of vehicles is at least
``safety_distance + start_clearance`` apart and every vehicle at least
``safety_distance / 2 + start_clearance`` from every obstacle's surface
(:data:`~shoal.envs.world.MAX_START_DRAWS` tries). A start already in collision is one no
controller or filter can undo; the nominal starts must meet the clearance themselves.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

import numpy as np

from .field_types import MAX_EPISODE_STEPS
from .obstacles import ObstacleSpec, check_obstacles

SAFETY_FILTERS = ("none", "cbf")
CBF_SOLVERS = ("projection", "qp")
SLOT_ASSIGNMENTS = ("fixed", "optimal")


def _real(v: Any) -> bool:
    """A real number, numpy's included (``np.float32(2.0)``), but not a boolean."""
    return isinstance(v, numbers.Real) and not isinstance(v, bool | np.bool_)


def check_safety_fields(scenario: Any) -> None:
    """``ValueError`` naming the first invalid safety, obstacle, slot-assignment or link
    field of ``scenario`` (unknown mode, negative margin or gain, drop probability outside
    ``[0, 1)``, an obstacle on a slot's path or around a start position)."""
    for name, allowed in (
        ("safety_filter", SAFETY_FILTERS),
        ("cbf_solver", CBF_SOLVERS),
        ("slot_assignment", SLOT_ASSIGNMENTS),
    ):
        if getattr(scenario, name) not in allowed:
            raise ValueError(f"scenario.{name}: unknown {getattr(scenario, name)!r}; known: {allowed}")
    for name, positive in (("safety_margin", False), ("cbf_k1", True), ("cbf_k2", True), ("link_latency", False)):
        v = getattr(scenario, name)
        if not (_real(v) and math.isfinite(v) and (v > 0 if positive else v >= 0)):
            raise ValueError(f"scenario.{name}: must be finite and {'> 0' if positive else '>= 0'}, got {v}")
    c = scenario.start_clearance
    if c is not None and not (_real(c) and math.isfinite(c) and c >= 0):
        raise ValueError(f"scenario.start_clearance: must be None or finite and >= 0, got {c}")
    for name in ("link_rate", "link_range", "link_accel_bound"):
        v = getattr(scenario, name)
        if v is not None and not (_real(v) and math.isfinite(v) and v > 0):
            raise ValueError(f"scenario.{name}: must be None or positive and finite, got {v}")
    if not (_real(scenario.link_drop) and 0 <= scenario.link_drop < 1):
        raise ValueError(f"scenario.link_drop: must be in [0, 1), got {scenario.link_drop}")
    # a latency or a link period of more steps than an episode may take overflowed the links' step counters
    if scenario.link_latency / scenario.dt > MAX_EPISODE_STEPS:
        raise ValueError(f"scenario.link_latency: {scenario.link_latency:g} s is more than {MAX_EPISODE_STEPS:,} "
                         f"steps of dt = {scenario.dt:g} s")  # fmt: skip
    if scenario.link_rate is not None and not 1.0 / (scenario.link_rate * scenario.dt) <= MAX_EPISODE_STEPS:
        raise ValueError(f"scenario.link_rate: {scenario.link_rate:g} Hz is one message in more than "
                         f"{MAX_EPISODE_STEPS:,} steps of dt = {scenario.dt:g} s")  # fmt: skip
    for k, ob in enumerate(scenario.obstacles):
        if not isinstance(ob, ObstacleSpec):
            raise ValueError(f"scenario.obstacles[{k}]: expected an ObstacleSpec, got {type(ob).__name__}")
    if scenario.obstacles:
        times = np.linspace(0.0, scenario.duration, 241)
        ref = np.asarray(scenario.reference_start) + times[:, None] * np.asarray(scenario.reference_velocity)
        paths = ref[:, None, :] + np.asarray(scenario.slots)[None]
        starts = np.asarray(scenario.initial_positions, dtype=float)
        check_obstacles(scenario.obstacles, scenario.safety_distance / 2, paths, times, starts)
    if c is not None:
        starts = np.asarray(scenario.initial_positions, dtype=float)
        gaps = np.linalg.norm(starts[:, None] - starts[None], axis=-1) + np.diag(np.full(len(starts), np.inf))
        if gaps.min() < scenario.safety_distance + c:
            i, j = np.unravel_index(np.argmin(gaps), gaps.shape)
            raise ValueError(f"scenario.start_clearance: vehicles {i} and {j} start {gaps.min():.3g} m apart, "
                             f"closer than safety_distance + start_clearance = {scenario.safety_distance + c:g} m")
        if scenario.obstacles:
            check_obstacles(scenario.obstacles, scenario.safety_distance / 2 + c, paths[:0], times[:0], starts)
