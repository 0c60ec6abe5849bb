"""Gymnasium registration of the shoal environments (called from ``shoal.envs``).

==================================  ===============================================
id                                  env
==================================  ===============================================
``shoal/UnionBoundary-v0``          :class:`~.gym_envs.UnionBoundaryGymEnv`
``shoal/UnionBoundaryResidual-v0``  the same with ``residual=True``
``shoal/RegionTracking-v0``         :class:`~.gym_envs.RegionTrackingGymEnv`
``shoal/RegionTrackingResidual-v0`` the same with ``residual=True``
==================================  ===============================================

Each has ``max_episode_steps`` = the default scenario's ``max_steps`` (1200 for
``ismail2012``: 60 s at 0.05 s); the env itself also truncates at its scenario's horizon,
so a shorter ``duration`` override ends episodes earlier; for a longer one pass
``max_episode_steps`` to ``gym.make`` as well. Keyword arguments of
``gym.make`` reach the env: ``gym.make("shoal/UnionBoundary-v0", scenario="ismail2012",
duration=10.0)``.
"""

from __future__ import annotations

import gymnasium as gym

from .tasks.scenarios import get_scenario

#: ``id -> (entry point, default kwargs)``.
ENV_IDS: dict[str, tuple[str, dict]] = {
    "shoal/UnionBoundary-v0": ("shoal.envs.gym_envs:UnionBoundaryGymEnv", {}),
    "shoal/UnionBoundaryResidual-v0": ("shoal.envs.gym_envs:UnionBoundaryGymEnv", {"residual": True}),
    "shoal/RegionTracking-v0": ("shoal.envs.gym_envs:RegionTrackingGymEnv", {}),
    "shoal/RegionTrackingResidual-v0": ("shoal.envs.gym_envs:RegionTrackingGymEnv", {"residual": True}),
}


def register_envs() -> list[str]:
    """Register the ids above (idempotent); returns them."""
    max_steps = get_scenario("ismail2012").max_steps
    for env_id, (entry_point, kwargs) in ENV_IDS.items():
        if env_id in gym.registry:
            continue
        gym.register(id=env_id, entry_point=entry_point, kwargs=dict(kwargs), max_episode_steps=max_steps)
    return list(ENV_IDS)
