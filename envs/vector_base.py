"""Gymnasium's vector API over a batched shoal core: seeds, the three autoreset modes, infos.

A subclass wraps one batched core (``B`` environments stepped at once) and supplies a few hooks
(:meth:`BatchedVectorEnv._reset_rows`, :meth:`~BatchedVectorEnv._step_rows`, the generator state of
one environment); this class gives environment ``b`` exactly what ``gymnasium.vector.SyncVectorEnv``
of ``B`` single shoal envs gives for the same seeds and actions, in each ``autoreset_mode``:

* ``AutoresetMode.NEXT_STEP`` (Gymnasium's default): the call after an episode ends resets that
  environment and returns its first observation, reward 0, not done; its action is ignored. The
  core steps every environment at once, so the restarting one is reset first (a valid state to step),
  stepped with the batch, and reset again from a copy of the generator it had before the first reset
  (the whole generator: a reset may spawn children): that discards the step, and the episode it
  starts is the one a lone env would draw (every holder of the generator takes it anew at a reset).
* ``AutoresetMode.SAME_STEP``: the ending step resets it at once; ``info["final_obs"]`` and
  ``info["final_info"]`` hold its last observation and step info (as SB3's VecEnv does).
* ``AutoresetMode.DISABLED``: ``reset(options={"reset_mask": mask})`` restarts the environments of
  ``mask``; stepping an ended one raises.

Seeding: ``reset(seed=s)`` seeds environment ``b`` with ``s + b`` (a list gives one seed each); an
unseeded reset continues every environment's generator. ``max_episode_steps`` truncates as
``TimeLimit`` does for ``gym.make``. The infos are merged with Gymnasium's own ``_add_info`` (a value
array and a ``_key`` mask per key).
"""

from __future__ import annotations

import copy
from typing import Any

import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from .frontend import check_reset_options, real_array
from .physics.validation import integer_at_least

__all__ = ["BatchedVectorEnv", "autoreset_mode", "check_vector_arguments", "vector_seeds"]


def autoreset_mode(mode: Any) -> AutoresetMode:
    """``mode`` as an ``AutoresetMode`` (the enum or its value, e.g. ``"NextStep"``)."""
    try:
        return AutoresetMode(mode)
    except ValueError:
        names = [m.value for m in AutoresetMode]
        raise ValueError(f"autoreset_mode: expected one of {names} (or an AutoresetMode), got {mode!r}") from None


def _is_seed(s: Any) -> bool:
    return isinstance(s, int | np.integer) and not isinstance(s, bool) and s >= 0


def vector_seeds(seed: Any, n: int) -> list[int | None]:
    """Per-environment seeds of ``reset(seed=...)``: ``None``, ``s`` (``s + b``) or a list of ``n``
    (integers >= 0, or ``None`` for an environment whose generator continues)."""
    if seed is None:
        return [None] * n
    if _is_seed(seed):
        return [int(seed) + b for b in range(n)]
    if isinstance(seed, list | tuple) and len(seed) == n and all(s is None or _is_seed(s) for s in seed):
        return [None if s is None else int(s) for s in seed]
    raise ValueError(f"seed: expected None, an integer >= 0 or a list of {n} of them (or None), got {seed!r}")


def check_vector_arguments(num_envs: Any, render_mode: Any) -> int:
    """``num_envs`` (an integer >= 1) as an int; ``render_mode`` must be ``None`` or ``"rgb_array"``
    (checked before a subclass builds its core)."""
    num_envs = integer_at_least("", "num_envs", num_envs, 1)
    if render_mode not in (None, "rgb_array"):
        raise ValueError(f"render_mode: expected None or 'rgb_array', got {render_mode!r}")
    return int(num_envs)


def _positive_int_or_none(value: Any, name: str) -> int | None:
    if value is None:
        return None
    return integer_at_least("", name, value, 1)


