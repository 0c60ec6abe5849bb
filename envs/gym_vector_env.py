"""Gymnasium ``VectorEnv`` forms of the centralised union-boundary envs, one batched world.

``UnionBoundaryVectorEnv(num_envs=B, ...)`` and ``RegionTrackingVectorEnv(num_envs=B, ...)`` step one
:class:`~shoal.envs.union_boundary_core.UnionBoundaryCore` of ``B`` environments (one
:class:`~shoal.envs.world.MultiAUVWorld`) behind Gymnasium's vector API: environment ``b`` gives what
``gymnasium.vector.SyncVectorEnv`` of ``B`` :class:`~shoal.envs.gym_envs.UnionBoundaryGymEnv`
(:class:`~shoal.envs.gym_envs.RegionTrackingGymEnv`) gives, bit for bit, for the same seeds and
actions, in each ``autoreset_mode`` (tested; the modes, seeding and ``max_episode_steps`` are those of
:mod:`.vector_base`). Observation ``(B, N * obs_dim)``, action ``(B, N * 6)``, reward the mean of the
vehicles' rewards, infos as the single env's (``info_level`` too). The first unseeded reset seeds each
world generator from the entropy pool, as the single env does.

Not registered as the ids' ``vector_entry_point`` (see :mod:`.uvms_vector_env`): ``gym.make_vec(id, n)``
keeps giving a ``SyncVectorEnv``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium.vector import AutoresetMode

from .gym_envs import centralised_info, centralised_reset_info, centralised_spaces, single_vehicle_scenario
from .infos import check_info_level, numeric_infos
from .rendering import UnionBoundaryRenderer
from .tasks.scenarios import Scenario
from .union_boundary_core import UnionBoundaryCore, split_kwargs
from .vector_base import BatchedVectorEnv, check_vector_arguments

__all__ = ["RegionTrackingVectorEnv", "UnionBoundaryVectorEnv"]


class UnionBoundaryVectorEnv(BatchedVectorEnv):
    """``B`` centralised union-boundary environments in one batched world (see the module docstring).

    Args:
        num_envs: number of environments ``B``.
        scenario: scenario name or :class:`Scenario`.
        render_mode: ``None`` or ``"rgb_array"`` (:meth:`render` gives one frame per environment).
        max_episode_steps: truncate after this many steps (``None``: the scenario's horizon only).
        autoreset_mode: an ``AutoresetMode`` or its value (``"NextStep"``, ``"SameStep"``, ``"Disabled"``).
        **kwargs: the :class:`~shoal.envs.gym_envs.UnionBoundaryGymEnv` options (``info_level``: also
            ``"minimal"``, no infos but the autoreset keys, faster for a large ``B``; reward options,
            ``residual``, scenario overrides).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20, "autoreset_mode": AutoresetMode.NEXT_STEP}  # noqa: RUF012

    def __init__(
        self,
        num_envs: int = 1,
        scenario: str | Scenario = "ismail2012",
        render_mode: str | None = None,
        max_episode_steps: int | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        **kwargs: Any,
    ) -> None:
        num_envs = check_vector_arguments(num_envs, render_mode)
        kwargs = dict(kwargs)
        self.info_level = check_info_level(kwargs.pop("info_level", "full"), ("full", "numeric", "minimal"))
        core_kwargs, overrides = split_kwargs(kwargs)
        scenario, overrides = self._scenario(scenario, overrides)
        self.core = UnionBoundaryCore(scenario, num_envs, overrides, **core_kwargs)
        self.metadata = {**self.metadata, "render_fps": max(1, round(1.0 / self.core.scenario.dt))}
        obs_space, act_space = centralised_spaces(self.core)
        self._setup(self.core.n_envs, obs_space, act_space, render_mode, max_episode_steps, autoreset_mode)

    def _scenario(self, scenario: str | Scenario, overrides: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
        """The scenario and the overrides the core applies to it."""
        return scenario, overrides

    def _reset_rows(self, mask: np.ndarray, seeds: list[int | None]) -> tuple[np.ndarray, dict[int, dict]]:
        core = self.core
        if not core.started:  # as the single env: the first unseeded reset draws a seed from the entropy pool
            entropy = np.random.default_rng()
            seeds = [int(entropy.integers(0, 2**31 - 1)) if s is None else s for s in seeds]
        ids = [int(b) for b in np.flatnonzero(mask)]
        obs = core.reset(seeds) if mask.all() else core.reset_envs(ids, [seeds[b] for b in ids])
        if self.info_level == "minimal":
            return obs.reshape(self.num_envs, -1), {}
        return obs.reshape(self.num_envs, -1), {b: centralised_reset_info(core, self.info_level) for b in ids}

    def _step_rows(self, actions: np.ndarray):
        core = self.core
        out = core.step(actions.reshape(self.num_envs, core.n_vehicles, 6))
        reward = out.reward.mean(axis=1)  # each row's mean, as the single env's float(reward.mean())
        info_of = None
        if self.info_level == "numeric":
            numeric = numeric_infos(out, core.info_keys, mean=True)

            def info_of(b: int) -> dict[str, Any]:
                return numeric[b][0]
        elif self.info_level == "full":

            def info_of(b: int) -> dict[str, Any]:
                return centralised_info(out, b, self.info_level, core)

        return out.obs.reshape(self.num_envs, -1), reward, out.terminated, out.truncated, info_of

    def _episode_steps(self) -> np.ndarray:
        return self.core.world.steps

    def _generator(self, b: int) -> np.random.Generator:
        return self.core.world.rngs[b]

    def _set_generator(self, b: int, generator: np.random.Generator) -> None:
        self.core.world.rngs[b] = generator

    def _hold(self, mask: np.ndarray) -> None:
        self.core.mark_ended(mask)

    def _renderer(self, b: int) -> UnionBoundaryRenderer:
        return UnionBoundaryRenderer(self.core.world, "rgb_array", env_index=b, fps=self.metadata["render_fps"])


class RegionTrackingVectorEnv(UnionBoundaryVectorEnv):
    """``B`` single-vehicle region-tracking environments (:class:`~shoal.envs.gym_envs.RegionTrackingGymEnv`).

    Args:
        num_envs, scenario, render_mode, max_episode_steps, autoreset_mode: as
            :class:`UnionBoundaryVectorEnv`.
        vehicle, vehicle_model: as :class:`~shoal.envs.gym_envs.RegionTrackingGymEnv`.
        **kwargs: as :class:`UnionBoundaryVectorEnv`; scenario overrides apply to the single-vehicle scenario.
    """

    def __init__(self, num_envs: int = 1, scenario: str | Scenario = "ismail2012", vehicle: int = 3,
                 vehicle_model: str | None = None, **kwargs: Any) -> None:  # fmt: skip
        self._vehicle, self._vehicle_model = vehicle, vehicle_model
        super().__init__(num_envs, scenario, **kwargs)

    def _scenario(self, scenario: str | Scenario, overrides: dict[str, Any]) -> tuple[Any, dict[str, Any]]:
        return single_vehicle_scenario(scenario, self._vehicle, self._vehicle_model, **overrides), {}
