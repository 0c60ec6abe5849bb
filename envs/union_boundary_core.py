"""Batched core of the union-boundary RL environments (pure numpy, no RL library).

:class:`UnionBoundaryCore` owns one :class:`~shoal.envs.world.MultiAUVWorld` of ``B``
environments of ``N`` vehicles and computes everything the RL front ends need, for all
environments at once: observations ``(B, N, obs_dim)``, rewards ``(B, N)`` and their
terms, terminations and truncations ``(B,)`` and the info terms. The PettingZoo
``ParallelEnv`` (:mod:`.union_boundary_v0`, ``B = 1``), the Gymnasium envs
(:mod:`.gym_envs`, ``B = 1``) and the Stable-Baselines3 ``VecEnv`` (:mod:`.vec_env`,
any ``B``) are thin adapters over this class; none of them repeats its logic.

Observation of vehicle ``i`` (float32, all vectors in the NED frame unless said
otherwise; computed from the *measured* state, i.e. with the scenario's sensor noise):

====================  ====  ==============================================================
field                 size  meaning
====================  ====  ==============================================================
``slot_offset``       3     ``eta1_i - (eta_d1 + slot_i)`` (m, NED): offset from own slot
``boundary_log1p``    L     ``log1p(P_l)`` for each boundary ``l`` (factors of ``P_T``)
``descent_dir``       3     unit vector along ``-grad P_T`` (NED); zeros where the gradient is 0
``union_log1p``       1     ``log1p(P_T)``
``body_velocity``     6     ``nu = [u v w p q r]`` (m/s, rad/s, body frame)
``euler``             3     ``[phi theta psi]`` (rad)
``target_velocity``   3     ``d eta_d1 / dt`` of the common reference (m/s, NED)
``neighbours``        6 k   per nearest neighbour (``k = 2``, nearest first): relative
                            position ``eta1_j - eta1_i`` (3) and relative NED velocity
                            ``R_j v_j - R_i v_i`` (3); zero-padded when ``N - 1 < k``
``time_fraction``     1     ``steps / horizon`` in ``[0, 1]``
``controller_force``  6     (``residual=True`` only) the analytic controller's ``tau``
                            divided by ``tau_max`` per axis
====================  ====  ==============================================================

Every field is clipped to the finite bounds of the observation space: ``slot_offset`` to
``+-max_offset`` (beyond it the episode terminates), potentials to ``log1p(1e12)``,
velocities to ``+-20`` (relative: ``+-40``), Euler angles to ``+-pi``, relative positions
to ``+-(2 max_offset + 2 max|slot|)``, the controller force to ``+-100``. Non-finite
values (a diverged environment, which terminates) are replaced by zeros.

Action of vehicle ``i``: a generalised body-frame force ``a`` in ``[-1, 1]^6`` (finite
values outside are clipped and counted), ``tau = a * tau_max`` with ``tau_max`` the
per-axis reach of the thrusters (``plant.thrusters.tau_max``). With ``residual=True``:
``tau = tau_controller + residual_scale * a * tau_max``; ``a = 0`` reproduces the
controller exactly. The controller is called once per step on the measured state when
the observation is formed (so the observation holds the force it adds).

Reward of vehicle ``i`` with ``Phi(s) = -psi(P_T)``, ``psi(P) = log(1 + P / p0)``
(evaluated on the true state)::

    shaped:  gamma * Phi(s') - Phi(s)  + bonus - effort - collision
    dense:   Phi(s')                   + bonus - effort - collision

``bonus = on_boundary_bonus`` when ``P_T <= scenario.settle_tolerance``;
``effort = effort_weight * |a|^2 / 6`` (clipped action); ``collision =
collision_penalty`` for every other vehicle closer than ``scenario.safety_distance``.
With ``team_reward`` every vehicle gets the mean over the vehicles of its environment
(each term is averaged, so the terms still add up to the reward). The terms are in
``info["reward_terms"]`` (``shaping`` or ``potential``, ``on_boundary``, ``effort``,
``collision``), signed so that they sum to the reward.

Episode end (per environment, all vehicles together): truncated when ``steps`` reaches
the horizon (``max_cycles`` if given, else ``scenario.max_steps``); terminated on a
non-finite state (``"non_finite_state"``), a vehicle more than ``max_offset`` (50 m)
from its slot (``"out_of_bounds"``), or, with ``terminate_on_collision``, a collision
(``"collision"``); the reason is ``info["termination_reason"]``. A non-finite state is
replaced by a finite placeholder for the observation and the reward (``P_T`` is then
taken as ``1e12``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from .physics.state import VehicleState
from .physics.validation import UnknownKeywordError, non_negative_numbers, positive_number
from .tasks.scenarios import Scenario, get_scenario
from .world import MultiAUVWorld

Array = NDArray[np.float64]

REWARDS = ("shaped", "dense")
#: ``P_T`` used for a state that is not finite (or whose potential overflows).
BIG_POTENTIAL = 1e12
#: Observation bound of (relative) velocities (m/s, rad/s) and of the normalised
#: controller force; observations beyond the bounds are clipped.
VELOCITY_LIMIT = 20.0
CONTROLLER_LIMIT = 100.0
#: Finite stand-in for a non-finite measured state (level, at rest, at the origin).
_PLACEHOLDER = np.array([0.0, 0.0, 0.0, 1.0, 0, 0, 0, 0, 0, 0, 0, 0, 0])

#: Keyword arguments of the core (and of every front end) that are not scenario fields.
CORE_KWARGS = (
    "reward",
    "team_reward",
    "residual",
    "residual_controller",
    "residual_scale",
    "terminate_on_collision",
    "max_cycles",
    "gamma",
    "p0",
    "on_boundary_bonus",
    "effort_weight",
    "collision_penalty",
    "max_offset",
    "n_neighbours",
)


def split_kwargs(kwargs: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """Split front-end keyword arguments into ``(core_kwargs, scenario_overrides)``."""
    core = {k: v for k, v in kwargs.items() if k in CORE_KWARGS}
    overrides = {k: v for k, v in kwargs.items() if k not in CORE_KWARGS}
    return core, overrides


def world_seed(seed: int | None, np_random: np.random.Generator, started: bool) -> int | None:
    """The seed a front end passes to the world on ``reset(seed)``: ``seed`` itself; for
    the first unseeded reset one drawn from the env's ``np_random`` (entropy-seeded);
    ``None`` afterwards (the world's generator continues its stream)."""
    if seed is not None:
        return int(seed)
    if not started:
        return int(np_random.integers(0, 2**31 - 1))
    return None


@dataclass
class StepOutput:
    """What :meth:`UnionBoundaryCore.step` returns, batched over environments."""

    obs: NDArray[np.float32]  # (B, N, obs_dim)
    reward: Array  # (B, N)
    terminated: NDArray[np.bool_]  # (B,)
    truncated: NDArray[np.bool_]  # (B,)
    reward_terms: dict[str, Array]  # name -> (B, N)
    union_potential: Array  # (B, N) raw P_T (true state)
    on_boundary: NDArray[np.bool_]  # (B, N)
    collisions: NDArray[np.int64]  # (B, N)
    clipped_actions: NDArray[np.int64]  # (B, N) action components clipped this step
    termination_reason: list[str] = field(default_factory=list)  # (B,)
    steps: NDArray[np.int64] | None = None  # (B,)

    def agent_infos(self) -> list[list[dict[str, Any]]]:
        """``infos[b][i]``: :meth:`agent_info` of every vehicle (built in bulk)."""
        terms = {k: v.tolist() for k, v in self.reward_terms.items()}
        p_t = self.union_potential.tolist()
        on_b = self.on_boundary.tolist()
        coll = self.collisions.tolist()
        clip = self.clipped_actions.tolist()
        steps = self.steps.tolist() if self.steps is not None else [0] * len(p_t)
        n = len(p_t[0]) if p_t else 0
        return [
            [
                {
                    "reward_terms": {k: v[b][i] for k, v in terms.items()},
                    "union_potential": p_t[b][i],
                    "on_boundary": on_b[b][i],
                    "collisions": coll[b][i],
                    "clipped_actions": clip[b][i],
                    "termination_reason": self.termination_reason[b],
                    "steps": steps[b],
                }
                for i in range(n)
            ]
            for b in range(len(p_t))
        ]

    def agent_info(self, b: int, i: int) -> dict[str, Any]:
        """The info dict of vehicle ``i`` of environment ``b`` (plain Python values)."""
        return {
            "reward_terms": {k: float(v[b, i]) for k, v in self.reward_terms.items()},
            "union_potential": float(self.union_potential[b, i]),
            "on_boundary": bool(self.on_boundary[b, i]),
            "collisions": int(self.collisions[b, i]),
            "clipped_actions": int(self.clipped_actions[b, i]),
            "termination_reason": self.termination_reason[b],
            "steps": int(self.steps[b]) if self.steps is not None else 0,
        }


class UnionBoundaryCore:
    """Observations, rewards and episode ends of ``B`` union-boundary environments.

    Args:
        scenario: a :class:`Scenario` or registered name.
        n_envs: batch size ``B``.
        scenario_overrides: fields replaced in the scenario (validated by
            :func:`get_scenario`; an unknown one raises ``UnknownKeywordError``, a ``TypeError``).
        reward: ``"shaped"`` or ``"dense"`` (see the module docstring).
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
            self.scenario = get_scenario(scenario, **(scenario_overrides or {}))
        except UnknownKeywordError as exc:
            raise UnknownKeywordError(f"{exc}; env options: {sorted(CORE_KWARGS)}") from None
        if reward not in REWARDS:
            raise ValueError(f"reward: expected one of {REWARDS}, got {reward!r}")
        terms = {"residual_scale": residual_scale, "on_boundary_bonus": on_boundary_bonus,
                 "effort_weight": effort_weight, "collision_penalty": collision_penalty}  # fmt: skip
        non_negative_numbers("", terms)
        if not 0 < gamma <= 1:
            raise ValueError(f"gamma: must be in (0, 1], got {gamma}")
        positive_number("", "p0", p0)
        if not max_offset > 0:
            raise ValueError(f"max_offset: must be > 0, got {max_offset}")
        if int(n_neighbours) != n_neighbours or n_neighbours < 0:
            raise ValueError(f"n_neighbours: must be an integer >= 0, got {n_neighbours}")
        self.reward_kind = reward
        self.team_reward = bool(team_reward)
        self.residual = bool(residual)
        self.residual_controller = residual_controller
        self.residual_scale = float(residual_scale)
        self.terminate_on_collision = bool(terminate_on_collision)
        self.gamma = float(gamma)
        self.p0 = float(p0)
        self.on_boundary_bonus = float(on_boundary_bonus)
        self.effort_weight = float(effort_weight)
        self.collision_penalty = float(collision_penalty)
        self.max_offset = float(max_offset)
        self.n_neighbours = int(n_neighbours)
        self.max_cycles = max_cycles  # validated by the setter

        self.world = MultiAUVWorld(self.scenario, n_envs)
        self.n_envs = self.world.n_envs
        self.n_vehicles = self.world.n_vehicles
        self.batch_shape = self.world.batch_shape
        thrusters = self.world.plant.thrusters
        if thrusters is None:
            raise ValueError(f"vehicle {self.scenario.vehicle!r} has no thrusters: tau_max unknown")
        self.tau_max = np.asarray(thrusters.tau_max, dtype=float)
        self.slots = np.asarray(self.scenario.slots, dtype=float)
        self.n_boundaries = len(self.scenario.boundaries)

        self.controller = None
        self._uses_nominal = residual_controller != "oracle"
        if self.residual:
            from shoal.controllers import make_controller

            self.controller = make_controller(residual_controller, self.scenario, self.world.plant)

        fields_ = [
            ("slot_offset", 3),
            ("boundary_log1p", self.n_boundaries),
            ("descent_dir", 3),
            ("union_log1p", 1),
            ("body_velocity", 6),
            ("euler", 3),
            ("target_velocity", 3),
            ("neighbours", 6 * self.n_neighbours),
            ("time_fraction", 1),
        ]
        if self.residual:
            fields_.append(("controller_force", 6))
        self.obs_fields: tuple[tuple[str, int], ...] = tuple(fields_)
        self.obs_slices: dict[str, slice] = {}
        start = 0
        for name, size in self.obs_fields:
            self.obs_slices[name] = slice(start, start + size)
            start += size
        self.obs_dim = start
        # Finite bounds per field; observations are clipped to them (module docstring).
        log_big = float(np.log1p(BIG_POTENTIAL))
        rel_pos = 2.0 * self.max_offset + 2.0 * float(np.max(np.abs(self.slots)))
        limits = {
            "slot_offset": (-self.max_offset, self.max_offset),
            "boundary_log1p": (0.0, log_big),
            "descent_dir": (-1.0, 1.0),
            "union_log1p": (0.0, log_big),
            "body_velocity": (-VELOCITY_LIMIT, VELOCITY_LIMIT),
            "euler": (-math.pi, math.pi),
            "target_velocity": (-VELOCITY_LIMIT, VELOCITY_LIMIT),
            "time_fraction": (0.0, 1.0),
            "controller_force": (-CONTROLLER_LIMIT, CONTROLLER_LIMIT),
        }
        low = np.zeros(self.obs_dim, dtype=np.float32)
        high = np.zeros(self.obs_dim, dtype=np.float32)
        for name, (lo, hi) in limits.items():
            if name in self.obs_slices:
                low[self.obs_slices[name]], high[self.obs_slices[name]] = lo, hi
        nb = self.obs_slices["neighbours"]
        for j in range(self.n_neighbours):
            base = nb.start + 6 * j
            low[base : base + 3], high[base : base + 3] = -rel_pos, rel_pos
            low[base + 3 : base + 6] = -2 * VELOCITY_LIMIT
            high[base + 3 : base + 6] = 2 * VELOCITY_LIMIT
        self.obs_low, self.obs_high = low, high

        self._first_vehicle = (np.arange(self.n_envs) * self.n_vehicles)[:, None, None]
        self._started = False
        self._done = np.ones(self.n_envs, dtype=bool)
        self._phi = np.zeros(self.batch_shape)
        self._tau_c = np.zeros((*self.batch_shape, 6))
        self._measured = np.zeros((*self.batch_shape, 13))
        self._obs = np.zeros((*self.batch_shape, self.obs_dim), dtype=np.float32)

    # ------------------------------------------------------------------ properties
    @property
    def max_cycles(self) -> int | None:
        return self._max_cycles

    @max_cycles.setter
    def max_cycles(self, value: int | None) -> None:
        if value is not None and (int(value) != value or value < 1):
            raise ValueError(f"max_cycles: must be a positive integer or None, got {value}")
        self._max_cycles = None if value is None else int(value)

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

    @property
    def observation(self) -> NDArray[np.float32]:
        """The latest observations ``(B, N, obs_dim)``."""
        return self._obs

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
        measured = self._measure(env_ids)
        if partial:
            data = self._measured.copy()
            data[ids] = measured.data[ids]
            measured = VehicleState(data)
        self._control(measured, env_ids if partial else None)
        p_t = self._true_union()
        phi = -np.log1p(p_t / self.p0)
        self._phi[ids] = phi[ids]
        obs = self._observe(measured)
        self._obs[ids] = obs[ids]
        self._measured[ids] = measured.data[ids]
        self._done[ids] = False

    # ------------------------------------------------------------------ internals
    def _measure(self, env_ids: list[int] | None = None) -> VehicleState:
        """``world.measure()``; with ``env_ids`` only those environments' generators are
        advanced (the others get a throw-away generator; their rows are discarded)."""
        w = self.world
        if w.scenario.sensor_noise <= 0 or env_ids is None or len(env_ids) == w.n_envs:
            return w.measure()
        wanted = set(env_ids)
        saved = list(w.rngs)
        scratch = np.random.default_rng(0)
        try:
            for b in range(w.n_envs):
                if b not in wanted:
                    w.rngs[b] = scratch
            return w.measure()
        finally:
            w.rngs[:] = saved

    @staticmethod
    def _finite_envs(state: VehicleState) -> NDArray[np.bool_]:
        """``(B,)``: environments whose every vehicle state is finite."""
        return state.finite.all(axis=-1)

    def _sanitise(self, state: VehicleState) -> VehicleState:
        finite = self._finite_envs(state)
        if finite.all():
            return state
        data = state.data.copy()
        data[~finite] = _PLACEHOLDER
        return VehicleState(data)

    def _control(self, measured: VehicleState, env_ids: list[int] | None) -> None:
        """Controller force for the (measured) state, stored in ``self._tau_c``. With
        ``env_ids`` only those rows are updated and every other batched array of the
        controller (e.g. adaptive estimates) is restored after the call."""
        if self.controller is None:
            return
        finite = self._finite_envs(measured)
        state = self._sanitise(measured)
        ctrl = self.controller
        snapshot: dict[str, Array] = {}
        if env_ids is not None:
            for name, value in vars(ctrl).items():
                if isinstance(value, np.ndarray) and value.shape[:2] == self.batch_shape:
                    snapshot[name] = value.copy()
        tau = np.asarray(ctrl(state, self.world.reference(), self.world.time), dtype=float)
        tau = np.where(finite[:, None, None], tau, 0.0)
        if env_ids is None:
            self._tau_c = tau
            return
        ids = np.asarray(env_ids, dtype=int)
        keep = np.ones(self.n_envs, dtype=bool)
        keep[ids] = False
        for name, old in snapshot.items():
            new = np.array(getattr(ctrl, name), copy=True)
            if new.shape == old.shape:
                new[keep] = old[keep]
                setattr(ctrl, name, new)
        self._tau_c[ids] = tau[ids]

    def _union(self, state: VehicleState) -> tuple[Array, Array, Array]:
        """Raw ``P_T (B, N)``, its position gradient ``(B, N, 3)`` and the factors
        ``P_l (B, N, L)`` at a state (sanitised: a non-finite environment gets
        ``P_T = BIG_POTENTIAL`` and zero gradient)."""
        finite = self._finite_envs(state)
        st = self._sanitise(state)
        d = st.position - self.world.reference().position
        p_t, grad, _, per = self.world.task.union_terms(d, self.world.time)
        if not finite.all():
            p_t = np.where(finite[:, None], p_t, BIG_POTENTIAL)
            grad = np.where(finite[:, None, None], grad, 0.0)
            per = np.where(finite[:, None, None], per, BIG_POTENTIAL)
        if not np.isfinite(p_t).all():
            p_t = np.where(np.isfinite(p_t), p_t, BIG_POTENTIAL)
        return p_t, grad, per

    def _true_union(self) -> Array:
        """Raw ``P_T (B, N)`` of the true state; ``BIG_POTENTIAL`` where not finite."""
        return self._union(self.world.state)[0]

    def _observe(self, measured: VehicleState, union: tuple[Array, Array, Array] | None = None) -> NDArray[np.float32]:
        """Observations ``(B, N, obs_dim)`` of a measured state (see the module docstring);
        ``union`` is :meth:`_union` of that state when already computed."""
        with np.errstate(over="ignore"):  # a float64 beyond float32 becomes +-inf, then clipped
            return self._assemble_observation(measured, union)

    def _assemble_observation(
        self, measured: VehicleState, union: tuple[Array, Array, Array] | None
    ) -> NDArray[np.float32]:
        finite = self._finite_envs(measured)
        st = self._sanitise(measured)
        w = self.world
        ref = w.reference()
        pos = st.position
        euler = st.euler
        d = pos - ref.position
        p_t, g, per = self._union(measured) if union is None else union
        # float32 from the start: each float64 value is rounded once, on assignment (values
        # beyond float32 become +-inf there and are clipped to the bounds at the end).
        out = np.zeros((*self.batch_shape, self.obs_dim), dtype=np.float32)
        s = self.obs_slices
        out[..., s["slot_offset"]] = d - self.slots
        out[..., s["boundary_log1p"]] = np.log1p(np.maximum(np.minimum(per, BIG_POTENTIAL), 0.0))
        norm = np.sqrt(np.einsum("...i,...i->...", g, g))[..., None]
        # -g / |g| (0 where g = 0, on the target: 0 / tiny)
        out[..., s["descent_dir"]] = g / -np.maximum(norm, np.finfo(float).tiny)
        out[..., s["union_log1p"]] = np.log1p(np.maximum(np.minimum(p_t, BIG_POTENTIAL), 0.0))[..., None]
        out[..., s["body_velocity"]] = st.velocity
        out[..., s["euler"]] = euler
        out[..., s["target_velocity"]] = ref.velocity
        k = min(self.n_neighbours, self.n_vehicles - 1)
        if k > 0:
            order = np.argsort(st.separations, axis=-1, kind="stable")[..., :k]  # (B, N, k)
            # [p, v_NED] of every vehicle, gathered by flat index: neighbour minus self.
            pv = np.empty((*self.batch_shape, 6))
            pv[..., :3] = pos
            pv[..., 3:] = np.einsum("bnij,bnj->bni", st.rotation, st.linear_velocity)
            flat = order + self._first_vehicle  # index into the (B * N) vehicles
            neigh = np.take(pv.reshape(-1, 6), flat, axis=0) - pv[:, :, None, :]  # (B, N, k, 6)
            start = s["neighbours"].start
            out[..., start : start + 6 * k] = neigh.reshape(*self.batch_shape, 6 * k)
        frac = np.minimum(w.steps / self.horizon, 1.0)
        out[..., s["time_fraction"]] = frac[:, None, None]
        if self.residual:
            out[..., s["controller_force"]] = self._tau_c / self.tau_max
        if not finite.all():
            out[~finite] = 0.0
        out[np.isnan(out)] = 0.0
        np.minimum(out, self.obs_high, out=out)  # np.clip with array bounds is ~10x slower
        np.maximum(out, self.obs_low, out=out)
        return out

    # ------------------------------------------------------------------ stepping
    def check_actions(self, actions: Any) -> Array:
        """Validate ``actions (B, N, 6)``: shape and finiteness (``ValueError`` naming the
        agent ``auv_i``)."""
        try:
            a = np.asarray(actions, dtype=float)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"actions: cannot convert to a float array ({exc})") from None
        expected = (*self.batch_shape, 6)
        if a.shape != expected:
            raise ValueError(f"actions: expected shape {expected}, got {a.shape}")
        if not np.isfinite(a).all():
            b, i = (int(x) for x in np.argwhere(~np.isfinite(a).all(axis=-1))[0])
            where = f" of env {b}" if self.n_envs > 1 else ""
            raise ValueError(f"action for agent auv_{i}{where} contains non-finite values")
        return a

    @property
    def measured(self) -> Array:
        """The measured state ``(B, N, 13)`` the current observation was formed from."""
        return self._measured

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
        tau = self.force_for(a)
        w = self.world
        w.step(tau)

        state = w.state
        nonfinite = ~self._finite_envs(state)
        true_union = self._union(state)
        p_t = true_union[0]
        phi = -np.log1p(p_t / self.p0)
        on_boundary = p_t <= self.scenario.settle_tolerance
        with np.errstate(invalid="ignore"):  # non-finite states compare False; flagged below
            collisions = (w.separations() < self.scenario.safety_distance).sum(axis=-1)
            ref = w.reference()
            rel = state.position - (ref.position + self.slots)
            offset = np.sqrt(np.einsum("...i,...i->...", rel, rel))
            out = (offset > self.max_offset).any(axis=-1) & ~nonfinite
        terms: dict[str, Array] = {}
        if self.reward_kind == "shaped":
            terms["shaping"] = self.gamma * phi - self._phi
        else:
            terms["potential"] = phi
        terms["on_boundary"] = self.on_boundary_bonus * on_boundary
        terms["effort"] = 0.0 - self.effort_weight * np.einsum("...i,...i->...", a, a) / 6.0
        terms["collision"] = 0.0 - self.collision_penalty * collisions
        if self.team_reward:
            terms = {
                k: np.broadcast_to(v.mean(axis=-1, keepdims=True), self.batch_shape).copy() for k, v in terms.items()
            }
        reward = sum(terms.values())
        self._phi = phi

        collided = (collisions > 0).any(axis=-1) & self.terminate_on_collision
        terminated = nonfinite | out | collided
        truncated = (w.steps >= self.horizon) & ~terminated
        reasons = [""] * self.n_envs
        for b in np.flatnonzero(terminated).tolist() if terminated.any() else ():
            reasons[b] = "non_finite_state" if nonfinite[b] else "out_of_bounds" if out[b] else "collision"

        measured = self._measure()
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
        )

    def reset_info(self, b: int, i: int) -> dict[str, Any]:
        """Info of vehicle ``i`` of environment ``b`` right after a reset."""
        return {"termination_reason": "", "steps": int(self.world.steps[b])}

    def state(self, b: int = 0) -> NDArray[np.float32]:
        """Global state of environment ``b`` for centralised critics: the concatenated
        observations of its vehicles ``(N * obs_dim,)``."""
        return self._obs[b].reshape(-1).copy()
