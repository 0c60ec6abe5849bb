"""Batched RL core of the UVMS sub-region task: actions, observations, reward terms, episode ends.

:class:`UVMSCore` wraps one :class:`~shoal.envs.uvms_world.UVMSWorld` of ``B`` environments
and is shared by the Gymnasium env (:class:`~shoal.envs.uvms_env.UVMSSubRegionEnv`, ``B = 1``)
and the SB3 ``VecEnv`` (:class:`~shoal.envs.uvms_vec_env.UVMSVecEnv`), so both compute the
same numbers. Every environment step lasts the scenario's ``env_dt`` (0.05 s) and runs
``env_dt / control_dt`` control periods with the agent's action held.

Action (``Box(-1, 1, (6 + n,))``, float32), by ``action_mode``:

* ``"residual"``: ``tau = tau_controller + residual_scale * a`` (N, N m); ``residual_scale``
  defaults to ``(20, 20, 20, 5, 5, 5, 2, ..., 2)``;
* ``"force"``: ``tau = force_scale * a``, no controller; ``force_scale`` defaults to
  ``(200, 200, 200, 50, 50, 50, 20, ..., 20)``.

An action of a wrong shape, with NaN or inf, or before ``reset`` raises; finite components outside
``[-1, 1]`` are clipped and counted (``info["clipped_actions"]``).

Observation (``Box(low, high, (17 + 2 n,))``, float32; 23 entries for 3 links, 3 more with
``offset_integral_time``, ``6 + n`` more with ``disturbance_observer_time``), each field
clipped to the finite bounds in brackets (``info["clipped_observations"]`` counts clipped
entries)::

    R_v^T (p_v - p_vd)  (3)  vehicle offset from its sub-region reference, body frame (m)   [-5, 5]
    e~1                 (3)  attitude-error vector part [B 23]                             [-1, 1]
    nu                  (6)  vehicle body velocity: v (m/s) [-5, 5], omega (rad/s)        [-10, 10]
    p_m - p_md          (2)  end-effector offset from its circle centre, vehicle x-z (m)   [-3, 3]
    q, q_dot            (2n) joint angles (rad) [-2 pi, 2 pi] and rates (rad/s)           [-20, 20]
    det(J J^T)          (1)  manipulability [B 91] (m^4)                                   [0, 1]
    e~0                 (1)  attitude-error scalar part                                    [0, 1]
    t / duration        (1)  episode progress                                              [0, 1]
    I_o                 (3)  only with ``offset_integral_time`` T > 0: leaky integral of the     [-5 T, 5 T]
                             measured vehicle offset (m s), :class:`.uvms_obs_features.OffsetIntegral`
    d^                  (6+n) only with ``disturbance_observer_time`` T > 0: the low-passed force (N, N m)
                             that the nominal model does not explain, the current's and the model
                             error's (:class:`.uvms_obs_features.DisturbanceObserver`)      [-10 x residual]

Reward per step, the sum of ``info["reward_terms"]`` (evaluated at the end of the step)::

    region      = -reward_scale (P_v + P_m)     sub-region potentials sum_j b_j/2 max(0, f_j)^2 [B 45]-[B 48]
                  - outside_weight (o_v + o_m)  o = max_j max(0, f_j): metres outside each intersection
    inside      = inside_bonus ([o_v = 0] + [o_m = 0]) / 2   a bonus for each body inside its intersection
                                                (positive rewards make ending the episode early a loss)
    margin      = -margin_weight clip(f_v + vehicle_margin, 0, vehicle_margin)   a slope inside, f_v = max_j f_j
                  of the vehicle's intersection (signed, about m; -0.09 at uvms-robust's centre): 0 at least
                  vehicle_margin deep inside, -margin_weight vehicle_margin at the boundary and outside
    effort      = -action_cost |a|^2            (clipped action)
    attitude    = -attitude_weight (1 - e~0)
    termination = -termination_penalty          when the episode terminates, else 0

Disturbed scenarios (``uvms-robust-disturbed``, a scenario with a ``disturbance``,
:mod:`.uvms_randomization`): every reset draws each environment's current and the controller's
nominal model and thruster limits from that environment's generator (before the ``init_noise``).
The thrusters saturate the applied force (law plus residual, or the whole force in ``"force"``
mode) per axis at the episode's drawn limits (``UVMSWorld.set_force_limits``); the law's own
output is limited at the nominal ``thruster_limit`` (what the controller knows of its thrusters).
Measurement noise is drawn once per step from the same generator: the observation is computed
from the measured state, and with ``law_sensor_noise`` (opt-in) the law sees that same
measurement's error, held over the step (``UVMSWorld.step(measurement_offset=)``), or with
``law_estimate_time > 0`` that error low-passed (``LawEstimateError``); ``P_v``,
``P_m``, the reward and the episode ends use the true state. ``controller_overrides``
(residual mode) replace arguments of the scenario's controller.

Termination: the plant diverged (non-finite state; the state is held at the last finite
one) or the vehicle is more than ``max_vehicle_distance`` (2 m) from its reference.
Truncation at the episode ``duration``. Stepping an environment whose episode has ended
raises ``RuntimeError`` (reset it first).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from shoal.controllers.uvms import UVMSSubRegionController

from .physics import arm
from .physics.rotations import quat_to_rot
from .physics.uvms_state import UVMSState
from .physics.validation import (
    finite_array,
    integer_at_least,
    non_negative_number,
    positive_number,
    real_array,
    real_number,
)
from .tasks.field_types import check_whole_steps
from .tasks.scenarios import uvms_scenario
from .tasks.uvms_scenarios import UVMSScenario, episode_scenario
from .uvms_infos import REWARD_TERMS, UVMS_NUMERIC_KEYS
from .uvms_obs_features import ObservationMemory
from .uvms_world import UVMSWorld

Array = NDArray[np.float64]

__all__ = ["REWARD_TERMS", "UVMSCore"]

OWNER = "UVMSSubRegionEnv"  #: how errors name the options (the env's; the core takes them for it)


def _obs_bounds(n: int, memory: ObservationMemory) -> tuple[Array, Array]:
    high = np.concatenate(
        ([5.0] * 3, [1.0] * 3, [5.0] * 3, [10.0] * 3, [3.0] * 2, [2 * np.pi] * n, [20.0] * n, [1.0, 1.0, 1.0])
    )
    low = -high
    low[-3:] = 0.0
    lo, hi = memory.bounds()
    return np.concatenate((low, lo)).astype(np.float32), np.concatenate((high, hi)).astype(np.float32)


class UVMSCore:
    """``B`` UVMS sub-region environments (see the module docstring for every quantity)."""

    def __init__(
        self,
        scenario: str | UVMSScenario = "uvms-sim1",
        n_envs: int = 1,
        action_mode: str = "residual",
        duration: float | None = None,
        residual_scale: Any = None,
        force_scale: Any = None,
        reward_scale: float = 100.0,
        action_cost: float = 1e-3,
        attitude_weight: float = 1.0,
        outside_weight: float = 0.0,
        inside_bonus: float = 0.0,
        vehicle_margin: float = 0.0,
        margin_weight: float = 0.0,
        max_vehicle_distance: float = 2.0,
        termination_penalty: float = 100.0,
        init_noise: float = 0.0,
        offset_integral_time: float = 0.0,
        disturbance_observer_time: float = 0.0,
        scenario_options: dict[str, Any] | None = None,
        controller_overrides: dict[str, Any] | None = None,
    ) -> None:
        if action_mode not in ("residual", "force"):
            raise ValueError(f"UVMSSubRegionEnv.action_mode: expected 'residual' or 'force', got {action_mode!r}")
        if isinstance(scenario, UVMSScenario):
            if scenario_options:
                raise ValueError("UVMSSubRegionEnv.scenario_options: only with a scenario name")
            self.scenario = scenario
        elif isinstance(scenario, str):
            if scenario_options is not None and not isinstance(scenario_options, dict):
                raise TypeError(f"UVMSSubRegionEnv.scenario_options: expected a dict, got {scenario_options!r}")
            self.scenario = uvms_scenario(scenario, **(scenario_options or {}))
        else:
            raise ValueError(f"UVMSSubRegionEnv.scenario: expected a UVMS scenario name, got {scenario!r}")
        if self.scenario.model_mismatch:
            raise ValueError(
                f"UVMSSubRegionEnv.scenario: model_mismatch={self.scenario.model_mismatch} (a plant drawn per "
                "episode) is an evaluation setting the env does not simulate; use nominal_mismatch of "
                "uvms-robust-disturbed for a mismatched controller model"
            )
        self.params = self.scenario.params
        n, nd = self.params.n_links, self.params.n_dof
        self.action_mode = action_mode
        self.duration = real_number(OWNER, "duration", self.scenario.duration if duration is None else duration)
        if self.duration < self.scenario.env_dt:
            raise ValueError(f"UVMSSubRegionEnv.duration: must be at least env_dt, got {duration!r}")
        check_whole_steps(OWNER, self.duration, self.scenario.env_dt, "env_dt")
        defaults = {"residual_scale": [20.0] * 3 + [5.0] * 3 + [2.0] * n,
                    "force_scale": [200.0] * 3 + [50.0] * 3 + [20.0] * n}  # fmt: skip
        for name, value in (("residual_scale", residual_scale), ("force_scale", force_scale)):
            v = finite_array(OWNER, name, defaults[name] if value is None else value, (nd,))  # numbers, not strings
            if np.any(v < 0):
                raise ValueError(f"{OWNER}.{name}: expected {nd} finite non-negative entries, got {v.tolist()}")
            setattr(self, name, v)
        for name, value in (("reward_scale", reward_scale), ("action_cost", action_cost),
                            ("attitude_weight", attitude_weight), ("outside_weight", outside_weight),
                            ("inside_bonus", inside_bonus), ("vehicle_margin", vehicle_margin),
                            ("margin_weight", margin_weight),
                            ("max_vehicle_distance", max_vehicle_distance),
                            ("termination_penalty", termination_penalty), ("init_noise", init_noise),
                            ("offset_integral_time", offset_integral_time),
                            ("disturbance_observer_time", disturbance_observer_time)):  # fmt: skip
            setattr(self, name, non_negative_number(OWNER, name, value))
        positive_number(OWNER, "max_vehicle_distance", max_vehicle_distance)  # 0 would end every episode at once
        self.n_envs = integer_at_least(OWNER, "n_envs", n_envs, 1)
        self.disturbance = self.scenario.disturbance
        self.scenario = episode_scenario(self.scenario, self.n_envs, self.duration)
        controller = "scenario" if action_mode == "residual" else None
        if controller_overrides is not None and not isinstance(controller_overrides, dict):
            raise TypeError(f"{OWNER}.controller_overrides: expected a dict, got {controller_overrides!r}")
        overrides = dict(controller_overrides or {})
        if controller is None and overrides:
            raise ValueError("UVMSSubRegionEnv.controller_overrides: only with action_mode='residual'")
        if controller is not None and self.disturbance is not None:  # the law knows the nominal limits
            if "tau_max" in overrides:
                raise ValueError("UVMSSubRegionEnv.controller_overrides: tau_max is the disturbed scenario's "
                                 "thruster_limit (set that instead)")  # fmt: skip
            overrides["tau_max"] = np.concatenate((self.disturbance.thruster_limit, np.full(nd - 6, np.inf)))
        self.world = UVMSWorld(self.scenario, self.n_envs, controller=controller, controller_overrides=overrides or {})
        self._rngs: list[np.random.Generator | None] = [None] * self.n_envs
        #: the state as last measured (what the observation and, with ``law_sensor_noise``, the law saw)
        self._measured = self.world.state.copy()
        d = self.disturbance
        env_dt = self.scenario.env_dt
        # what the law's measurement error is made of (None: the law measures the true state)
        self._law_estimate = None if controller is None or d is None else d.law_estimator(env_dt, self.n_envs, n)
        self._nominals = [self.params] * self.n_envs
        self.n_dof = nd
        self._memory = ObservationMemory(self.n_envs, n, self.scenario.env_dt, self.offset_integral_time,
                                         self.disturbance_observer_time)  # fmt: skip
        self.obs_low, self.obs_high = _obs_bounds(n, self._memory)
        self.obs_size = self.obs_low.size
        self.max_steps = round(self.duration / self.scenario.env_dt)
        self.env_steps = np.zeros(self.n_envs, dtype=np.int64)
        self.done = np.ones(self.n_envs, dtype=bool)  # reset first
        # the attitude error and manipulability of the observation come from the law's own functions
        self._probe = UVMSSubRegionController.from_scenario(self.scenario)

    # ------------------------------------------------------------------ episodes
    def initial_states(self, rngs: list[np.random.Generator]) -> Array:
        """Initial states ``(len(rngs), 13 + 2 n)``: the scenario's, plus ``init_noise`` (m, rad)
        Gaussian noise on the vehicle position and the joint angles drawn from each generator."""
        x = self.scenario.initial_state((len(rngs),))
        if self.init_noise > 0:
            s = UVMSState.of(self.params, x)
            n = self.params.n_links
            for i, rng in enumerate(rngs):
                s.position[i] += self.init_noise * rng.normal(size=3)
                s.q[i] += self.init_noise * rng.normal(size=n)
        return x

    def _draw(self, env_ids: Array, rngs: list[np.random.Generator]) -> bool:
        """Draw the episodes of ``env_ids`` (disturbed scenarios): their currents and nominal models (the
        force limits are the batch's); ``False`` (nothing drawn) for a scenario without disturbance."""
        if self.disturbance is None:
            return False
        current = self.scenario.current
        draws = [self.disturbance.draw(rng, self.params, current.duration) for rng in rngs]
        current.set_envs(env_ids, draws)
        for b, d in zip(env_ids, draws, strict=True):
            self._nominals[b] = d.nominal
        mask = np.zeros(self.n_envs, dtype=bool)
        mask[env_ids] = True
        self.world.set_force_limits(np.array([d.tau_max for d in draws]), mask)  # env_ids ascending
        return True

    def reset_all(self, rngs: list[np.random.Generator]) -> tuple[np.ndarray, int]:
        """Reset every environment; returns the observations ``(B, obs)`` and the clipped count."""
        self._rngs = list(rngs)
        drawn = self._draw(np.arange(self.n_envs), rngs)
        self.world.reset(self.initial_states(rngs), nominal=list(self._nominals) if drawn else None)
        self.env_steps[:] = 0
        if self._law_estimate is not None:
            self._law_estimate.restart()
        self.done[:] = False
        return self.observe()

    def reset_some(self, mask: Array, rngs: list[np.random.Generator]) -> tuple[np.ndarray, Array]:
        """Restart the environments of ``mask`` (generators in mask order; each one's clock restarts at 0);
        returns :meth:`observe` ``(envs=mask)``, whose rows of ``mask`` are their first observations."""
        mask = np.asarray(mask, dtype=bool)
        ids = np.flatnonzero(mask)
        for b, rng in zip(ids, rngs, strict=True):
            self._rngs[b] = rng
        drawn = self._draw(ids, rngs)
        self.world.reset_envs(mask, self.initial_states(rngs))
        if drawn and self.world.controller is not None:
            self._restart_estimates(mask)
        self.env_steps[mask] = 0
        if self._law_estimate is not None:
            self._law_estimate.restart(mask)
        self.done[mask] = False
        return self.observe(envs=mask)

    def _restart_estimates(self, mask: Array) -> None:
        """The restarted environments' ``Phi_hat(0)`` from their drawn nominal models (``UVMSWorld.reset_envs``
        restarts them from the scenario's): the law reset with every environment's nominal model, the
        estimates of the others put back."""
        ctrl = self.world.controller
        saved = ctrl.get_state()
        ctrl.reset((self.n_envs,), nominal=list(self._nominals))
        saved["phi_hat"][mask] = ctrl.phi_hat[mask]
        ctrl.set_state(saved)

    # ------------------------------------------------------------------ actions
    def check_actions(self, actions: Any) -> tuple[Array, Array]:
        """``(clipped actions (B, 6 + n), clipped count (B,))``; ``ValueError`` for a wrong shape or NaN/inf."""
        a = real_array(actions, "action")
        if a.shape != (self.n_envs, self.n_dof):
            want = (self.n_dof,) if self.n_envs == 1 else (self.n_envs, self.n_dof)
            raise ValueError(f"action: expected shape {want}, got {np.shape(actions)}")
        if not np.all(np.isfinite(a)):
            raise ValueError(f"action: contains NaN or inf: {a.tolist()}")
        outside = np.abs(a) > 1.0
        return np.clip(a, -1.0, 1.0), outside.sum(axis=-1)

    # ------------------------------------------------------------------ step
    def step(self, actions: Any) -> dict[str, Any]:
        """One environment step of every environment; returns the batched results (see :meth:`_results`)."""
        if np.any(self.done):
            ended = f"the episode of environment(s) {np.flatnonzero(self.done).tolist()} has ended"
            what = "step() called before reset()" if self._rngs[0] is None else ended
            raise RuntimeError(f"UVMSSubRegionEnv: {what}; call reset() first")
        a, clipped = self.check_actions(actions)
        scale = self.residual_scale if self.action_mode == "residual" else self.force_scale
        law = self._law_estimate
        offset = None if law is None else law(self._measured - self.world.state)
        diverged = self.world.step(scale * a, measurement_offset=offset)
        self.env_steps += 1
        true = self._errors(self.world.state)  # once: the measures, and the observation when noise-free
        obs, obs_clipped = self.observe(integrate=True, true=true)
        pot_v, pot_m, dist, e0, f_v, out_m = self._measures(true)
        terminated = diverged | (dist > self.max_vehicle_distance)
        truncated = (self.env_steps >= self.max_steps) & ~terminated
        terms = {
            "region": -self.reward_scale * (pot_v + pot_m) - self.outside_weight * (np.maximum(f_v, 0.0) + out_m),
            "inside": self.inside_bonus * 0.5 * ((f_v <= 0.0).astype(float) + (out_m == 0.0)),
            "margin": -self.margin_weight * np.clip(f_v + self.vehicle_margin, 0.0, self.vehicle_margin),
            "effort": -self.action_cost * np.sum(a * a, axis=-1),
            "attitude": -self.attitude_weight * (1.0 - e0),
            "termination": np.where(terminated, -self.termination_penalty, 0.0),
        }
        reward = sum(terms[name] for name in REWARD_TERMS)
        self.done = terminated | truncated
        return {
            "obs": obs,
            "reward": reward,
            "terminated": terminated,
            "truncated": truncated,
            "reward_terms": terms,
            "P_v": pot_v,
            "P_m": pot_m,
            "vehicle_distance": dist,
            "diverged": diverged,
            "clipped_actions": clipped,
            "clipped_observations": obs_clipped,
            "tau": self.world.last_tau,
        }

    @property
    def info_keys(self) -> tuple[str, ...]:
        """The keys of a ``"numeric"`` info (:mod:`.uvms_infos`)."""
        return UVMS_NUMERIC_KEYS

    # ------------------------------------------------------------------ observation
    def _errors(self, state: Array, ref: Any = None) -> tuple[dict[str, Array], Any]:
        """The law's errors [B 16]-[B 28] of ``state`` at the reference ``ref`` (default: the world's now)."""
        ref = self.world.reference() if ref is None else ref
        return self._probe.reference_velocity(state, ref), ref

    def measured_state(self, envs: Array | None = None) -> Array:
        """The state ``(B, 13 + 2 n)`` the policy observes: the true one, with measurement noise
        (disturbed scenarios) drawn for the environments of the mask ``envs`` (default all)."""
        if self.disturbance is None or self.disturbance.sensor_noise == 0:
            return self.world.state
        rngs = [r if envs is None or envs[b] else None for b, r in enumerate(self._rngs)]
        state = self.disturbance.measurement_noise(self.params, self.world.state, rngs)
        rows = slice(None) if envs is None else np.asarray(envs, dtype=bool)
        self._measured[rows] = state[rows]
        return state

    def _measures(self, true: Any = None) -> tuple[Array, Array, Array, Array, Array, Array]:
        """``(P_v, P_m, |p_v - p_vd|, e~0, f_v, o_m)`` at the true state (``true``: its :meth:`_errors`): ``f_v`` the
        vehicle intersection's largest region-function value (signed, about m; ``o_v = max(0, f_v)``), ``o_m`` the
        metres outside the end-effector's (both 0 unless ``outside_weight``, ``inside_bonus`` or ``margin_weight``)."""
        s, ref = self._errors(self.world.state) if true is None else true
        view = self.world.view
        f_v = out_m = np.zeros(self.n_envs)
        if self.outside_weight > 0 or self.inside_bonus > 0 or self.margin_weight > 0:
            sc = self.scenario
            pm = arm.end_effector_position(self.params, view.q)
            f_v, out_m = sc.vehicle_region.largest_value(view.position - ref.p_v), sc.ee_region.outside(pm - ref.p_m)
        return s["P_v"], s["P_m"], np.linalg.norm(view.position - ref.p_v, axis=-1), s["e0"], f_v, out_m

    def observe(self, envs: Array | None = None, integrate: bool = False, true: Any = None) -> tuple[np.ndarray, Array]:
        """Observations ``(B, obs)`` float32 clipped to the bounds, and the clipped count per environment;
        measurement noise (if any) is drawn for the environments of the mask ``envs`` only (default all); ``integrate``
        advances the features with memory by one step (what :meth:`step` does), else they restart for ``envs`` (a
        reset); ``true``: :meth:`_errors` of the true state, reused when the measured state is the true one."""
        state, ref = self.measured_state(envs), None if true is None else true[1]
        s, ref = true if true is not None and state is self.world.state else self._errors(state, ref)
        view = UVMSState.of(self.params, state)
        rot = quat_to_rot(view.quaternion)
        offset = (np.swapaxes(rot, -1, -2) @ (view.position - ref.p_v)[..., None])[..., 0]
        pm = arm.end_effector_position(self.params, view.q)
        progress = np.minimum(1.0, self.env_steps * self.scenario.env_dt / self.duration)
        obs = np.concatenate(
            (offset, s["e1"], view.velocity, (pm - ref.p_m)[..., [0, 2]], view.q, view.q_dot,
             s["manipulability"][:, None], s["e0"][:, None], progress[:, None]),
            axis=-1,
        )  # fmt: skip
        memory = self._memory.entries(state, offset, self.world.mean_tau, self._nominals, envs, integrate)
        obs = np.concatenate((obs, *memory), axis=-1)
        with np.errstate(over="ignore"):
            obs32 = obs.astype(np.float32)
        outside = (obs32 < self.obs_low) | (obs32 > self.obs_high) | ~np.isfinite(obs32)
        obs32 = np.nan_to_num(obs32, nan=0.0)
        np.minimum(obs32, self.obs_high, out=obs32)
        np.maximum(obs32, self.obs_low, out=obs32)
        return obs32, outside.sum(axis=-1)