class BatchedVectorEnv(VectorEnv):
    """The vector-env mechanism; subclasses call :meth:`_setup` and implement the hooks below."""

    def _setup(
        self,
        num_envs: int,
        single_observation_space: spaces.Space,
        single_action_space: spaces.Box,
        render_mode: str | None,
        max_episode_steps: int | None,
        mode: Any,
    ) -> None:
        self.num_envs = num_envs
        self.autoreset_mode = autoreset_mode(mode)
        self.max_episode_steps = _positive_int_or_none(max_episode_steps, "max_episode_steps")
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "autoreset_mode": self.autoreset_mode}
        self.single_observation_space = single_observation_space
        self.single_action_space = single_action_space
        self.observation_space = batch_space(single_observation_space, num_envs)
        self.action_space = batch_space(single_action_space, num_envs)
        self._pending = np.zeros(num_envs, dtype=bool)  # NEXT_STEP: restart at the next call
        self._obs: np.ndarray | None = None
        self._renderers: list[Any] | None = None

    # ------------------------------------------------------------------ hooks
    def _reset_rows(self, mask: np.ndarray, seeds: list[int | None]) -> tuple[np.ndarray, dict[int, dict]]:
        """Reset the environments of ``mask`` (all: a full reset); observations ``(B, ...)`` (the rows
        of ``mask`` are new) and the reset info of each reset environment."""
        raise NotImplementedError

    def _step_rows(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, Any]:
        """Step the core: observations, rewards, terminations, truncations ``(B, ...)``, and a callable
        ``info(b)`` giving environment ``b``'s step info (``None`` with ``info_level="minimal"``: no
        step or reset infos, only the autoreset keys)."""
        raise NotImplementedError

    def _episode_steps(self) -> np.ndarray:
        """Steps since each environment's reset ``(B,)``."""
        raise NotImplementedError

    def _generator(self, b: int) -> np.random.Generator:
        """The generator that environment ``b``'s next episode is drawn from."""
        raise NotImplementedError

    def _set_generator(self, b: int, generator: np.random.Generator) -> None:
        """Make ``generator`` environment ``b``'s (what its next reset draws from)."""
        raise NotImplementedError

    def _hold(self, mask: np.ndarray) -> None:
        """Make the core refuse to step the environments of ``mask`` until they are reset (DISABLED)."""
        raise NotImplementedError

    def _renderer(self, b: int) -> Any:
        """A renderer of environment ``b`` (``reset``, ``record``, ``render``, ``close``)."""
        raise NotImplementedError

    # ------------------------------------------------------------------ the API
    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        """Reset every environment, or those of ``options["reset_mask"]`` (a bool array ``(B,)``)."""
        check_reset_options(options, type(self).__name__)
        seeds = vector_seeds(seed, self.num_envs)
        mask = np.ones(self.num_envs, dtype=bool)
        if options is not None and "reset_mask" in options:
            mask = np.asarray(options["reset_mask"])
            if mask.dtype != np.bool_ or mask.shape != (self.num_envs,) or not mask.any():
                raise ValueError(f"reset_mask: expected a bool array of shape ({self.num_envs},) with an entry set")
        if self._obs is None and not mask.all():
            raise RuntimeError(f"{type(self).__name__}: reset_mask before the first full reset()")
        obs, infos = self._reset_rows(mask, seeds)
        self._obs = obs if self._obs is None else np.where(_rows(mask, obs), obs, self._obs)
        self._pending[mask] = False
        self._restart_renderers(mask)
        merged: dict[str, Any] = {}
        for b in sorted(infos):
            merged = self._add_info(merged, infos[b], b)
        return self._obs.copy(), merged

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """One step of every environment (``actions (B, ...)``; see the module docstring)."""
        if self._obs is None:
            raise RuntimeError(f"{type(self).__name__}: step() called before reset()")
        a = real_array(actions, "actions")
        want = self.action_space.shape
        if a.shape != want:
            raise ValueError(f"actions: expected shape {want}, got {a.shape}")
        pending = self._pending.copy()
        saved = {}
        if pending.any():  # NEXT_STEP: a valid state to step with the batch, discarded below
            a = a.copy()
            a[pending] = 0.0  # a restarting environment's action is ignored (as SyncVectorEnv does), not checked
            # the whole generator: a reset may spawn children, whose counter is not in bit_generator.state
            saved = {b: copy.deepcopy(self._generator(b)) for b in np.flatnonzero(pending)}
            self._reset_rows(pending, [None] * self.num_envs)
        try:
            obs, reward, terminated, truncated, info_of = self._step_rows(a)
        except BaseException:  # a rejected step leaves no trace: the next call restarts from the same draws
            for b, generator in saved.items():
                self._set_generator(b, generator)
            raise
        reward = np.asarray(reward, dtype=np.float64).copy()
        terminated, truncated = terminated.copy(), truncated.copy()
        if self.max_episode_steps is not None:
            truncated |= self._episode_steps() >= self.max_episode_steps  # also when it terminates: TimeLimit's rule
        done = (terminated | truncated) & ~pending
        same_step = self.autoreset_mode == AutoresetMode.SAME_STEP
        infos: dict[str, Any] = {}
        for b in np.flatnonzero(~pending if info_of is not None else done & same_step):
            info = {} if info_of is None else info_of(b)  # a restarting environment shows its reset info instead
            infos = self._add_info(infos, {"final_obs": obs[b].copy(), "final_info": info} if same_step and done[b]
                                   else info, b)  # fmt: skip
        if self._renderers is not None:
            for r in self._renderers:
                r.record()
        if pending.any():
            for b, generator in saved.items():
                self._set_generator(b, generator)
            obs, infos = self._restart(pending, obs, infos)
            reward[pending], terminated[pending], truncated[pending] = 0.0, False, False
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            self._pending = done
        elif self.autoreset_mode == AutoresetMode.DISABLED:  # an ended one (also by max_episode_steps) waits
            self._hold(done)
        elif done.any():
            obs, infos = self._restart(done, obs, infos)
        self._obs = obs
        return obs.copy(), reward, terminated, truncated, infos

    def _restart(self, mask: np.ndarray, obs: np.ndarray, infos: dict[str, Any]) -> tuple[np.ndarray, dict]:
        """Reset the environments of ``mask``: their first observations replace theirs in ``obs``, their
        reset infos go into ``infos``."""
        new, reset_infos = self._reset_rows(mask, [None] * self.num_envs)
        for b in sorted(reset_infos):
            infos = self._add_info(infos, reset_infos[b], b)
        self._restart_renderers(mask)
        return np.where(_rows(mask, obs), new, obs), infos

    # ------------------------------------------------------------------ rendering
    def _restart_renderers(self, mask: np.ndarray) -> None:
        if self._renderers is not None:
            for b in np.flatnonzero(mask):
                self._renderers[b].reset()

    def render(self) -> tuple[np.ndarray, ...] | None:
        """One frame per environment (``render_mode="rgb_array"``), else ``None``."""
        if self.render_mode != "rgb_array" or self._obs is None:
            return None
        if self._renderers is None:
            self._renderers = [self._renderer(b) for b in range(self.num_envs)]
            for r in self._renderers:
                r.reset()
        return tuple(r.render() for r in self._renderers)

    def close_extras(self, **kwargs: Any) -> None:
        if getattr(self, "_renderers", None) is not None:  # (also when the constructor raised)
            for r in self._renderers:
                r.close()
            self._renderers = None


def _rows(mask: np.ndarray, like: np.ndarray) -> np.ndarray:
    """``mask (B,)`` shaped to broadcast over the rows of ``like (B, ...)``."""
    return mask.reshape((-1,) + (1,) * (like.ndim - 1))
