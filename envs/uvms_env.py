"""Gymnasium environment for UVMS sub-region tracking, optionally on top of the analytic law.

:class:`UVMSSubRegionEnv` is one environment of a :class:`~shoal.envs.uvms_core.UVMSCore`
(``B = 1``), which holds the action, observation, reward and termination definitions (see
its module docstring: finite observation bounds, ``info["reward_terms"]`` that add up to the
reward, ``ValueError`` for NaN / inf / wrongly shaped actions, ``RuntimeError`` for a step
after the end of an episode). Registered as ``shoal/UVMSSubRegion-v0`` (``action_mode="force"``)
and ``shoal/UVMSSubRegionResidual-v0`` (``"residual"``).

``render_mode="rgb_array"`` draws the vertical (north-down) plane: the vehicle, the arm and
its end-effector, both sub-regions and the vehicle's trail (:mod:`.uvms_rendering`);
:func:`~shoal.envs.rendering.save_animation` writes frames as a GIF.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .frontend import check_keywords, check_reset_options, real_array
from .infos import check_info_level
from .uvms_core import UVMSCore
from .uvms_infos import uvms_reset_info, uvms_step_info
from .uvms_rendering import UVMSRenderer

__all__ = ["UVMSSubRegionEnv"]


class UVMSSubRegionEnv(gym.Env):
    """Single UVMS, sub-region tracking, residual (or direct) generalised-force actions.

    Keyword arguments are those of :class:`~shoal.envs.uvms_core.UVMSCore` (``scenario``,
    ``action_mode``, ``duration``, ``residual_scale``, ``force_scale``, ``reward_scale``,
    ``action_cost``, ``attitude_weight``, ``outside_weight``, ``inside_bonus``, ``vehicle_margin``,
    ``margin_weight``, ``max_vehicle_distance``,
    ``termination_penalty``, ``init_noise``, ``offset_integral_time``, ``disturbance_observer_time``,
    ``scenario_options``,
    ``controller_overrides``; another is an ``UnknownKeywordError``) plus
    ``render_mode`` (``None`` or ``"rgb_array"``) and ``info_level`` (``"full"`` or ``"numeric"``,
    :mod:`.uvms_infos`).
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}  # noqa: RUF012 - gymnasium convention

    def __init__(
        self,
        scenario: str = "uvms-sim1",
        action_mode: str = "residual",
        render_mode: str | None = None,
        info_level: str = "full",
        **kwargs: Any,
    ) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode: expected None or 'rgb_array', got {render_mode!r}")
        self.info_level = check_info_level(info_level)
        check_keywords("UVMSSubRegionEnv()", kwargs, UVMSCore, skip=4)
        self.core = UVMSCore(scenario, 1, action_mode, **kwargs)
        self.scenario = self.core.scenario
        self.params = self.core.params
        self.action_mode = self.core.action_mode
        self.duration = self.core.duration
        self.render_mode = render_mode
        self.action_space = spaces.Box(-1.0, 1.0, shape=(self.core.n_dof,), dtype=np.float32)
        self.observation_space = spaces.Box(self.core.obs_low, self.core.obs_high, dtype=np.float32)
        self.obs_size = self.core.obs_size
        self.metadata = {**self.metadata, "render_fps": round(1.0 / self.scenario.env_dt)}
        self._renderer: UVMSRenderer | None = None

    @property
    def world(self):
        """The :class:`~shoal.envs.uvms_world.UVMSWorld` of one environment."""
        return self.core.world

    @property
    def controller(self):
        """The analytic law (``None`` with ``action_mode="force"``)."""
        return self.core.world.controller

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        check_reset_options(options, type(self).__name__)
        super().reset(seed=seed)
        obs, clipped = self.core.reset_all([self.np_random])
        if self._renderer is not None:
            self._renderer.reset()
        return obs[0], uvms_reset_info(int(clipped[0]), self.info_level)

    def step(self, action):
        a = real_array(action, "action")
        if a.shape != (self.core.n_dof,):
            raise ValueError(f"action: expected shape {(self.core.n_dof,)}, got {a.shape}")
        res = self.core.step(a[None])
        if self._renderer is not None:
            self._renderer.record()
        info = uvms_step_info(self.core, res, 0, self.info_level)
        return res["obs"][0], float(res["reward"][0]), bool(res["terminated"][0]), bool(res["truncated"][0]), info

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("UVMSSubRegionEnv.render: no render_mode was given")
            return None
        if self._renderer is None:
            self._renderer = UVMSRenderer(self.core.world)
            self._renderer.reset()
        return self._renderer.render()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
