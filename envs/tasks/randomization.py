"""Domain randomisation of the true plant, and what a scenario draws per episode.

``Scenario.plant_randomization`` (a :class:`PlantRandomization`, default ``None``: the
plant is the catalogue vehicle in every episode) draws the *true* plant of every
environment at every reset, from that environment's generator (seeded by the env's
seed), within relative bounds per parameter group (see
:meth:`shoal.envs.physics.vehicle_params.VehicleParams.randomized`). It is independent of
``model_mismatch``, which perturbs only the *nominal* model a controller is given: with
mismatch alone an RL agent sees the same dynamics in every episode.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any

from ..physics.validation import reject_unknown

#: Groups of :class:`PlantRandomization` in draw order.
GROUPS = ("mass", "added_mass", "damping", "buoyancy")


@dataclass(frozen=True)
class PlantRandomization:
    """Relative half-widths ``w`` (each in ``[0, 1)``): every factor is ``U[1 - w, 1 + w]``.

    Attributes:
        mass: mass, rigid-body inertia and displaced volume together (trim kept).
        added_mass: the added-mass matrix, one factor per DOF.
        damping: linear and quadratic damping, one factor per DOF and kind.
        buoyancy: displaced volume alone (changes the net buoyancy ``B - W``).
    """

    mass: float = 0.0
    added_mass: float = 0.0
    damping: float = 0.0
    buoyancy: float = 0.0

    def __post_init__(self) -> None:
        for name in GROUPS:
            w = getattr(self, name)
            if isinstance(w, bool) or not isinstance(w, int | float) or not (math.isfinite(w) and 0 <= w < 1):
                raise ValueError(f"scenario.plant_randomization.{name}: must be in [0, 1), got {w!r}")
            object.__setattr__(self, name, float(w))

    @classmethod
    def coerce(cls, value: Any) -> PlantRandomization | None:
        """``None``, a :class:`PlantRandomization` or a mapping of its fields (JSON, ``--set``)."""
        if value is None or isinstance(value, cls):
            return value
        if isinstance(value, dict):
            reject_unknown("scenario.plant_randomization", value, GROUPS, what="fields")
            return cls(**value)
        raise ValueError(f"scenario.plant_randomization: expected a mapping of {GROUPS} or None, got {value!r}")

    def sample(self, plant, rng):
        """The true plant of one episode: ``plant.randomized(rng, **widths)``."""
        return plant.randomized(rng, **asdict(self))

    def describe(self) -> str:
        parts = [f"{name.replace('_', ' ')} x U[{1 - w:g}, {1 + w:g}]" for name in GROUPS if (w := getattr(self, name))]
        return "true plant: " + ", ".join(parts)


def describe_randomization(scenario) -> list[str]:
    """What a :class:`~.scenarios.Scenario` draws afresh per episode (or per step), in words
    (``shoal-eval --list``); empty for a deterministic scenario."""
    out = []
    if scenario.plant_randomization is not None and any(getattr(scenario.plant_randomization, g) for g in GROUPS):
        out.append(scenario.plant_randomization.describe())
    if scenario.model_mismatch > 0:
        m = scenario.model_mismatch
        out.append(f"controller's nominal model: each parameter group x U[{1 - m:g}, {1 + m:g}] (not the plant)")
    if scenario.initial_position_noise > 0:
        clear = scenario.start_clearance
        cond = "" if clear is None else f", drawn again until clear of contact by {clear:g} m"
        out.append(f"initial positions + N(0, {scenario.initial_position_noise:g} m){cond}")
    if "gauss-markov" in scenario.current:
        out.append("Gauss-Markov current (per episode and step)")
    if scenario.sensor_noise > 0:
        out.append("measurement noise (per step)")
    return out

