"""Options, seeding and input checks shared by the RL front ends (both systems).

:data:`CORE_KWARGS` are the union-boundary core's keyword arguments (everything else a
front end receives is a scenario override, :func:`split_kwargs`); :func:`world_seed` is
the seed rule every front end applies on ``reset(seed)``; :func:`check_reset_options`
and :func:`~.physics.validation.real_array` are the checks the Gymnasium, PettingZoo and VecEnv front ends of
the multi-AUV and the UVMS system apply to ``reset(options=...)`` and to actions.
"""

from __future__ import annotations

import inspect
from collections.abc import Mapping
from typing import Any

import numpy as np

from .physics.validation import integer_at_least, real_array, reject_unknown

__all__ = ["CORE_KWARGS", "check_keywords", "check_reset_options", "real_array", "split_kwargs", "vec_env_indices",
           "vec_env_seed", "world_seed"]  # fmt: skip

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


def check_keywords(owner: str, options: Mapping[str, Any], cls: type, skip: int = 1) -> None:
    """:class:`~shoal.envs.physics.validation.UnknownKeywordError` (a ``TypeError`` and a ``ValueError``)
    naming ``owner`` for an option that ``cls`` does not take (its ``__init__`` parameters after the first
    ``skip``, ``self`` included), before ``cls`` would raise Python's bare ``TypeError``."""
    reject_unknown(owner, options, list(inspect.signature(cls.__init__).parameters)[skip:])


def check_reset_options(options: Any, owner: str) -> None:
    """Validate ``reset(options=...)`` before any work: ``None`` or a mapping, else a
    ``TypeError``. The keys are not checked: none is read (every episode setting is a
    scenario field or an env keyword, fixed at construction), and the ecosystem's own
    conformance tests pass free-form options (PettingZoo's ``parallel_api_test`` resets
    with ``options={"options": 1}``), so unknown keys are ignored as Gymnasium's and
    PettingZoo's envs ignore them."""
    if options is not None and not isinstance(options, Mapping):
        raise TypeError(f"{owner}.reset: options must be a dict or None, got {type(options).__name__}")


def vec_env_indices(indices: Any, num_envs: int, owner: str) -> list[int]:
    """SB3's ``VecEnvIndices`` (``None``: all, an integer, or an iterable of them) as a list of slots;
    ``IndexError`` for a slot outside ``[0, num_envs)`` (as ``DummyVecEnv``'s list lookup raises;
    negative indices count from the end, as there)."""
    if indices is None:
        return list(range(num_envs))
    items = [indices] if isinstance(indices, int | np.integer) else list(indices)
    out = []
    for i in items:
        if isinstance(i, bool) or not isinstance(i, int | np.integer):
            raise TypeError(f"{owner}: indices must be integers, got {i!r}")
        if not -num_envs <= i < num_envs:
            raise IndexError(f"{owner}: index {i} out of range for {num_envs} environments")
        out.append(int(i) % num_envs)
    return out


def vec_env_seed(seed: Any, owner: str) -> int | None:
    """The seed of an SB3 ``VecEnv.seed(seed)``: ``None`` or an integer ``>= 0`` (``ValueError`` otherwise,
    before the reset that would use it)."""
    return None if seed is None else integer_at_least(owner, "seed", seed, 0)
