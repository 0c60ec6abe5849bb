"""Gymnasium ``VectorEnv`` of ``B`` UVMS sub-region environments, one batched world.

``UVMSVectorEnv(num_envs=B, scenario=..., **kwargs)`` steps one
:class:`~shoal.envs.uvms_core.UVMSCore` (one :class:`~shoal.envs.uvms_world.UVMSWorld` of ``B``
environments, the law batched over them) behind Gymnasium's vector API: environment ``b`` gives
what ``gymnasium.vector.SyncVectorEnv`` of ``B`` :class:`~shoal.envs.uvms_env.UVMSSubRegionEnv`
gives, bit for bit, for the same seeds and actions, in each ``autoreset_mode`` (tested; the modes,
seeding and ``max_episode_steps`` are those of :mod:`.vector_base`). ``kwargs`` are that env's
(``action_mode``, ``duration``, ``init_noise``, ...); ``action_mode`` defaults to ``"residual"``
(pass ``"force"`` for what ``shoal/UVMSSubRegion-v0`` gives).

Not registered as the ids' ``vector_entry_point``: that would make it ``gym.make_vec``'s default,
which then refuses the ``wrappers=`` argument; ``gym.make_vec(id, n)`` keeps giving a
``SyncVectorEnv``.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode

from .frontend import check_keywords
from .infos import check_info_level
from .uvms_core import UVMSCore
from .uvms_infos import uvms_reset_info, uvms_step_info
from .uvms_rendering import UVMSRenderer
from .vector_base import BatchedVectorEnv, check_vector_arguments

__all__ = ["UVMSVectorEnv"]


class UVMSVectorEnv(BatchedVectorEnv):
    """``B`` UVMS environments in one batched world (see the module docstring).

    Args:
        num_envs: number of environments ``B``.
        scenario: a UVMS scenario name (``"uvms-sim1"``, ``"uvms-robust-disturbed"``, ...).
        action_mode: ``"residual"`` (on the analytic law) or ``"force"``.
        render_mode: ``None`` or ``"rgb_array"`` (:meth:`render` gives one frame per environment).
        max_episode_steps: truncate after this many steps (``None``: the scenario's ``duration`` only).
        info_level: ``"full"`` (the single env's infos), ``"numeric"`` (float32 scalars, the same keys
            at reset and every step) or ``"minimal"`` (none but the autoreset keys; faster for a large ``B``):
            :mod:`.uvms_infos`.
        autoreset_mode: an ``AutoresetMode`` or its value (``"NextStep"``, ``"SameStep"``, ``"Disabled"``).
        **kwargs: the other :class:`~shoal.envs.uvms_env.UVMSSubRegionEnv` options.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20, "autoreset_mode": AutoresetMode.NEXT_STEP}  # noqa: RUF012

    def __init__(
        self,
        num_envs: int = 1,
        scenario: str = "uvms-sim1",
        action_mode: str = "residual",
        render_mode: str | None = None,
        max_episode_steps: int | None = None,
        autoreset_mode: AutoresetMode | str = AutoresetMode.NEXT_STEP,
        info_level: str = "full",
        **kwargs: Any,
    ) -> None:
        num_envs = check_vector_arguments(num_envs, render_mode)
        self.info_level = check_info_level(info_level, ("full", "numeric", "minimal"))
        check_keywords("UVMSVectorEnv()", kwargs, UVMSCore, skip=4)
        self.core = UVMSCore(scenario, num_envs, action_mode, **kwargs)
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self.core.scenario.env_dt)}
        obs_space = spaces.Box(self.core.obs_low, self.core.obs_high, dtype=np.float32)
        act_space = spaces.Box(-1.0, 1.0, (self.core.n_dof,), np.float32)
        self._setup(self.core.n_envs, obs_space, act_space, render_mode, max_episode_steps, autoreset_mode)
        self._rngs: list[np.random.Generator | None] = [None] * self.num_envs

    def _reset_rows(self, mask: np.ndarray, seeds: list[int | None]) -> tuple[np.ndarray, dict[int, dict]]:
        ids = np.flatnonzero(mask)
        for b in ids:  # as gym.Env.reset: a seed replaces the generator, None keeps it (entropy the first time)
            if seeds[b] is not None or self._rngs[b] is None:
                self._rngs[b] = seeding.np_random(seeds[b])[0]
        rngs = [self._rngs[b] for b in ids]
        obs, clipped = self.core.reset_all(rngs) if mask.all() else self.core.reset_some(mask, rngs)
        if self.info_level == "minimal":
            return obs, {}
        return obs, {int(b): uvms_reset_info(int(clipped[b]), self.info_level) for b in ids}

    def _step_rows(self, actions: np.ndarray):
        res = self.core.step(actions)
        info_of = None if self.info_level == "minimal" else lambda b: uvms_step_info(self.core, res, b, self.info_level)
        return res["obs"], res["reward"], res["terminated"], res["truncated"], info_of

    def _episode_steps(self) -> np.ndarray:
        return self.core.env_steps

    def _generator(self, b: int) -> np.random.Generator:
        return self._rngs[b]

    def _set_generator(self, b: int, generator: np.random.Generator) -> None:
        self._rngs[b] = generator

    def _hold(self, mask: np.ndarray) -> None:
        self.core.done |= mask

    def _renderer(self, b: int) -> UVMSRenderer:
        return UVMSRenderer(self.core.world, b)
