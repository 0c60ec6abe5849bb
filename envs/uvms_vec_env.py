"""Stable-Baselines3 ``VecEnv`` of ``B`` UVMS sub-region environments, one batched world.

``UVMSVecEnv(n_envs=B, scenario=..., **kwargs)`` steps one
:class:`~shoal.envs.uvms_core.UVMSCore` (one :class:`~shoal.envs.uvms_world.UVMSWorld` of
``B`` environments, the controller batched over them): slot ``b`` is environment ``b``, with
the observation and action spaces of :class:`~shoal.envs.uvms_env.UVMSSubRegionEnv`.
``kwargs`` are that env's (``action_mode``, ``duration``, ``init_noise``, ...; an unknown one is an
``UnknownKeywordError``); ``info_level`` is ``"full"``, ``"numeric"`` or ``"minimal"`` (:mod:`.uvms_infos`;
with ``"minimal"`` only the autoreset keys).

An environment whose episode ends is reset automatically (its own clock restarts at
``t = 0``, its controller estimates return to the nominal ones; the others are untouched):
``infos[b]["terminal_observation"]`` holds the last observation,
``infos[b]["TimeLimit.truncated"]`` whether it was a time-out.

Seeding: ``seed(s)`` makes the next :meth:`reset` seed environment ``b`` with ``s + b`` (as
``UVMSSubRegionEnv.reset(seed=s + b)`` would); automatic resets continue each environment's
generator, and so does a :meth:`reset` without a new ``seed()`` (Gymnasium's ``reset(seed=None)``).
Environment ``b`` therefore follows the trajectory of a separate
``UVMSSubRegionEnv`` reset with seed ``s + b``, given the same actions (tested bit for bit).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.utils import seeding
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn

from .frontend import check_keywords, vec_env_indices, vec_env_seed
from .infos import check_info_level
from .physics.validation import integer_at_least
from .uvms_core import UVMSCore
from .uvms_infos import uvms_step_info
from .uvms_rendering import UVMSRenderer

__all__ = ["UVMSVecEnv"]


class UVMSVecEnv(VecEnv):
    """``B`` UVMS environments in one batched world (see the module docstring)."""

    def __init__(
        self,
        n_envs: int = 1,
        scenario: str = "uvms-sim1",
        render_mode: str | None = None,
        info_level: str = "full",
        **kwargs: Any,
    ) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode: expected None or 'rgb_array', got {render_mode!r}")
        self.info_level = check_info_level(info_level, ("full", "numeric", "minimal"))
        check_keywords("UVMSVecEnv()", kwargs, UVMSCore, skip=3)
        kwargs.setdefault("action_mode", "residual")
        self.core = UVMSCore(scenario, integer_at_least("", "n_envs", n_envs, 1), **kwargs)
        self.render_mode = render_mode
        self._seeds: list[int | None] = [None] * self.core.n_envs
        self._rngs = [seeding.np_random(None)[0] for _ in range(self.core.n_envs)]
        self._renderer: UVMSRenderer | None = None
        self._actions: np.ndarray | None = None
        obs_space = spaces.Box(self.core.obs_low, self.core.obs_high, dtype=np.float32)
        act_space = spaces.Box(-1.0, 1.0, (self.core.n_dof,), np.float32)
        super().__init__(self.core.n_envs, obs_space, act_space)

    # ------------------------------------------------------------------ VecEnv API
    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        seed = vec_env_seed(seed, "UVMSVecEnv")
        self._seeds = [None if seed is None else seed + b for b in range(self.num_envs)]
        return list(self._seeds)

    def reset(self) -> np.ndarray:
        self._reset_options()
        # an unseeded reset continues each environment's generator (Gymnasium's ``reset(seed=None)``,
        # as SB3's DummyVecEnv passes it after the first reset); only a pending seed replaces it
        pairs = zip(self._rngs, self._seeds, strict=True)
        self._rngs = [rng if s is None else seeding.np_random(s)[0] for rng, s in pairs]
        self._seeds = [None] * self.num_envs
        obs, _ = self.core.reset_all(self._rngs)
        if self._renderer is not None:
            self._renderer.reset()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = np.asarray(actions)

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("UVMSVecEnv: step_async must come before step_wait")
        res = self.core.step(self._actions)
        self._actions = None
        if self._renderer is not None:
            self._renderer.record()
        obs = res["obs"]
        done = res["terminated"] | res["truncated"]
        infos = [uvms_step_info(self.core, res, b, self.info_level) for b in range(self.num_envs)]
        if np.any(done):
            for b in np.flatnonzero(done):
                infos[b]["terminal_observation"] = obs[b].copy()
                infos[b]["TimeLimit.truncated"] = bool(res["truncated"][b])
            obs = obs.copy()
            obs[done] = self.core.reset_some(done, [self._rngs[b] for b in np.flatnonzero(done)])[0][done]
        return obs, res["reward"].astype(np.float32), done, infos

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def render(self, mode: str | None = None) -> np.ndarray | None:
        if (mode or self.render_mode) != "rgb_array":
            return None
        if self._renderer is None:
            self._renderer = UVMSRenderer(self.core.world)
            self._renderer.reset()
        return self._renderer.render()

    def get_images(self) -> Sequence[np.ndarray | None]:
        """One entry per environment, as SB3 expects: the frame of environment 0 in the first
        (``render_mode="rgb_array"``; the others ``None``), all ``None`` otherwise."""
        return [self.render()] + [None] * (self.num_envs - 1)

    # ------------------------------------------------------------------ attributes
    def _indices(self, indices: VecEnvIndices) -> list[int]:
        return vec_env_indices(indices, self.num_envs, "UVMSVecEnv")

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        if attr_name == "render_mode":
            value = self.render_mode
        elif hasattr(self.core, attr_name):
            value = getattr(self.core, attr_name)
        else:
            raise AttributeError(f"UVMSVecEnv: no attribute {attr_name!r}")
        return [value for _ in self._indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        raise AttributeError(f"UVMSVecEnv.set_attr: the {self.num_envs} environments share one core; not settable")

    def env_method(self, method_name: str, *args: Any, indices: VecEnvIndices = None, **kwargs: Any) -> list[Any]:
        raise AttributeError(f"UVMSVecEnv.env_method: no per-environment methods ({method_name!r})")

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._indices(indices)]
