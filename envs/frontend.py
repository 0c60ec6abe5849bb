"""Options and seeding shared by the RL front ends of the union-boundary core.

:data:`CORE_KWARGS` are the core's keyword arguments (everything else a front end
receives is a scenario override, :func:`split_kwargs`); :func:`world_seed` is the seed
rule every front end applies on ``reset(seed)``.
"""

from __future__ import annotations

from typing import Any

import numpy as np

#: Keyword arguments of the core (and of every front end) that are not scenario fields.
CORE_KWARGS = (
    "reward",
    "team_reward",
    "residual",
    "residual_controller",
    "residual_scale",
    "terminate_on_collision",
    "max_cycles",
    "gamma",
    "p0",
    "on_boundary_bonus",
    "effort_weight",
    "collision_penalty",
    "max_offset",
    "n_neighbours",
)


def split_kwargs(kwargs: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """Split front-end keyword arguments into ``(core_kwargs, scenario_overrides)``."""
    core = {k: v for k, v in kwargs.items() if k in CORE_KWARGS}
    overrides = {k: v for k, v in kwargs.items() if k not in CORE_KWARGS}
    return core, overrides


def world_seed(seed: int | None, np_random: np.random.Generator, started: bool) -> int | None:
    """The seed a front end passes to the world on ``reset(seed)``: ``seed`` itself; for
    the first unseeded reset one drawn from the env's ``np_random`` (entropy-seeded);
    ``None`` afterwards (the world's generator continues its stream)."""
    if seed is not None:
        return int(seed)
    if not started:
        return int(np_random.integers(0, 2**31 - 1))
    return None
