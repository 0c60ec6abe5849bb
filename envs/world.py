"""The batched multi-AUV world of a scenario: plant, target, disturbances (pure numpy).

``MultiAUVWorld(scenario, n_envs=B)`` simulates ``B`` independent environments of
``N`` vehicles in one batched call. Each environment ``b`` owns its generator, so
environment ``b`` of a batch produces exactly the numbers of a single world seeded
the same way (the VecEnv and the evaluation rely on it). Per environment and episode:

* initial positions (the scenario's, plus ``initial_position_noise`` Gaussian jitter,
  drawn again until the starts are clear by ``start_clearance`` when it is set);
* the nominal model given to controllers (``model_mismatch``: each parameter group
  scaled by ``U[1 - m, 1 + m]``, one draw per environment and episode);
* the true plant (``plant_randomization``: mass, added mass, damping and buoyancy drawn
  within their bounds, after the nominal model; :attr:`MultiAUVWorld.plants`). With it,
  each environment is stepped with its own plant (one kernel call per environment),
  otherwise all ``B x N`` vehicles share one call, exactly as without the option;
* the Gauss-Markov part of the current; sensor noise on the measurement;
* with ``slot_assignment="optimal"``, the vehicles relabelled so that vehicle ``i``
  starts at the initial position assigned to slot ``i`` by
  ``scipy.optimize.linear_sum_assignment`` on the squared start-to-slot distances (the
  vehicles are identical, so this is the optimal vehicle-to-slot assignment);
* the acoustic links' packet draws (:mod:`.links`).

With ``safety_filter="cbf"`` every force passes the safety filter
(:mod:`shoal.controllers.safety_filter`) before the thrusters: :meth:`MultiAUVWorld.step`
filters whatever policy demanded it, on the measured state it is given, with the
neighbour knowledge of the links and the scenario's obstacles.

The RL envs and the evaluation both step this class; there is no other simulation loop.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment

from shoal.controllers.safety_filter import CBFSafetyFilter, FilterResult, NeighbourEstimate, SafetyConfig

from .links import AcousticLinks, perfect
from .physics.current import (
    ConstantCurrent,
    Current,
    GaussMarkovCurrent,
    SinusoidalCurrent,
    SumCurrent,
)
from .physics.integrator import advance, check_force
from .physics.params import VehicleParams, get_vehicle
from .physics.state import VehicleState
from .physics.thrusters import ThrusterFault, ThrusterLayout
from .physics.validation import integer_at_least
from .tasks.obstacles import ObstacleGeometry, Obstacles
from .tasks.scenarios import Scenario, auv_scenario
from .tasks.task import PoseReference, TaskEvaluation

Array = NDArray[np.float64]

#: Most draws of the jittered start positions under ``start_clearance`` before the reset fails.
MAX_START_DRAWS = 1000

#: Standard deviations of the measurement noise at ``sensor_noise = 1``: position (m),
#: attitude quaternion components (about rad/2), linear (m/s) and angular (rad/s) velocity.
SENSOR_NOISE_STD = {"position": 0.02, "attitude": 0.005, "linear": 0.02, "angular": 0.01}


def _build_current(scenario: Scenario) -> Current | None:
    kind = scenario.current
    if kind == "none":
        return None
    if kind == "constant":
        return ConstantCurrent(np.array(scenario.current_velocity))
    if kind == "sinusoid":
        return SinusoidalCurrent()
    if kind == "gauss-markov":
        return GaussMarkovCurrent()
    return SumCurrent((SinusoidalCurrent(), GaussMarkovCurrent()))


def _build_fault(scenario: Scenario, params: VehicleParams) -> ThrusterFault | None:
    if scenario.thruster_fault == "none" or params.thrusters is None:
        return None
    n = params.thrusters.n_thrusters
    if scenario.thruster_fault == "weakened":
        return ThrusterFault.weakened(n, 0, 0.5)
    return ThrusterFault.stuck_at(n, 0, 0.0)


def plant_for(scenario: Scenario) -> VehicleParams:
    """The scenario's vehicle, with its per-thruster limit replaced by ``max_thrust``."""
    plant = get_vehicle(scenario.vehicle)
    if scenario.max_thrust is not None and plant.thrusters is not None:
        layout = plant.thrusters
        limits = np.full(layout.n_thrusters, float(scenario.max_thrust))
        plant = plant.with_updates(thrusters=ThrusterLayout(layout.allocation, limits, layout.names))
    return plant


