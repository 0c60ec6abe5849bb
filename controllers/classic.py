"""Comparison laws: PD with restoring compensation, and computed torque (oracle).

Both steer each vehicle to the centre of its slot, ``eta_goal = [eta_d1 + c_i; eta_d2]``
(the target point the boundary law reaches through its potential).

* :class:`PDController`: ``tau = -J^T K_p (eta - eta_goal) - K_d (nu - J^-1 eta_goal_dot)
  + g_hat(eta)``, ``g_hat`` the nominal model's restoring forces.
* :class:`ComputedTorqueController`: the passivity-based law of [A 24] with the exact
  parameters and no adaptation, on the quadratic potential
  ``1/2 (eta - eta_goal)^T K_p (eta - eta_goal)``: ``tau = Y(nu_r, nu_r_dot) theta_true
  - K_v r - J^T K_p e``. Given the plant's true parameters it is the best a model-based
  law can do (it does not know the current).

Restoring forces and model terms come from the shared regressor (``Y`` at zero velocity
and acceleration is ``g(eta)``), never from a second implementation.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from shoal.envs.physics.dynamics import regressor
from shoal.envs.physics.params import VehicleParams
from shoal.envs.physics.state import VehicleState
from shoal.envs.physics.validation import finite_array
from shoal.envs.tasks.potentials import wrap_angle
from shoal.envs.tasks.task import PoseReference

from .adaptive_boundary import theta_per_env
from .base import Controller
from .kinematics import reference_velocity

Array = NDArray[np.float64]


def _gain_vector(value: ArrayLike, name: str) -> Array:
    v = np.broadcast_to(np.asarray(value, dtype=float), (6,)).copy()
    if np.any(v < 0) or not np.all(np.isfinite(v)):
        raise ValueError(f"{name}: six non-negative finite gains expected, got {value!r}")
    return v


class _SlotController(Controller):
    """Shared set-up: nominal parameters per environment and the slot goal."""

    def __init__(self, nominal: VehicleParams, slots: ArrayLike, structure: str | None) -> None:
        super().__init__()
        if not isinstance(nominal, VehicleParams):
            raise ValueError(f"{type(self).__name__}.nominal: expected VehicleParams, got {type(nominal).__name__}")
        self.nominal = nominal
        self.slots = finite_array(type(self).__name__, "slots", slots, (None, 3))
        self.structure = structure or ("paper" if nominal.is_paper_structure else "full")
        self.theta: Array | None = None

    def reset(self, batch_shape, rng=None, nominal=None) -> None:
        super().reset(batch_shape, rng, nominal)
        if not batch_shape or batch_shape[-1] != len(self.slots):
            raise ValueError(f"{type(self).__name__}.reset: batch_shape {tuple(batch_shape)} must end in the "
                             f"{len(self.slots)} vehicles of its slots")  # fmt: skip
        k = self.nominal.theta(self.structure).size
        shape = (*batch_shape, k)
        if nominal is None:
            self.theta = np.broadcast_to(self.nominal.theta(self.structure), shape).copy()
        else:
            self.theta = theta_per_env(nominal, self.structure, shape)

    def reset_envs(self, env_ids: list[int], nominal: list[VehicleParams]) -> None:
        for b, params in zip(env_ids, nominal, strict=True):
            self.theta[b] = params.theta(self.structure)

    def _goal_error(self, state: VehicleState, reference: PoseReference) -> Array:
        e1 = state.position - (reference.position + self.slots)
        e2 = wrap_angle(state.euler - reference.euler)
        return np.concatenate((e1, e2), axis=-1)

    def _model(self, state: VehicleState, nu_r: Array, nu_r_dot: Array) -> Array:
        y = regressor(state, nu_r, nu_r_dot, self.structure)
        return (y @ self.theta[..., None])[..., 0]


class PDController(_SlotController):
    """PD toward the slot with restoring-force compensation from the nominal model.

    Args:
        nominal: nominal vehicle model (restoring forces).
        slots: ``(N, 3)`` slot offsets from the common reference (m).
        k_p: proportional gains on ``eta`` error (N/m, N m/rad), six or a scalar.
        k_d: damping gains on the body velocity error (N s/m, N m s/rad).
    """

    name = "pd"

    def __init__(
        self,
        nominal: VehicleParams,
        slots: ArrayLike,
        k_p: ArrayLike = (40.0, 40.0, 40.0, 10.0, 10.0, 10.0),
        k_d: ArrayLike = (100.0, 100.0, 100.0, 10.0, 10.0, 10.0),
        structure: str | None = None,
    ) -> None:
        super().__init__(nominal, slots, structure)
        self.k_p = _gain_vector(k_p, "PDController.k_p")
        self.k_d = _gain_vector(k_d, "PDController.k_d")

    def compute(self, state: VehicleState, reference: PoseReference, t: float) -> Array:
        e = self._goal_error(state, reference)
        zero_hessian = np.zeros((*e.shape, 6))
        # With alpha -> 0 the reference velocity is J^-1 eta_goal_dot; reuse the kinematics.
        ref = reference_velocity(
            state,
            self.k_p * e,
            zero_hessian,
            reference.pose_rate,
            reference.pose_acceleration,
            1e-300,
        )
        zeros = np.zeros_like(e)
        # Y(eta, nu, 0, 0) theta = g(eta) exactly: C(nu) 0 = 0 and D(nu) 0 = 0.
        g_hat = self._model(state, zeros, zeros)
        tau = -ref.jt_grad - self.k_d * (state.velocity - ref.nu_r) + g_hat
        self.diagnostics = {"error": e}
        return tau


class ComputedTorqueController(_SlotController):
    """Passivity-based computed torque with known parameters (no adaptation).

    Args:
        nominal: the model used; pass the plant's true parameters for the oracle.
        slots: ``(N, 3)`` slot offsets (m).
        k_p: stiffness of the quadratic slot potential (six or scalar).
        alpha: reference-velocity gain (1/s).
        k_v: filtered-error gains ``K_v``.
    """

    name = "oracle"

    def __init__(
        self,
        nominal: VehicleParams,
        slots: ArrayLike,
        k_p: ArrayLike = (40.0, 40.0, 40.0, 10.0, 10.0, 10.0),
        alpha: float = 0.02,
        k_v: ArrayLike = (100.0, 100.0, 100.0, 10.0, 10.0, 10.0),
        max_reference_speed: float = 0.3,
        structure: str | None = None,
    ) -> None:
        super().__init__(nominal, slots, structure)
        self.k_p = _gain_vector(k_p, "ComputedTorqueController.k_p")
        self.k_v = _gain_vector(k_v, "ComputedTorqueController.k_v")
        if not (np.isfinite(alpha) and alpha > 0):
            raise ValueError(f"ComputedTorqueController.alpha: must be positive, got {alpha}")
        self.alpha = float(alpha)
        if isinstance(max_reference_speed, bool) or not max_reference_speed > 0:  # also NaN; inf: no bound
            raise ValueError(f"ComputedTorqueController.max_reference_speed: must be > 0, got {max_reference_speed!r}")
        self.max_reference_speed = float(max_reference_speed)

    def compute(self, state: VehicleState, reference: PoseReference, t: float) -> Array:
        e = self._goal_error(state, reference)
        hessian = np.broadcast_to(np.diag(self.k_p), (*e.shape, 6))
        ref = reference_velocity(
            state,
            self.k_p * e,
            hessian,
            reference.pose_rate,
            reference.pose_acceleration,
            self.alpha,
            self.max_reference_speed,
        )
        r = state.velocity - ref.nu_r
        tau = -ref.jt_grad - self.k_v * r + self._model(state, ref.nu_r, ref.nu_r_dot)
        self.diagnostics = {"error": e, "r": r}
        return tau
