"""A hand-set residual: body-frame PD(I) feedback on the vehicle's offset, added to the printed robust law.

The printed adaptive-robust law [B 49]-[B 56] produces no surge or sway force for a vehicle at rest
inside its intersection (the regressor is evaluated at the reference velocities, about zero, and
``e_pv = 0`` there; :mod:`shoal.controllers.uvms_laws`, note iv), so a steady current pushes the
vehicle out. :class:`UVMSOffsetFeedback` adds what is missing, through the same channel and at the
same rate as a learned residual (the env core's action, once per 0.05 s environment step, on the
*measured* state of the observation, with the env's sensor noise)::

    tau_res = -kp R_v^T (p_v - p_vd) - kd v - ki I_o        (N, body frame; translational axes only)

``R_v^T (p_v - p_vd)`` is the observation's vehicle offset from its sub-region reference (m), ``v``
the measured body linear velocity (m/s) and ``I_o`` (only with ``ki > 0``) the observation's leaky
integral of that offset over ``integral_time`` (m s, :class:`~shoal.envs.uvms_obs_features.OffsetIntegral`);
rotations and joints get nothing. Each axis is limited to
``force_limit`` (N) before the thrusters saturate the total. Not from the papers: a baseline that says
how much of the residual-RL problem a linear correction solves (README, "A linear residual").
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from shoal.envs.tasks.uvms_scenarios import UVMSScenario

from .uvms_agent import UVMSResidualAgent

__all__ = ["UVMS_FEEDBACK", "UVMSOffsetFeedback"]


class UVMSOffsetFeedback(UVMSResidualAgent):
    """The printed law plus ``-kp R^T (p - p_d) - kd v - ki I_o`` on the vehicle (module docstring).

    Args:
        kp: stiffness, N/m (> 0, finite).
        kd: damping, N s/m (>= 0, finite).
        ki: integral gain, N/(m s) (>= 0, finite; 0: no integral, and none in the observation).
        integral_time: the offset integral's leak time constant, s (> 0, finite; used when ``ki > 0``).
        force_limit: the largest residual force per axis, N (> 0, finite; the residual scale).
        name: the policy's name in messages and results.
    """

    def __init__(self, kp: float, kd: float, ki: float = 0.0, integral_time: float = 10.0,
                 force_limit: float = 40.0, name: str = "uvms-robust-pd") -> None:  # fmt: skip
        checks = (("kp", kp, True), ("kd", kd, False), ("ki", ki, False), ("integral_time", integral_time, True),
                  ("force_limit", force_limit, True))  # fmt: skip
        for label, value, positive in checks:
            v = float(value)
            if not np.isfinite(v) or v < 0 or (positive and v == 0):
                raise ValueError(f"UVMSOffsetFeedback.{label}: must be finite and {'> 0' if positive else '>= 0'}, "
                                 f"got {value!r}")  # fmt: skip
        self.kp, self.kd, self.ki = float(kp), float(kd), float(ki)
        self.integral_time, self.force_limit = float(integral_time), float(force_limit)
        super().__init__(name)

    def start(self, scenario: UVMSScenario, seed: int | Sequence[int],
              controller_overrides: dict[str, Any] | None = None) -> None:  # fmt: skip
        """The base's :meth:`~.uvms_agent.UVMSResidualAgent.start`, with the residual scale of the gains."""
        n = scenario.params.n_links
        self.core_kwargs = {"residual_scale": [self.force_limit] * 3 + [0.0] * (3 + n),
                            "offset_integral_time": self.integral_time if self.ki > 0 else 0.0}  # fmt: skip
        self._integral = slice(17 + 2 * n, 20 + 2 * n)  # I_o follows the 17 + 2 n entries of every observation
        super().start(scenario, seed, controller_overrides)

    def act(self, obs: np.ndarray) -> np.ndarray:
        """``tau_res / force_limit`` on the translational axes (clipped to ``[-1, 1]`` by the driver)."""
        offset, velocity = obs[:, 0:3].astype(float), obs[:, 6:9].astype(float)
        force = -self.kp * offset - self.kd * velocity
        if self.ki > 0:
            force -= self.ki * obs[:, self._integral].astype(float)
        action = np.zeros((obs.shape[0], self.core.n_dof))
        action[:, :3] = force / self.force_limit
        return action


#: The feedback baselines: name -> (keyword arguments of :class:`UVMSOffsetFeedback`, description). The
#: gains were set by hand on the selection seeds 1,000,000+ of ``uvms-robust-disturbed`` (three sets tried;
#: README, "A linear residual").
UVMS_FEEDBACK: dict[str, tuple[dict[str, float], str]] = {
    "uvms-robust-pd": ({"kp": 200.0, "kd": 100.0},
                       "[B 49]-[B 56] as printed plus a body-frame PD residual on the measured vehicle offset "
                       "(kp 200 N/m, kd 100 N s/m, at 20 Hz; not from the papers)"),
    "uvms-robust-pid": ({"kp": 200.0, "kd": 100.0, "ki": 50.0, "integral_time": 10.0},
                        "uvms-robust-pd plus ki 50 N/(m s) on the offset's leaky integral (10 s; not from the papers)"),
}  # fmt: skip
