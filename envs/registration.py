"""Gymnasium registration of the shoal environments (called from ``shoal.envs``).

==================================  ===============================================
id                                  env
==================================  ===============================================
``shoal/UnionBoundary-v0``          :class:`~.gym_envs.UnionBoundaryGymEnv`
``shoal/UnionBoundaryResidual-v0``  the same with ``residual=True``
``shoal/RegionTracking-v0``         :class:`~.gym_envs.RegionTrackingGymEnv`
``shoal/RegionTrackingResidual-v0`` the same with ``residual=True``
``shoal/UVMSSubRegion-v0``          :class:`~.uvms_env.UVMSSubRegionEnv`, generalised-force actions
``shoal/UVMSSubRegionResidual-v0``  the same with residual actions on the analytic law
==================================  ===============================================

Each has ``max_episode_steps`` = the default scenario's ``max_steps`` (1200 for
``ismail2012``: 60 s at 0.05 s); the env itself also truncates at its scenario's horizon,
so a shorter ``duration`` override ends episodes earlier; for a longer one pass
``max_episode_steps`` to ``gym.make`` as well. Keyword arguments of
``gym.make`` reach the env: ``gym.make("shoal/UnionBoundary-v0", scenario="ismail2012",
duration=10.0)``.
"""

from __future__ import annotations

import dataclasses
from typing import Any

from .tasks.scenarios import get_scenario

#: ``id -> (entry point, default kwargs)``.
ENV_IDS: dict[str, tuple[str, dict]] = {
    "shoal/UnionBoundary-v0": ("shoal.envs.gym_envs:UnionBoundaryGymEnv", {}),
    "shoal/UnionBoundaryResidual-v0": ("shoal.envs.gym_envs:UnionBoundaryGymEnv", {"residual": True}),
    "shoal/RegionTracking-v0": ("shoal.envs.gym_envs:RegionTrackingGymEnv", {}),
    "shoal/RegionTrackingResidual-v0": ("shoal.envs.gym_envs:RegionTrackingGymEnv", {"residual": True}),
}


#: The UVMS ids (``max_episode_steps`` = 60 s of 0.05 s env steps).
UVMS_ENV_IDS: dict[str, tuple[str, dict]] = {
    "shoal/UVMSSubRegion-v0": ("shoal.envs.uvms_env:UVMSSubRegionEnv", {"action_mode": "force"}),
    "shoal/UVMSSubRegionResidual-v0": ("shoal.envs.uvms_env:UVMSSubRegionEnv", {"action_mode": "residual"}),
}
UVMS_MAX_EPISODE_STEPS = 1200


#: The batched Gymnasium VectorEnv of each single env (:mod:`.vector_base`): ``entry point -> class``.
VECTOR_ENTRY_POINTS: dict[str, str] = {
    "shoal.envs.gym_envs:UnionBoundaryGymEnv": "shoal.envs.gym_vector_env:UnionBoundaryVectorEnv",
    "shoal.envs.gym_envs:RegionTrackingGymEnv": "shoal.envs.gym_vector_env:RegionTrackingVectorEnv",
    "shoal.envs.uvms_env:UVMSSubRegionEnv": "shoal.envs.uvms_vector_env:UVMSVectorEnv",
}


def make_vector_env(env_id: str, num_envs: int = 1, **kwargs: Any) -> Any:
    """The batched ``VectorEnv`` of a registered shoal id: what ``gym.make_vec(env_id, num_envs,
    vectorization_mode="sync", **kwargs)`` gives, bit for bit, stepped as one core of ``num_envs``
    environments. The id's own keyword arguments and ``max_episode_steps`` apply as ``gym.make``
    applies them (``kwargs`` override them; ``autoreset_mode`` too, default ``NEXT_STEP``):
    ``max_episode_steps=None`` (or left out) keeps the registered limit, ``-1`` applies none."""
    import gymnasium as gym
    from gymnasium.envs.registration import load_env_creator

    register_envs()
    spec = gym.spec(env_id)
    if spec.entry_point not in VECTOR_ENTRY_POINTS:
        raise ValueError(f"make_vector_env: {env_id!r} is not a shoal id; shoal ids: {[*ENV_IDS, *UVMS_ENV_IDS]}")
    vector_class = load_env_creator(VECTOR_ENTRY_POINTS[spec.entry_point])
    steps = kwargs.pop("max_episode_steps", None)
    if steps is None:
        steps = spec.max_episode_steps
    elif not isinstance(steps, bool) and steps == -1:
        steps = None
    env = vector_class(num_envs, **{**spec.kwargs, **kwargs, "max_episode_steps": steps})
    # the spec gym.make_vec records for its SyncVectorEnv (which this env equals): the id's, with the
    # keyword arguments applied, the limit applied, num_envs and the vectorization mode
    env.spec = dataclasses.replace(spec, kwargs={**spec.kwargs, **kwargs, "vectorization_mode": "sync"},
                                   max_episode_steps=steps)  # fmt: skip
    if num_envs != 1:
        env.spec.kwargs["num_envs"] = num_envs
    return env


def register_envs() -> list[str]:
    """Register the ids above (idempotent); returns them. gymnasium is imported here, not at the top of
    this module: its first import runs :mod:`.gym_hook`'s registration, which imports this module, and
    would find it half-initialised (``from shoal.envs.registration import ...`` in a fresh process)."""
    import gymnasium as gym

    max_steps = get_scenario("ismail2012").max_steps
    for ids, steps in ((ENV_IDS, max_steps), (UVMS_ENV_IDS, UVMS_MAX_EPISODE_STEPS)):
        for env_id, (entry_point, kwargs) in ids.items():
            if env_id in gym.registry:
                continue
            gym.register(id=env_id, entry_point=entry_point, kwargs=dict(kwargs), max_episode_steps=steps)
    return [*ENV_IDS, *UVMS_ENV_IDS]
