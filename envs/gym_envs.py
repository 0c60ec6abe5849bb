"""Gymnasium (single-agent) forms of the union-boundary task, thin over the core.

* :class:`UnionBoundaryGymEnv`: centralised control of all ``N`` vehicles; observation
  the concatenated per-vehicle observations ``(N * obs_dim,)`` (vehicle 0 first, fields
  as in :mod:`.union_boundary_core`), action ``(N * 6,)`` in ``[-1, 1]`` (vehicle ``i``
  is ``action[6 i : 6 i + 6]``), reward the mean of the vehicles' rewards (and each
  ``info["reward_terms"]`` entry the mean of that term, so they add up to the reward).
* :class:`RegionTrackingGymEnv`: one vehicle, by default vehicle 3 of ``ismail2012``
  (its initial position and slot: the sphere top) alone; observation ``(obs_dim,)``,
  action ``(6,)``.

``info_level="numeric"``: the info holds fixed numeric entries only, the same keys at reset
and every step (floats averaged over the vehicles, counts summed;
:func:`~shoal.envs.infos.numeric_keys`). Both accept the same keyword arguments as
:class:`~shoal.envs.union_boundary_v0.UnionBoundaryEnv` (reward options, ``residual``,
scenario overrides, ...). Registered ids (see :mod:`.registration`):
``shoal/UnionBoundary-v0``, ``shoal/UnionBoundaryResidual-v0``, ``shoal/RegionTracking-v0``,
``shoal/RegionTrackingResidual-v0``.
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from .frontend import check_reset_options, real_array
from .infos import check_info_level, numeric_infos, numeric_reset_info
from .physics.validation import integer_at_least
from .rendering import RenderingMixin, UnionBoundaryRenderer
from .tasks.scenarios import Scenario, auv_scenario
from .union_boundary_core import UnionBoundaryCore, split_kwargs, world_seed

__all__ = [
    "RegionTrackingGymEnv",
    "UnionBoundaryGymEnv",
    "centralised_info",
    "centralised_reset_info",
    "centralised_spaces",
    "single_vehicle_scenario",
]


def single_vehicle_scenario(
    scenario: str | Scenario = "ismail2012", vehicle: int = 3, vehicle_model: str | None = None, **overrides: Any
) -> Scenario:
    """A one-vehicle variant of ``scenario`` keeping vehicle ``vehicle``'s initial pose
    and slot (and the boundaries, reference and disturbances); ``overrides`` on top.
    ``vehicle`` is an index; the scenario field of the same name (the vehicle model, e.g.
    ``"remus100"``) is ``vehicle_model`` here."""
    base = auv_scenario(scenario)
    n = base.n_vehicles
    if isinstance(vehicle, str):
        raise ValueError(f"vehicle: the index of the vehicle to keep, in [0, {n}), got {vehicle!r} "
                         "(the vehicle model is vehicle_model=...)")  # fmt: skip
    if integer_at_least("", "vehicle", vehicle, 0) >= n:
        raise ValueError(f"vehicle: expected an index in [0, {n}), got {vehicle!r}")
    if vehicle_model is not None:
        overrides["vehicle"] = vehicle_model
    single: dict[str, Any] = {
        "name": f"{base.name}-single{vehicle}",
        "initial_positions": (base.initial_positions[vehicle],),
        "slots": (base.slots[vehicle],),
        "initial_euler": None if base.initial_euler is None else (base.initial_euler[vehicle],),
    }
    single.update(overrides)
    return base.with_overrides(**single)


def centralised_reset_info(core: UnionBoundaryCore, info_level: str) -> dict[str, Any]:
    """The reset info of the centralised envs (``info_level`` ``"full"`` or ``"numeric"``)."""
    if info_level == "numeric":
        return numeric_reset_info(core.info_keys, 0, numpy=True)
    return {"termination_reason": "", "steps": 0}


def centralised_info(out: Any, b: int, info_level: str, core: UnionBoundaryCore) -> dict[str, Any]:
    """Environment ``b``'s step info of the centralised envs from the core's step output ``out``:
    reward terms averaged over the vehicles, counts summed, per-vehicle arrays kept."""
    if info_level == "numeric":
        return numeric_infos(out, core.info_keys, mean=True)[b][0]
    return {
        "reward_terms": {k: float(v[b].mean()) for k, v in out.reward_terms.items()},
        "union_potential": out.union_potential[b].copy(),
        "on_boundary": out.on_boundary[b].copy(),
        "collisions": int(out.collisions[b].sum()),
        "clipped_actions": int(out.clipped_actions[b].sum()),
        "termination_reason": out.termination_reason[b],
        "steps": int(out.steps[b]),
        **{k: v[b].copy() for k, v in out.extra.items()},
    }


def centralised_spaces(core: UnionBoundaryCore) -> tuple[spaces.Box, spaces.Box]:
    """Observation ``(N * obs_dim,)`` and action ``(N * 6,)`` spaces of one centralised env."""
    n, d = core.n_vehicles, core.obs_dim
    obs = spaces.Box(np.tile(core.obs_low, n), np.tile(core.obs_high, n), (n * d,), np.float32)
    return obs, spaces.Box(-1.0, 1.0, (n * 6,), np.float32)


class _CoreGymEnv(RenderingMixin, gym.Env):
    """Shared Gymnasium adapter over a :class:`UnionBoundaryCore` with ``n_envs = 1``."""

    metadata: ClassVar[dict[str, Any]] = {"render_modes": ["human", "rgb_array"], "render_fps": 20}

    def __init__(self, scenario: str | Scenario, render_mode: str | None, kwargs: dict[str, Any]) -> None:
        kwargs = dict(kwargs)
        self.info_level = check_info_level(kwargs.pop("info_level", "full"))
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode: expected one of {self.metadata['render_modes']} or None, got {render_mode!r}"
            )
        core_kwargs, overrides = split_kwargs(kwargs)
        self.core = UnionBoundaryCore(scenario, 1, overrides, **core_kwargs)
        self.scenario = self.core.scenario
        self.render_mode = render_mode
        self.metadata = dict(self.metadata, render_fps=max(1, round(1.0 / self.scenario.dt)))
        self.observation_space, self.action_space = centralised_spaces(self.core)
        self._renderer: UnionBoundaryRenderer | None = None

    @property
    def world(self):
        return self.core.world

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        check_reset_options(options, type(self).__name__)
        super().reset(seed=seed)
        obs = self.core.reset([world_seed(seed, self.np_random, self.core.started)])
        self._render_reset()
        if self.render_mode == "human":
            self.render()
        return obs[0].reshape(-1), centralised_reset_info(self.core, self.info_level)

    def step(self, action: Any):
        n = self.core.n_vehicles
        a = real_array(action, "action")
        if a.shape != (n * 6,):
            raise ValueError(f"action: expected shape {(n * 6,)}, got {a.shape}")
        if not np.isfinite(a).all():  # named by flat index: the single vehicle of RegionTracking is no auv_i
            raise ValueError(f"action: non-finite values at indices {np.flatnonzero(~np.isfinite(a)).tolist()}")
        out = self.core.step(a.reshape(1, n, 6))
        self._render_step()
        obs, term, trunc = out.obs[0].reshape(-1), bool(out.terminated[0]), bool(out.truncated[0])
        return obs, float(out.reward[0].mean()), term, trunc, centralised_info(out, 0, self.info_level, self.core)


class UnionBoundaryGymEnv(_CoreGymEnv):
    """All ``N`` vehicles controlled centrally (see the module docstring)."""

    def __init__(self, scenario: str | Scenario = "ismail2012", render_mode: str | None = None, **kwargs: Any):
        super().__init__(scenario, render_mode, kwargs)


class RegionTrackingGymEnv(_CoreGymEnv):
    """One vehicle tracking its slot on the union of boundaries.

    Args:
        scenario: the multi-vehicle scenario to take the vehicle from (``ismail2012``).
        vehicle: which vehicle's initial position and slot to keep (an index, default 3).
        vehicle_model: the scenario's ``vehicle`` field (the model, e.g. ``"remus100"``), which
            the index's name hides here; ``None`` keeps the scenario's.
        **kwargs: as :class:`UnionBoundaryGymEnv`; scenario overrides apply to the
            single-vehicle scenario.
    """

    def __init__(
        self,
        scenario: str | Scenario = "ismail2012",
        render_mode: str | None = None,
        vehicle: int = 3,
        vehicle_model: str | None = None,
        **kwargs: Any,
    ):
        info_level = kwargs.pop("info_level", "full")
        core_kwargs, overrides = split_kwargs(kwargs)
        single = single_vehicle_scenario(scenario, vehicle, vehicle_model, **overrides)
        super().__init__(single, render_mode, {**core_kwargs, "info_level": info_level})
