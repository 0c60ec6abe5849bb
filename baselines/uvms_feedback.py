"""A hand-set residual: body-frame PD feedback on the vehicle's offset, added to the printed robust law.

The printed adaptive-robust law [B 49]-[B 56] produces no surge or sway force for a vehicle at rest
inside its intersection (the regressor is evaluated at the reference velocities, about zero, and
``e_pv = 0`` there; :mod:`shoal.controllers.uvms_laws`, note iv), so a steady current pushes the
vehicle out. :class:`UVMSOffsetFeedback` adds what is missing, through the same channel and at the
same rate as a learned residual (the env core's action, once per 0.05 s environment step, on the
*measured* state of the observation, with the env's sensor noise)::

    tau_res = -kp R_v^T (p_v - p_vd) - kd v        (N, body frame; translational axes only)

``R_v^T (p_v - p_vd)`` is the observation's vehicle offset from its sub-region reference (m) and ``v``
the measured body linear velocity (m/s); rotations and joints get nothing. Each axis is limited to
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
    """The printed law plus ``-kp R^T (p - p_d) - kd v`` on the vehicle (module docstring).

    Args:
        kp: stiffness, N/m (> 0, finite).
        kd: damping, N s/m (>= 0, finite).
        force_limit: the largest residual force per axis, N (> 0, finite; the residual scale).
        name: the policy's name in messages and results.
    """

    def __init__(self, kp: float, kd: float, force_limit: float = 40.0, name: str = "uvms-robust-pd") -> None:
        for label, value, low in (("kp", kp, 0.0), ("kd", kd, None), ("force_limit", force_limit, 0.0)):
            v = float(value)
            if not np.isfinite(v) or v < 0 or (low is not None and v <= low):
                bound = "> 0" if low is not None else ">= 0"
                raise ValueError(f"UVMSOffsetFeedback.{label}: must be finite and {bound}, got {value!r}")
        self.kp, self.kd, self.force_limit = float(kp), float(kd), float(force_limit)
        super().__init__(name)

    def start(self, scenario: UVMSScenario, seed: int | Sequence[int],
              controller_overrides: dict[str, Any] | None = None) -> None:  # fmt: skip
        """The base's :meth:`~.uvms_agent.UVMSResidualAgent.start`, with the residual scale of the gains."""
        n = scenario.params.n_links
        self.core_kwargs = {"residual_scale": [self.force_limit] * 3 + [0.0] * (3 + n)}
        super().start(scenario, seed, controller_overrides)

    def act(self, obs: np.ndarray) -> np.ndarray:
        """``tau_res / force_limit`` on the translational axes (clipped to ``[-1, 1]`` by the driver)."""
        offset, velocity = obs[:, 0:3].astype(float), obs[:, 6:9].astype(float)
        action = np.zeros((obs.shape[0], self.core.n_dof))
        action[:, :3] = (-self.kp * offset - self.kd * velocity) / self.force_limit
        return action


#: The shipped feedback baselines: name -> (kp N/m, kd N s/m, description). The gains were set by hand
#: on the selection seeds 1,000,000+ of ``uvms-robust-disturbed`` (three pairs tried; README).
UVMS_FEEDBACK: dict[str, tuple[float, float, str]] = {
    "uvms-robust-pd": (200.0, 100.0, "[B 49]-[B 56] as printed plus a body-frame PD residual on the measured vehicle "
                       "offset (kp 200 N/m, kd 100 N s/m, at 20 Hz; not from the papers)"),
}  # fmt: skip