class _EnvCurrent:
    """Environment ``b``'s slice of a batched current (values ``(B, 1, 3)`` or broadcastable)."""

    def __init__(self, current: Current, b: int, n_envs: int) -> None:
        self.current, self.b, self.n_envs = current, b, n_envs

    def __call__(self, t):
        return tuple(self._slice(np.asarray(v)) for v in self.current(t))

    def _slice(self, v: Array) -> Array:
        return v[self.b : self.b + 1] if v.ndim == 3 and v.shape[0] == self.n_envs else v


def safety_filter_for(scenario: Scenario, plant: VehicleParams) -> CBFSafetyFilter | None:
    """The scenario's safety filter (``None`` with ``safety_filter="none"``)."""
    if scenario.safety_filter == "none":
        return None
    accel = scenario.link_accel_bound
    if accel is None:
        accel = float(np.max(plant.thrusters.tau_max[:3] / np.diag(plant.mass_matrix)[:3]))
    config = SafetyConfig(
        scenario.safety_distance, scenario.safety_margin, scenario.cbf_k1, scenario.cbf_k2, accel, scenario.cbf_solver
    )
    return CBFSafetyFilter(plant, config, thruster_limits=scenario.saturation)


@dataclass
class StepResult:
    """What one world step reports: the force delivered to the plant ``(B, N, 6)``, the
    thrust commands after saturation (``None`` without thrusters) and, with a safety
    filter, its :class:`~shoal.controllers.safety_filter.FilterResult`."""

    tau_applied: Array
    thrust: Array | None
    filtered: FilterResult | None = None


