"""shoal subpackage: the multi-AUV world and its RL environments.

Importing it registers the Gymnasium ids (:mod:`.registration`) without importing
gymnasium itself: at once if gymnasium is already imported, otherwise right after the
first ``import gymnasium`` (:mod:`.gym_hook`). So ``import shoal.envs.physics``,
``shoal.envs.tasks`` and ``shoal.controllers`` stay pure numpy, and
``gym.make("shoal/...")`` works after ``import shoal.envs``. The PettingZoo env is
:mod:`shoal.envs.union_boundary_v0`, the Stable-Baselines3 VecEnv
:class:`shoal.envs.vec_env.UnionBoundaryVecEnv`.
"""

from __future__ import annotations

from typing import Any

from .gym_hook import register_when_gymnasium_loads


def register_envs() -> list[str]:
    """Register the Gymnasium ids (idempotent; imports gymnasium); returns them."""
    from .registration import register_envs as register

    return register()


def __getattr__(name: str) -> Any:
    if name == "ENV_IDS":  # the id table lives with the gymnasium registration
        from .registration import ENV_IDS

        return ENV_IDS
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


register_when_gymnasium_loads(register_envs)

__all__ = ["ENV_IDS", "register_envs"]
