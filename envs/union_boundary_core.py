"""Batched core of the union-boundary RL environments (pure numpy, no RL library).

:class:`UnionBoundaryCore` owns one :class:`~shoal.envs.world.MultiAUVWorld` of ``B``
environments of ``N`` vehicles and computes everything the RL front ends need, for all
environments at once: observations ``(B, N, obs_dim)``, rewards ``(B, N)`` and their
terms, terminations and truncations ``(B,)`` and the info terms. The PettingZoo
``ParallelEnv`` (:mod:`.union_boundary_v0`, ``B = 1``), the Gymnasium envs
(:mod:`.gym_envs`, ``B = 1``) and the Stable-Baselines3 ``VecEnv`` (:mod:`.vec_env`,
any ``B``) are thin adapters over this class; none of them repeats its logic.

The per-vehicle observation (fields, bounds) is :mod:`.observation`'s, the reward terms
:mod:`.rewards`', the episode ends :mod:`.episode_end`'s; this class measures, controls,
steps the world and hands those units their inputs.

Action of vehicle ``i``: a generalised body-frame force ``a`` in ``[-1, 1]^6`` (finite
values outside are clipped and counted), ``tau = a * tau_max`` with ``tau_max`` the
per-axis reach of the thrusters (``plant.thrusters.tau_max``). With ``residual=True``:
``tau = tau_controller + residual_scale * a * tau_max``; ``a = 0`` reproduces the
controller exactly. The controller is called once per step on the measured state when
the observation is formed (so the observation holds the force it adds).

Rewards are evaluated on the true state; the terms are in ``info["reward_terms"]``.
Episode end: truncated at the horizon (``max_cycles`` if given, else
``scenario.max_steps``), terminated as :mod:`.episode_end` says; the reason is
``info["termination_reason"]``. A non-finite state is replaced by a finite placeholder for
the observation and the reward (``P_T`` is then taken as ``1e12``).
"""

from __future__ import annotations

import numbers
import sys
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .episode_end import EpisodeEnd
from .frontend import CORE_KWARGS, split_kwargs, world_seed
from .infos import StepOutput, numeric_keys, numeric_reset_info
from .observation import (
    ObservationBuilder,
    ObservationInputs,
    ObservationLayout,
    nearest_obstacle_offset,
    neighbour_view,
)
from .physics.state import VehicleState
from .physics.validation import UnknownKeywordError, integer_at_least, real_array
from .rewards import REWARDS, RewardTerms
from .task_terms import finite_envs, sanitise, union_terms
from .tasks.field_types import parse_bool
from .tasks.scenarios import Scenario, auv_scenario
from .world import MultiAUVWorld

Array = NDArray[np.float64]

__all__ = ["CORE_KWARGS", "REWARDS", "StepOutput", "UnionBoundaryCore", "split_kwargs", "world_seed"]