class MultiAUVWorld:
    """``B`` environments of a multi-AUV scenario, stepped together.

    Args:
        scenario: a :class:`Scenario` or a registered name.
        n_envs: batch size ``B``.
    """

    def __init__(self, scenario: Scenario | str, n_envs: int = 1) -> None:
        if isinstance(scenario, str):
            scenario = auv_scenario(scenario)
        self.n_envs = integer_at_least("", "n_envs", n_envs, 1)
        self.scenario = scenario
        self.n_vehicles = scenario.n_vehicles
        self.plant = plant_for(scenario)
        self.task = scenario.build_task()
        self.trajectory = scenario.build_reference()
        self.current = _build_current(scenario)
        self.fault = _build_fault(scenario, self.plant)
        self.dt = scenario.dt
        self.batch_shape = (self.n_envs, self.n_vehicles)
        self.rngs: list[np.random.Generator] = [np.random.default_rng(i) for i in range(n_envs)]
        self.nominal: list[VehicleParams] = [self.plant] * n_envs
        #: The true plant of each environment (``self.plant`` unless the scenario randomises it).
        self.plants: list[VehicleParams] = [self.plant] * n_envs
        self.state = VehicleState(np.zeros((*self.batch_shape, 13)))
        self.time = np.zeros(self.n_envs)
        self._reference_cache: tuple[Array, PoseReference] | None = None
        self.steps = np.zeros(self.n_envs, dtype=int)
        self._initial = np.asarray(scenario.initial_positions, dtype=float)
        euler0 = scenario.initial_euler or ((0.0, 0.0, 0.0),) * self.n_vehicles
        self._initial_euler = np.asarray(euler0, dtype=float)
        self.obstacles = Obstacles(scenario.obstacles) if scenario.obstacles else None
        self.safety = safety_filter_for(scenario, self.plant)
        self.links = None if perfect(scenario) else AcousticLinks(scenario, self.n_envs)
        self._slots = np.asarray(scenario.reference_start) + np.asarray(scenario.slots, dtype=float)
        self._started = False
        randomization = scenario.plant_randomization
        self._randomized = randomization is not None and randomization != type(randomization)()

    # ------------------------------------------------------------------ episodes
    def reset(self, seeds: list[int | None] | None = None) -> None:
        """Reset every environment; ``seeds[b]`` seeds environment ``b``'s generator."""
        if seeds is not None and not isinstance(seeds, list | tuple | np.ndarray):
            raise TypeError(f"reset: seeds must be a list of {self.n_envs} seeds (int >= 0 or None) or None, "
                            f"got {seeds!r}")  # fmt: skip
        seeds = [None] * self.n_envs if seeds is None else list(seeds)
        if len(seeds) != self.n_envs:
            raise ValueError(f"reset: {len(seeds)} seeds for {self.n_envs} environments")
        for seed in seeds:
            if seed is not None:
                integer_at_least("reset", "seed", seed, 0)
        self.reset_envs(list(range(self.n_envs)), seeds, _all=True)

    def reset_envs(
        self, env_ids: list[int], seeds: list[int | None] | None = None, _all: bool = False
    ) -> None:
        """Reset some environments (auto-reset of a VecEnv). A ``None`` seed keeps the
        environment's generator running (the next episode continues its stream)."""
        seeds = [None] * len(env_ids) if seeds is None else list(seeds)
        data = self.state.data.copy()
        for b, seed in zip(env_ids, seeds, strict=True):
            if seed is not None:
                self.rngs[b] = np.random.default_rng(seed)
            rng = self.rngs[b]
            pos = self.draw_start(rng)
            euler = self._initial_euler
            if self.scenario.slot_assignment == "optimal":
                order = self.slot_order(pos)
                pos, euler = pos[order], euler[order]
            data[b] = VehicleState.from_fields(pos, euler=euler).data
            self.nominal[b] = (
                self.plant.perturbed(rng, self.scenario.model_mismatch)
                if self.scenario.model_mismatch > 0
                else self.plant
            )
            if self._randomized:
                self.plants[b] = self.scenario.plant_randomization.sample(self.plant, rng)
            self.time[b] = 0.0
            self._reference_cache = None
            self.steps[b] = 0
        self.state = VehicleState(data)
        if self.links is not None:
            self.links.reset_envs(list(env_ids), [self.rngs[b] for b in env_ids], self.state)
        if self.current is not None:
            if _all or not self._started:
                self.current.reset([self.rngs[b] for b in range(self.n_envs)], self.batch_shape)
            else:
                self.current.reset_envs(env_ids, [self.rngs[b] for b in env_ids])
        self._started = True

    def draw_start(self, rng: np.random.Generator) -> Array:
        """Start positions ``(N, 3)`` (m, NED): the scenario's plus ``initial_position_noise``
        Gaussian jitter, drawn again while a pair or an obstacle is closer than
        ``start_clearance`` allows (:mod:`~.tasks.safety_fields`; one draw without it)."""
        noise, clearance = self.scenario.initial_position_noise, self.scenario.start_clearance
        if noise <= 0:
            return self._initial.copy()
        for _ in range(1 if clearance is None else MAX_START_DRAWS):
            pos = self._initial + noise * rng.standard_normal(self._initial.shape)
            if clearance is None or self._start_is_clear(pos, clearance):
                return pos
        raise RuntimeError(f"scenario {self.scenario.name!r}: no start with start_clearance = {clearance:g} m in "
                           f"{MAX_START_DRAWS} draws of initial_position_noise = {noise:g} m")  # fmt: skip

    def _start_is_clear(self, pos: Array, clearance: float) -> bool:
        d_s = self.scenario.safety_distance
        gaps = np.linalg.norm(pos[:, None] - pos[None], axis=-1)[~np.eye(self.n_vehicles, dtype=bool)]
        if gaps.size and gaps.min() < d_s + clearance:
            return False
        if self.obstacles is None:
            return True
        return bool(self.obstacles.geometry(pos[None], np.zeros(1)).distance.min() >= d_s / 2 + clearance)

    def slot_order(self, positions: Array) -> NDArray[np.int_]:
        """``order[i]``: which of the start ``positions (N, 3)`` vehicle ``i`` (slot ``i``)
        takes so that the summed squared start-to-slot distance is least."""
        cost = ((positions[:, None, :] - self._slots[None, :, :]) ** 2).sum(axis=-1)  # [start, slot]
        starts, slots = linear_sum_assignment(cost)
        order = np.empty(len(slots), dtype=int)
        order[slots] = starts
        return order

    # ------------------------------------------------------------------ queries
    def reference(self) -> PoseReference:
        """The target's common reference pose per environment, shapes ``(B, 1, 3)``."""
        # The reference depends only on time: computed once per step (``self.time`` is a new
        # array after every step; resets that change it in place clear the cache).
        cached = self._reference_cache
        if cached is None or cached[0] is not self.time:
            cached = (self.time, PoseReference.from_trajectory(self.trajectory, self.time[:, None]))
            self._reference_cache = cached
        return cached[1]

    def evaluate_task(self, state: VehicleState | None = None) -> TaskEvaluation:
        """Task potential, ``Delta_xi`` and Hessian of the true (or given) state."""
        state = self.state if state is None else state
        ref = self.reference()
        return self.task.evaluate(state.position, state.euler, ref.position, ref.euler, self.time)

    def measure(self, env_ids: list[int] | None = None) -> VehicleState:
        """The state as the controller sees it (with sensor noise if the scenario has it).

        With ``env_ids`` only those environments are measured (their generators advance);
        the other rows hold the true state and their generators are untouched."""
        if self.scenario.sensor_noise <= 0:
            return self.state
        s = self.scenario.sensor_noise
        data = self.state.data.copy()
        rows = list(range(self.n_envs) if env_ids is None else env_ids)
        if rows:  # one draw per environment from its own generator, scaled per state component in one go
            std = [s * SENSOR_NOISE_STD[k] for k in ("position", "attitude", "linear", "angular")]
            noise = np.stack([self.rngs[b].standard_normal((self.n_vehicles, 13)) for b in rows])
            data[rows] += noise * np.repeat(std, (3, 4, 3, 3))
        q = data[..., 3:7]
        data[..., 3:7] = q / np.linalg.norm(q, axis=-1, keepdims=True)
        return VehicleState(data)

    def separations(self) -> Array:
        """Pairwise centre distances ``(B, N, N)`` (m), ``inf`` on the diagonal."""
        return self.state.separations

    def obstacle_geometry(self, state: VehicleState | None = None) -> ObstacleGeometry | None:
        """Vehicle-obstacle geometry of the true (or given) state; ``None`` without obstacles."""
        if self.obstacles is None:
            return None
        return self.obstacles.geometry((self.state if state is None else state).position, self.time)

    def neighbours(self, measured: VehicleState | None = None) -> NeighbourEstimate:
        """What each vehicle knows of the others now: through the links, or exactly (of the
        ``measured`` state, else the true one) when they are perfect."""
        if self.links is not None:
            return self.links.estimate(self.time)
        return NeighbourEstimate.exact(self.state if measured is None else measured)

    # ------------------------------------------------------------------ dynamics
    def realise(self, tau: Array) -> StepResult:
        """The force the plant receives for a demanded ``tau (B, N, 6)``: thruster
        allocation, saturation and faults when the scenario enables them."""
        thrusters = self.plant.thrusters
        if self.scenario.saturation and thrusters is not None:
            applied, u = thrusters.realise(tau, "clip", self.fault)
            return StepResult(applied, u)
        if self.fault is not None and thrusters is not None:
            u = thrusters.allocate(tau)
            return StepResult(self.fault.apply(u) @ thrusters.allocation.T, u)
        return StepResult(tau, None)

    def step(self, tau: Array, measured: VehicleState | None = None) -> StepResult:
        """Advance every environment by one control period with ``tau`` held (N, N m).

        With a safety filter, ``tau`` is filtered first, on the ``measured`` state the
        policy acted on (the true state if not given)."""
        tau = check_force(tau, self.batch_shape)
        filtered = None
        if self.safety is not None:
            seen = self.state if measured is None else measured
            filtered = self.safety.filter(tau, seen, self.neighbours(seen), self.obstacle_geometry(seen))
            tau = filtered.tau
        result = self.realise(tau)
        result.filtered = filtered
        time, n_sub = self.time[:, None, None], self.scenario.n_substeps
        if not self._randomized:  # tau checked above, dt by the scenario
            self.state = advance(self.plant, self.state, result.tau_applied, self.dt, self.current, time, n_sub)
        else:  # one plant per environment
            data = np.empty_like(self.state.data)
            for b, plant in enumerate(self.plants):
                current = None if self.current is None else _EnvCurrent(self.current, b, self.n_envs)
                one = VehicleState(self.state.data[b : b + 1])
                data[b] = advance(plant, one, result.tau_applied[b : b + 1], self.dt, current, time, n_sub).data[0]
            self.state = VehicleState(data)
        if self.current is not None:
            self.current.advance(self.dt)
        self.time = self.time + self.dt
        self.steps = self.steps + 1
        if self.links is not None:
            self.links.update(self.time, self.steps, self.state)
        return result
