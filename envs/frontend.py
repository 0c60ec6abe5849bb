"""Options, seeding and input checks shared by the RL front ends (both systems).

:data:`CORE_KWARGS` are the union-boundary core's keyword arguments (everything else a
front end receives is a scenario override, :func:`split_kwargs`); :func:`world_seed` is
the seed rule every front end applies on ``reset(seed)``; :func:`check_reset_options`
and :func:`~.physics.validation.real_array` are the checks the Gymnasium, PettingZoo and VecEnv front ends of
the multi-AUV and the UVMS system apply to ``reset(options=...)`` and to actions.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np

from .physics.validation import real_array

__all__ = ["CORE_KWARGS", "check_reset_options", "real_array", "split_kwargs", "world_seed"]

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


def check_reset_options(options: Any, owner: str) -> None:
    """Validate ``reset(options=...)`` before any work: ``None`` or a mapping, else a
    ``TypeError``. The keys are not checked: none is read (every episode setting is a
    scenario field or an env keyword, fixed at construction), and the ecosystem's own
    conformance tests pass free-form options (PettingZoo's ``parallel_api_test`` resets
    with ``options={"options": 1}``), so unknown keys are ignored as Gymnasium's and
    PettingZoo's envs ignore them."""
    if options is not None and not isinstance(options, Mapping):
        raise TypeError(f"{owner}.reset: options must be a dict or None, got {type(options).__name__}")
