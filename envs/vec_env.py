"""Stable-Baselines3 ``VecEnv`` of ``B`` union-boundary environments with parameter sharing.

``UnionBoundaryVecEnv(n_envs=B, scenario=..., **kwargs)`` steps one batched
:class:`~shoal.envs.union_boundary_core.UnionBoundaryCore` (one
:class:`~shoal.envs.world.MultiAUVWorld` of ``B`` environments) and exposes its
``B * N`` vehicles as ``B * N`` single-agent slots: **slot ``b * N + i`` is vehicle ``i``
of environment ``b``** (one shared policy for every vehicle; per-slot observation and
action spaces are the PettingZoo env's per-agent ones). ``kwargs`` are those of
:class:`~shoal.envs.union_boundary_v0.UnionBoundaryEnv`.

Episodes end for all vehicles of an environment together; that environment is then
reset automatically: ``infos[slot]["terminal_observation"]`` holds the last
observation, ``infos[slot]["TimeLimit.truncated"]`` whether it was a time-out, and the
returned observation is the new episode's first one. The other environments (and their
generators and controller state) are untouched.

Seeding: ``seed(s)`` makes the next :meth:`reset` seed environment ``b`` with ``s + b``
(as ``parallel_env().reset(seed=s + b)`` would); automatic resets are unseeded, so the
generator of each environment continues, as an unseeded ``reset()`` of a ParallelEnv
does. Hence environment ``b`` of this VecEnv produces exactly the trajectory of a separate
``union_boundary_v0.parallel_env`` reset with seed ``s + b``, given the same actions.
Without ``seed()`` the first reset draws random seeds.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn

from .frontend import real_array, vec_env_indices, vec_env_seed
from .infos import check_info_level, numeric_infos
from .rendering import UnionBoundaryRenderer
from .tasks.scenarios import Scenario
from .union_boundary_core import UnionBoundaryCore, split_kwargs

__all__ = ["UnionBoundaryVecEnv"]


class UnionBoundaryVecEnv(VecEnv):
    """``B`` union-boundary environments as ``B * N`` parameter-shared SB3 slots.

    Args:
        n_envs: number of environments ``B``.
        scenario: scenario name or :class:`Scenario`.
        render_mode: ``None`` or ``"rgb_array"`` (renders environment 0).
        info_level: ``"full"`` (every slot's info is the ParallelEnv agent's info),
            ``"numeric"`` (the ParallelEnv's ``info_level="numeric"`` dicts) or
            ``"minimal"`` (empty dicts except the auto-reset keys; faster for large ``B``).
        **kwargs: the :class:`~shoal.envs.union_boundary_v0.UnionBoundaryEnv` options
            (``reward``, ``team_reward``, ``residual``, ..., scenario overrides).
    """

    def __init__(
        self,
        n_envs: int = 1,
        scenario: str | Scenario = "ismail2012",
        render_mode: str | None = None,
        info_level: str = "full",
        **kwargs: Any,
    ) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode: expected None or 'rgb_array', got {render_mode!r}")
        self.info_level = check_info_level(info_level, ("full", "numeric", "minimal"))
        core_kwargs, overrides = split_kwargs(kwargs)
        self.core = UnionBoundaryCore(scenario, n_envs, overrides, **core_kwargs)
        self.scenario = self.core.scenario
        self.n_envs = self.core.n_envs
        self.n_vehicles = self.core.n_vehicles
        self._attrs: dict[str, Any] = {"render_mode": render_mode}
        self._env_seeds: list[int | None] | None = None
        self._renderer: UnionBoundaryRenderer | None = None
        obs_space = spaces.Box(self.core.obs_low, self.core.obs_high, dtype=np.float32)
        act_space = spaces.Box(-1.0, 1.0, (6,), np.float32)
        super().__init__(self.n_envs * self.n_vehicles, obs_space, act_space)
        self._actions: np.ndarray | None = None

    # ------------------------------------------------------------------ seeding
    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seed the next reset: environment ``b`` gets ``seed + b``. Returns the seed of
        every slot (``seed + b`` for slot ``b * N + i``)."""
        seed = vec_env_seed(seed, "UnionBoundaryVecEnv")
        if seed is None:
            seed = int(np.random.default_rng().integers(0, np.iinfo(np.int32).max))
        self._env_seeds = [int(seed) + b for b in range(self.n_envs)]
        self._seeds = [int(seed) + b for b in range(self.n_envs) for _ in range(self.n_vehicles)]
        return list(self._seeds)

    # ------------------------------------------------------------------ API
    def reset(self) -> np.ndarray:
        seeds = self._env_seeds
        if seeds is None and not self.core.started:
            rng = np.random.default_rng()
            seeds = [int(s) for s in rng.integers(0, 2**31 - 1, self.n_envs)]
        obs = self.core.reset(seeds)
        self._env_seeds = None
        self._reset_seeds()
        self._reset_options()
        level = "numeric" if self.info_level == "numeric" else "full"
        self.reset_infos = [
            self.core.reset_info(b, i, level) for b in range(self.n_envs) for i in range(self.n_vehicles)
        ]
        if self._renderer is not None:
            self._renderer.reset()
        return obs.reshape(self.num_envs, -1)

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise RuntimeError("step_wait() called without step_async()")
        actions = real_array(self._actions, "actions")
        self._actions = None
        if actions.shape not in ((self.num_envs, 6), (self.num_envs * 6,)):
            raise ValueError(f"actions: expected shape {(self.num_envs, 6)}, got {actions.shape}")
        b_n = (self.n_envs, self.n_vehicles)
        out = self.core.step(actions.reshape(*b_n, 6))
        done_env = out.terminated | out.truncated
        obs = out.obs.reshape(self.num_envs, -1)
        rewards = out.reward.reshape(-1).astype(np.float32)
        dones = np.repeat(done_env, self.n_vehicles)
        n = self.n_vehicles
        if self.info_level == "full":
            infos = [info for env_infos in out.agent_infos() for info in env_infos]
        elif self.info_level == "numeric":
            infos = [info for env_infos in numeric_infos(out, self.core.info_keys) for info in env_infos]
        else:
            infos = [{} for _ in range(self.num_envs)]
        done_ids = np.flatnonzero(done_env).tolist()
        for b in done_ids:
            time_limit = bool(out.truncated[b] and not out.terminated[b])
            for i in range(n):
                info = infos[b * n + i]
                info["terminal_observation"] = out.obs[b, i]
                info["TimeLimit.truncated"] = time_limit
        if done_ids:
            level = "numeric" if self.info_level == "numeric" else "full"
            new = self.core.reset_envs(done_ids)
            obs = obs.copy()
            for b in done_ids:
                rows = slice(b * self.n_vehicles, (b + 1) * self.n_vehicles)
                obs[rows] = new[b]
                for i in range(self.n_vehicles):
                    self.reset_infos[b * self.n_vehicles + i] = self.core.reset_info(b, i, level)
            if self._renderer is not None and 0 in done_ids:
                self._renderer.reset()
        elif self._renderer is not None:
            self._renderer.record()
        return obs, rewards, dones, infos

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def get_images(self) -> Sequence[np.ndarray | None]:
        """One entry per slot, as SB3 expects: the frame of environment 0 in the first
        (``render_mode="rgb_array"``; the others ``None``), all ``None`` otherwise."""
        if self._attrs["render_mode"] != "rgb_array":
            return [None] * self.num_envs
        if self._renderer is None:
            self._renderer = UnionBoundaryRenderer(self.core.world, "rgb_array")
            self._renderer.reset()
        return [self._renderer.render()] + [None] * (self.num_envs - 1)

    def render(self, mode: str | None = None) -> np.ndarray | None:
        return self.get_images()[0]

    # ------------------------------------------------------------------ attributes
    def _resolve(self, attr_name: str) -> Any:
        if attr_name in self._attrs:
            return self._attrs[attr_name]
        for target in (self.core, self.core.scenario):
            if hasattr(target, attr_name):
                return getattr(target, attr_name)
        raise AttributeError(f"UnionBoundaryVecEnv: no attribute {attr_name!r}")

    def has_attr(self, attr_name: str) -> bool:
        try:
            self._resolve(attr_name)
        except AttributeError:
            return False
        return True

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """The attribute (of the shared core, or of its scenario) once per slot."""
        value = self._resolve(attr_name)
        return [value for _ in self._get_indices(indices)]

    def _get_indices(self, indices: VecEnvIndices) -> list[int]:  # SB3's, with IndexError for a bad slot
        return vec_env_indices(indices, self.num_envs, "UnionBoundaryVecEnv")

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set an attribute of the shared core; it applies to every slot, so ``indices``
        must be ``None`` or all slots."""
        if sorted(self._get_indices(indices)) != list(range(self.num_envs)):
            raise ValueError("set_attr: the slots share one core; set attributes for all slots")
        if attr_name in self._attrs:
            self._attrs[attr_name] = value
        else:
            setattr(self.core, attr_name, value)

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list[Any]:
        """Call a method of the shared core once; its result is returned for each slot of ``indices``
        (checked: ``IndexError`` outside the slots). The one call acts on the core, i.e. on every
        environment, whatever ``indices`` says: a method for one environment takes its index as an
        argument (``env_method("state", b)``)."""
        method = getattr(self.core, method_name, None)
        if not callable(method):
            raise AttributeError(f"UnionBoundaryVecEnv.env_method: the core has no method {method_name!r}")
        idx = self._get_indices(indices)
        result = method(*method_args, **method_kwargs)
        return [result for _ in idx]

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]
