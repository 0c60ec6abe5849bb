"""Gymnasium environment for UVMS sub-region tracking with the analytic law as the base policy.

:class:`UVMSSubRegionEnv` wraps one UVMS scenario (:mod:`shoal.envs.uvms_scenarios`).
Every environment step lasts the scenario's ``env_dt`` (0.05 s) and runs
``env_dt / control_dt`` physics substeps (RK4); the sub-region controller
(:class:`~shoal.controllers.uvms.UVMSSubRegionController`) is re-evaluated at every substep
while the agent's action is held over the whole step.

Action (``Box(-1, 1, (6 + n,))``, float32), by ``action_mode``:

* ``"residual"`` (default): ``tau = tau_controller + residual_scale * a`` (N, N m);
  ``residual_scale`` defaults to ``(20, 20, 20, 5, 5, 5, 2, ..., 2)``.
* ``"force"``: ``tau = force_scale * a``, the controller is not used;
  ``force_scale`` defaults to ``(200, 200, 200, 50, 50, 50, 20, ..., 20)``.

Observation (``Box(-inf, inf, (17 + 2 n,))``, float32; 23 entries for 3 links)::

    [R_v^T (p_v - p_vd)  (3)  vehicle offset from its sub-region reference, body frame (m)
     e~1                 (3)  attitude-error vector part ([B 23])
     nu                  (6)  vehicle body velocity (m/s, rad/s)
     p_m - p_md          (2)  end-effector offset from its circle centre, vehicle x-z plane (m)
     q, q_dot            (2n) joint angles (rad) and rates (rad/s)
     det(J J^T)          (1)  manipulability [B 91]
     e~0                 (1)  attitude-error scalar part
     t / duration        (1)  episode progress]

Reward per step: ``-(reward_scale * (P_v + P_m) + action_cost * |a|^2)`` with ``P_v``,
``P_m`` the sub-region potentials ``sum_j b_j/2 max(0, f_j)^2`` of the vehicle and the
end-effector ([B 45]-[B 48]; zero inside every sub-region), evaluated at the end of the
step, plus ``attitude_weight * (1 - e~0)``. Termination: non-finite state or the vehicle
more than ``max_vehicle_distance`` (2 m) from its reference (reward ``-termination_penalty``).
Truncation at the scenario duration. Not registered with Gymnasium here.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from shoal.controllers.uvms import UVMSSubRegionController

from .physics import uvms as U
from .physics.rotations import quat_to_rot
from .uvms_scenarios import make_uvms_scenario

__all__ = ["UVMSSubRegionEnv"]


class UVMSSubRegionEnv(gym.Env):
    """Single UVMS, sub-region tracking, residual (or direct) generalised-force actions."""

    metadata = {"render_modes": []}  # noqa: RUF012 - gymnasium convention

    def __init__(
        self,
        scenario: str = "uvms-sim1",
        action_mode: str = "residual",
        duration: float | None = None,
        residual_scale: Any = None,
        force_scale: Any = None,
        reward_scale: float = 100.0,
        action_cost: float = 1e-3,
        attitude_weight: float = 1.0,
        max_vehicle_distance: float = 2.0,
        termination_penalty: float = 100.0,
        init_noise: float = 0.0,
        scenario_options: dict[str, Any] | None = None,
        render_mode: str | None = None,
    ) -> None:
        if action_mode not in ("residual", "force"):
            raise ValueError(f"UVMSSubRegionEnv.action_mode: expected 'residual' or 'force', got {action_mode!r}")
        self.scenario = make_uvms_scenario(scenario, **(scenario_options or {}))
        self.params = self.scenario.params
        n = self.params.n_links
        nd = self.params.n_dof
        self.action_mode = action_mode
        self.duration = float(self.scenario.duration if duration is None else duration)
        self.residual_scale = np.asarray(
            residual_scale if residual_scale is not None else [20.0] * 3 + [5.0] * 3 + [2.0] * n, dtype=float
        )
        self.force_scale = np.asarray(
            force_scale if force_scale is not None else [200.0] * 3 + [50.0] * 3 + [20.0] * n, dtype=float
        )
        for name in ("residual_scale", "force_scale"):
            if getattr(self, name).shape != (nd,):
                raise ValueError(f"UVMSSubRegionEnv.{name}: expected {nd} entries")
        self.reward_scale = float(reward_scale)
        self.action_cost = float(action_cost)
        self.attitude_weight = float(attitude_weight)
        self.max_vehicle_distance = float(max_vehicle_distance)
        self.termination_penalty = float(termination_penalty)
        self.init_noise = float(init_noise)
        self.render_mode = render_mode
        self.action_space = spaces.Box(-1.0, 1.0, shape=(nd,), dtype=np.float32)
        self.obs_size = 17 + 2 * n
        self.observation_space = spaces.Box(-np.inf, np.inf, shape=(self.obs_size,), dtype=np.float32)
        self.controller = UVMSSubRegionController.from_scenario(self.scenario)
        self._state: np.ndarray | None = None
        self._t = 0.0

    # ------------------------------------------------------------------ helpers
    def _observation(self) -> np.ndarray:
        x, sc, n = self._state, self.scenario, self.params.n_links
        ref = sc.reference(self._t)
        s = self.controller.reference_velocity(x, ref)
        rot = quat_to_rot(x[3:7])
        pm = U.end_effector_position(self.params, x[13 : 13 + n])
        obs = np.concatenate(
            (
                rot.T @ (x[0:3] - ref.p_v),
                s["e1"],
                x[7:13],
                (pm - ref.p_m)[[0, 2]],
                x[13 : 13 + n],
                x[13 + n :],
                [s["manipulability"], s["e0"], min(1.0, self._t / self.duration)],
            )
        )
        return obs.astype(np.float32)

    def _potentials(self) -> tuple[float, float, float]:
        x, sc, n = self._state, self.scenario, self.params.n_links
        ref = sc.reference(self._t)
        p_v = float(sc.vehicle_region.potential(ref.p_v - x[0:3])[0])
        pm = U.end_effector_position(self.params, x[13 : 13 + n])
        p_m = float(sc.ee_region.potential(ref.p_m - pm)[0])
        return p_v, p_m, float(np.linalg.norm(x[0:3] - ref.p_v))

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        x = self.scenario.initial_state()
        if self.init_noise > 0:
            n = self.params.n_links
            x[0:3] += self.init_noise * self.np_random.normal(size=3)
            x[13 : 13 + n] += self.init_noise * self.np_random.normal(size=n)
        self._state = x
        self._t = 0.0
        self.controller.reset(())
        return self._observation(), {"t": 0.0}

    def step(self, action):
        if self._state is None:
            raise RuntimeError("UVMSSubRegionEnv: call reset() first")
        a = np.clip(np.asarray(action, dtype=float), -1.0, 1.0)
        sc = self.scenario
        dt = sc.control_dt
        terminated = False
        tau = np.zeros(self.params.n_dof)
        for _ in range(sc.substeps):
            if self.action_mode == "residual":
                tau = self.controller(self._state, sc.reference(self._t), self._t) + self.residual_scale * a
            else:
                tau = self.force_scale * a
            self._state = U.rk4_step(self.params, self._state, tau, dt, self._t, sc.current)
            self._t += dt
            if not np.all(np.isfinite(self._state)):
                terminated = True
                break
        if terminated:
            self._state = np.nan_to_num(self._state, nan=0.0, posinf=0.0, neginf=0.0)
            self._state[3:7] = [1.0, 0.0, 0.0, 0.0]
            return self._observation(), -self.termination_penalty, True, False, {"t": self._t, "diverged": True}
        p_v, p_m, dist = self._potentials()
        e0 = float(self.controller.reference_velocity(self._state, sc.reference(self._t))["e0"])
        reward = -(
            self.reward_scale * (p_v + p_m) + self.action_cost * float(a @ a) + self.attitude_weight * (1.0 - e0)
        )
        if dist > self.max_vehicle_distance:
            terminated = True
            reward -= self.termination_penalty
        truncated = self._t >= self.duration - 1e-9
        info = {"t": self._t, "P_v": p_v, "P_m": p_m, "tau": tau}
        return self._observation(), float(reward), terminated, bool(truncated and not terminated), info