class UnionBoundaryCore:
    """Observations, rewards and episode ends of ``B`` union-boundary environments.

    Args:
        scenario: a :class:`Scenario` or registered name.
        n_envs: batch size ``B``.
        scenario_overrides: fields replaced in the scenario (validated by
            :func:`get_scenario`; an unknown one raises ``UnknownKeywordError``, a ``TypeError``).
        reward: ``"shaped"`` or ``"dense"`` (:mod:`.rewards`).
        team_reward: every vehicle gets its environment's mean reward.
        residual: add the analytic controller's force to the scaled action.
        residual_controller: controller name (:func:`shoal.controllers.make_controller`).
        residual_scale: scale of the residual action (fraction of ``tau_max``).
        terminate_on_collision: end the episode when two vehicles come too close.
        max_cycles: horizon in steps (default ``scenario.max_steps``).
        gamma, p0, on_boundary_bonus, effort_weight, collision_penalty: reward terms.
        max_offset: distance from the own slot (m) beyond which the episode terminates.
        n_neighbours: neighbours in the observation (``k``).
    """

    def __init__(
        self,
        scenario: Scenario | str = "ismail2012",
        n_envs: int = 1,
        scenario_overrides: dict[str, Any] | None = None,
        *,
        reward: str = "shaped",
        team_reward: bool = False,
        residual: bool = False,
        residual_controller: str = "adaptive",
        residual_scale: float = 0.3,
        terminate_on_collision: bool = False,
        max_cycles: int | None = None,
        gamma: float = 0.99,
        p0: float = 1.0,
        on_boundary_bonus: float = 0.1,
        effort_weight: float = 0.01,
        collision_penalty: float = 1.0,
        max_offset: float = 50.0,
        n_neighbours: int = 2,
    ) -> None:
        try:
            self.scenario = auv_scenario(scenario, **(scenario_overrides or {}))
        except UnknownKeywordError as exc:
            raise UnknownKeywordError(f"{exc}; env options: {sorted(CORE_KWARGS)}") from None
        self.rewards = RewardTerms(reward, team_reward, gamma, p0, on_boundary_bonus, effort_weight, collision_penalty)
        real = isinstance(residual_scale, numbers.Real) and not isinstance(residual_scale, bool)
        if not (real and 0 <= residual_scale <= sys.float_info.max):  # also NaN, inf and 10**400
            raise ValueError(f"residual_scale: must be finite and >= 0, got {residual_scale!r}")
        self.episode_end = EpisodeEnd(max_offset, terminate_on_collision)
        self.residual = parse_bool(residual, "residual")
        self.residual_controller = residual_controller
        self.residual_scale = float(residual_scale)
        self.n_neighbours = integer_at_least("", "n_neighbours", n_neighbours, 0)
        self.max_cycles = max_cycles  # validated by the setter

        self.world = MultiAUVWorld(self.scenario, n_envs)
        self.n_envs, self.n_vehicles = self.world.n_envs, self.world.n_vehicles
        self.batch_shape = self.world.batch_shape
        thrusters = self.world.plant.thrusters
        if thrusters is None:
            raise ValueError(f"vehicle {self.scenario.vehicle!r} has no thrusters: tau_max unknown")
        self.tau_max = np.asarray(thrusters.tau_max, dtype=float)
        self.slots = np.asarray(self.scenario.slots, dtype=float)
        self.controller = None
        self._uses_nominal = residual_controller != "oracle"
        from shoal.controllers.registry import CONTROLLERS, make_controller

        if residual_controller not in CONTROLLERS:  # checked with residual off too, not first when it is turned on
            raise ValueError(f"residual_controller: unknown {residual_controller!r}; known: {sorted(CONTROLLERS)}")
        if self.residual:
            self.controller = make_controller(residual_controller, self.scenario, self.world.plant)

        layout = ObservationLayout(
            len(self.scenario.boundaries), self.n_neighbours, self.residual, self.world.obstacles is not None,
            self.episode_end.max_offset, float(np.max(np.abs(self.slots))), self.world.links is not None,
        )  # fmt: skip
        self.observations = ObservationBuilder(layout)
        self.obs_fields = layout.fields
        self.obs_slices = self.observations.slices
        self.obs_dim = self.observations.dim
        self.obs_low, self.obs_high = self.observations.low, self.observations.high

        self._extra_keys: tuple[str, ...] = ("filter_active", "filter_change") if self.world.safety else ()
        self._started = False
        self._done = np.ones(self.n_envs, dtype=bool)
        self._phi = np.zeros(self.batch_shape)
        self._tau_c = np.zeros((*self.batch_shape, 6))
        self._measured = np.zeros((*self.batch_shape, 13))
        self._obs = np.zeros((*self.batch_shape, self.obs_dim), dtype=np.float32)

    # ------------------------------------------------------------------ properties
    reward_kind = property(lambda self: self.rewards.kind)
    team_reward = property(lambda self: self.rewards.team)

    @property
    def max_offset(self) -> float:
        return self.episode_end.max_offset

    @property
    def terminate_on_collision(self) -> bool:
        return self.episode_end.terminate_on_collision

    @property
    def max_cycles(self) -> int | None:
        return self._max_cycles

    @max_cycles.setter
    def max_cycles(self, value: int | None) -> None:
        self._max_cycles = None if value is None else integer_at_least("", "max_cycles", value, 1)

    @property
    def horizon(self) -> int:
        """Steps per episode: ``max_cycles`` if set, else ``scenario.max_steps``."""
        return self._max_cycles if self._max_cycles is not None else self.scenario.max_steps

    @property
    def started(self) -> bool:
        """Whether :meth:`reset` has been called once."""
        return self._started

    @property
    def done(self) -> NDArray[np.bool_]:
        """``(B,)``: the environment's episode has ended (it must be reset before stepping)."""
        return self._done.copy()

    def mark_ended(self, mask: Any) -> None:
        """End the episodes of ``mask (B,)`` (a front end's own time limit): they must be reset to step."""
        self._done |= np.asarray(mask, dtype=bool)

    @property
    def observation(self) -> NDArray[np.float32]:
        """The latest observations ``(B, N, obs_dim)``."""
        return self._obs

    @property
    def measured(self) -> Array:
        """The measured state ``(B, N, 13)`` the current observation was formed from."""
        return self._measured

    @property
    def controller_force(self) -> Array:
        """The residual controller's force ``(B, N, 6)`` (N, N m) for the current
        observation (zeros without ``residual``)."""
        return self._tau_c

    # ------------------------------------------------------------------ episodes
    def reset(self, seeds: list[int | None] | None = None) -> NDArray[np.float32]:
        """Reset every environment (``seeds[b]`` seeds environment ``b``; ``None`` keeps
        its generator running); returns the observations ``(B, N, obs_dim)``."""
        self.world.reset(seeds)
        if self.controller is not None:
            nominal = list(self.world.nominal) if self._uses_nominal else None
            self.controller.reset(self.batch_shape, nominal=nominal)
        self._started = True
        self._after_reset(list(range(self.n_envs)))
        return self._obs.copy()

    def reset_envs(self, env_ids: list[int], seeds: list[int | None] | None = None) -> NDArray[np.float32]:
        """Reset some environments (auto-reset); the others are untouched, including
        their generators and the controller's state. Returns all observations."""
        env_ids = [int(b) for b in env_ids]
        if not self._started or len(env_ids) == self.n_envs:
            if seeds is None:
                seeds = [None] * len(env_ids)
            full = [None] * self.n_envs
            for b, s in zip(env_ids, seeds, strict=True):
                full[b] = s
            return self.reset(full)
        if not env_ids:
            return self._obs.copy()
        self.world.reset_envs(env_ids, seeds)
        if self.controller is not None and self._uses_nominal and hasattr(self.controller, "reset_envs"):
            self.controller.reset_envs(env_ids, [self.world.nominal[b] for b in env_ids])
        self._after_reset(env_ids)
        return self._obs.copy()

    def _after_reset(self, env_ids: list[int]) -> None:
        ids = np.asarray(env_ids, dtype=int)
        partial = len(env_ids) < self.n_envs
        measured = self.world.measure(env_ids if partial else None)
        if partial:
            data = self._measured.copy()
            data[ids] = measured.data[ids]
            measured = VehicleState(data)
        self._control(measured, env_ids if partial else None)
        phi = self.rewards.potential(self._union(self.world.state)[0])
        self._phi[ids] = phi[ids]
        obs = self._observe(measured)
        self._obs[ids] = obs[ids]
        self._measured[ids] = measured.data[ids]
        self._done[ids] = False

    # ------------------------------------------------------------------ internals
    def _control(self, measured: VehicleState, env_ids: list[int] | None) -> None:
        """Controller force for the (measured) state, stored in ``self._tau_c``. With
        ``env_ids`` only those rows are updated and the controller's per-environment
        state (e.g. adaptive estimates) of every other environment is kept."""
        if self.controller is None:
            return
        finite = finite_envs(measured)
        ctrl = self.controller
        saved = ctrl.batched_arrays() if env_ids is not None else {}
        tau = np.asarray(ctrl(sanitise(measured), self.world.reference(), self.world.time), dtype=float)
        tau = np.where(finite[:, None, None], tau, 0.0)
        if env_ids is None:
            self._tau_c = tau
            return
        ids = np.asarray(env_ids, dtype=int)
        keep = np.ones(self.n_envs, dtype=bool)
        keep[ids] = False
        ctrl.restore_envs(saved, keep)
        self._tau_c[ids] = tau[ids]

    def _union(self, state: VehicleState) -> tuple[Array, Array, Array]:
        """:func:`~.task_terms.union_terms` of a state at the current reference."""
        w = self.world
        return union_terms(w.task.union, state, w.reference().position, w.task, w.time)

    def _observe(self, measured: VehicleState, union: tuple[Array, Array, Array] | None = None) -> NDArray[np.float32]:
        """Observations ``(B, N, obs_dim)`` of a measured state (:mod:`.observation`);
        ``union`` is :meth:`_union` of that state when already computed."""
        st = sanitise(measured)
        ref = self.world.reference()
        k = min(self.n_neighbours, self.n_vehicles - 1)
        estimate = self.world.links.estimate(self.world.time) if self.world.links is not None else None
        neighbours, age = neighbour_view(st, estimate, k)
        geometry = self.world.obstacle_geometry(st)
        return self.observations.build(
            ObservationInputs(
                state=st,
                finite=finite_envs(measured),
                slot_offset=st.position - ref.position - self.slots,
                union=self._union(measured) if union is None else union,
                target_velocity=ref.velocity,
                time_fraction=np.minimum(self.world.steps / self.horizon, 1.0),
                neighbours=neighbours,
                neighbour_age=age,
                controller_force=self._tau_c / self.tau_max if self.residual else None,
                obstacle_offset=None if geometry is None else nearest_obstacle_offset(geometry),
            )
        )

    # ------------------------------------------------------------------ stepping
    def check_actions(self, actions: Any) -> Array:
        """Validate ``actions (B, N, 6)``: shape and finiteness (``ValueError`` naming the
        agent ``auv_i``)."""
        a = real_array(actions, "actions")
        expected = (*self.batch_shape, 6)
        if a.shape != expected:
            raise ValueError(f"actions: expected shape {expected}, got {a.shape}")
        if not np.isfinite(a).all():
            b, i = (int(x) for x in np.argwhere(~np.isfinite(a).all(axis=-1))[0])
            where = f" of env {b}" if self.n_envs > 1 else ""
            raise ValueError(f"action for agent auv_{i}{where} contains non-finite values")
        return a

    def force_for(self, actions: Array) -> Array:
        """The generalised force ``(B, N, 6)`` (N, N m) that :meth:`step` demands for
        normalised actions already inside ``[-1, 1]``: ``a * tau_max``, or with
        ``residual`` the controller's force plus ``residual_scale * a * tau_max``."""
        tau = actions * self.tau_max
        if self.residual:
            tau = self._tau_c + self.residual_scale * tau
        return tau

    def step(self, actions: Any) -> StepOutput:
        """Advance every environment by one step with normalised actions ``(B, N, 6)``."""
        if not self._started:
            raise RuntimeError("step() called before reset()")
        if self._done.any():
            envs = np.flatnonzero(self._done).tolist()
            raise RuntimeError(f"step() called after the episode ended (environments {envs}); call reset()")
        a = self.check_actions(actions)
        outside = np.abs(a) > 1.0
        clipped = outside.sum(axis=-1)
        if outside.any():
            a = np.clip(a, -1.0, 1.0)
        w = self.world
        tau = self.force_for(a)
        result = w.step(tau) if w.safety is None else w.step(tau, sanitise(VehicleState(self._measured)))

        state = w.state
        nonfinite = ~finite_envs(state)
        true_union = self._union(state)
        p_t = true_union[0]
        phi = self.rewards.potential(p_t)
        on_boundary = p_t <= self.scenario.settle_tolerance
        with np.errstate(invalid="ignore"):  # non-finite states compare False
            collisions = (w.separations() < self.scenario.safety_distance).sum(axis=-1)
        terms = self.rewards.terms(phi, self._phi, on_boundary, a, collisions)
        reward = self.rewards.total(terms)
        self._phi = phi
        slot_offset = state.position - (w.reference().position + self.slots)
        terminated, truncated, reasons = self.episode_end.evaluate(
            nonfinite, slot_offset, collisions, w.steps, self.horizon
        )

        measured = w.measure()
        self._control(measured, None)
        self._obs = self._observe(measured, true_union if measured is state else None)
        self._measured = measured.data.copy()
        self._done = terminated | truncated
        return StepOutput(
            obs=self._obs.copy(),
            reward=reward,
            terminated=terminated,
            truncated=truncated,
            reward_terms=terms,
            union_potential=p_t,
            on_boundary=on_boundary,
            collisions=collisions.astype(np.int64),
            clipped_actions=clipped.astype(np.int64),
            termination_reason=reasons,
            steps=w.steps.copy(),
            extra={}
            if result.filtered is None
            else {"filter_active": result.filtered.active.astype(float), "filter_change": result.filtered.change},
        )

    @property
    def info_keys(self) -> tuple[str, ...]:
        """Keys of the ``"numeric"`` info level (:func:`~.infos.numeric_keys`)."""
        return numeric_keys(self.rewards.names, self._extra_keys)

    def reset_info(self, b: int, i: int, level: str = "full") -> dict[str, Any]:
        """Info of vehicle ``i`` of environment ``b`` right after a reset (``level``
        ``"full"`` or ``"numeric"``)."""
        if level == "numeric":
            return numeric_reset_info(self.info_keys, int(self.world.steps[b]))
        return {"termination_reason": "", "steps": int(self.world.steps[b])}

    def state(self, b: int = 0) -> NDArray[np.float32]:
        """Global state of environment ``b`` for centralised critics: the concatenated
        observations of its vehicles ``(N * obs_dim,)``."""
        return self._obs[b].reshape(-1).copy()
