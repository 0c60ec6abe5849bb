"""The multi-AUV adaptive union-of-boundaries controller of Ismail 2012 ([A 18]-[A 29]).

For each vehicle ``i`` (batched over ``(B, N)``), with ``Delta_xi_i`` the gradient of the
task potential (multiplicative union with edge slots [A 18], plus the attitude band):

* reference velocity ``nu_r = J^-1 (eta_d_dot - sigma(alpha Delta_xi))`` [A 19], ``sigma`` the
  radial bound of :mod:`.kinematics` (identity by default);
* filtered error ``r = nu - nu_r`` [A 20];
* control ``tau = -J^T Delta_xi - K_v r + Y(eta, nu, nu_r, nu_r_dot) theta_hat`` [A 24];
* adaptation ``theta_hat_dot = -L_d Y^T r`` [A 25], integrated by explicit Euler at the
  control rate (``dt``);
* ``nu_r_dot`` analytic [A 23] (region Hessians, ``d/dt J^-1``, reference acceleration).

The regressor is the plant model's own (:func:`~shoal.envs.physics.dynamics.regressor`),
in the paper's parameter structure where the nominal model allows it, else the full one.
Lyapunov function [A 27], evaluated by :func:`lyapunov_value` with the *true* model::

    V = sum_i 1/2 r_i^T M r_i + 1/2 theta_tilde_i^T L_d^-1 theta_tilde_i + P_i

with ``V_dot = -sum r^T (D + K_v) r - alpha sum Delta_xi^T sigma-weighted Delta_xi <= 0`` [A 29]
in the nominal case (true model structure, no current, no force saturation).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from shoal.envs.physics.dynamics import regressor, theta_size
from shoal.envs.physics.params import VehicleParams
from shoal.envs.physics.state import VehicleState
from shoal.envs.physics.validation import finite_array, positive_number
from shoal.envs.tasks.scenarios import GAIN_PROFILES
from shoal.envs.tasks.task import PoseReference, UnionBoundaryTask

from .base import Controller
from .kinematics import reference_velocity

Array = NDArray[np.float64]

#: Printed gains of [A section 4] (``MATH.md`` section 4).
PAPER_GAINS: dict[str, Any] = {key: GAIN_PROFILES["paper"][key] for key in ("alpha", "k_v")}


class AdaptiveBoundaryController(Controller):
    """Adaptive boundary-tracking law [A 19]-[A 25] for ``N`` vehicles at once.

    Args:
        nominal: the model the controller believes in (gives ``theta_hat(0)`` unless
            ``theta0`` is given); it may differ from the plant.
        task: the union-of-boundaries task (potential, slots, attitude band).
        dt: control period (s) for integrating the adaptation law.
        alpha: potential gain in the reference velocity [A 19] (paper: 1).
        k_v: diagonal of ``K_v`` [A 24] (paper: ``2.08 x3, 1.1 x3``).
        adaptation_gain: ``L_d = adaptation_gain * I`` [A 25]; ``0`` freezes the estimate.
        max_reference_speed: bound ``v_max`` (m/s and rad/s) of the potential part of the
            reference velocity; ``inf`` is the paper's unbounded law.
        structure: regressor structure, ``"paper"`` (20 parameters, [B 89]) or ``"full"``
            (58); default ``"paper"`` when the nominal model allows it.
        theta0: initial estimate ``theta_hat(0)`` in that structure.
    """

    name = "adaptive"

    def __init__(
        self,
        nominal: VehicleParams,
        task: UnionBoundaryTask,
        dt: float,
        alpha: float = PAPER_GAINS["alpha"],
        k_v: ArrayLike = PAPER_GAINS["k_v"],
        adaptation_gain: float = 0.0,
        max_reference_speed: float = np.inf,
        structure: str | None = None,
        theta0: ArrayLike | None = None,
    ) -> None:
        super().__init__()
        o = "AdaptiveBoundaryController"
        if not isinstance(nominal, VehicleParams):
            raise ValueError(f"{o}.nominal: expected VehicleParams, got {type(nominal).__name__}")
        if not isinstance(task, UnionBoundaryTask):
            raise ValueError(f"{o}.task: expected a UnionBoundaryTask (Scenario.build_task()), got {task!r}")
        dt, alpha = positive_number(o, "dt", dt), positive_number(o, "alpha", alpha)
        k_v = np.asarray(k_v, dtype=float)
        if k_v.shape != (6,) or np.any(k_v <= 0) or not np.all(np.isfinite(k_v)):
            raise ValueError(f"AdaptiveBoundaryController.k_v: six positive gains, got {k_v}")
        if not (np.isfinite(adaptation_gain) and adaptation_gain >= 0):
            raise ValueError("AdaptiveBoundaryController.adaptation_gain: must be >= 0")
        if not max_reference_speed > 0:
            raise ValueError("AdaptiveBoundaryController.max_reference_speed: must be > 0")
        self.nominal = nominal
        self.task = task
        self.dt = float(dt)
        self.alpha = float(alpha)
        self.k_v = k_v
        self.adaptation_gain = float(adaptation_gain)
        self.max_reference_speed = float(max_reference_speed)
        if structure is None:
            structure = "paper" if nominal.is_paper_structure else "full"
        self.structure = structure
        k = theta_size(structure)
        theta0 = nominal.theta(structure) if theta0 is None else finite_array(o, "theta0", theta0, (k,))
        self.theta0 = theta0
        self.theta_hat: Array | None = None

    @classmethod
    def from_scenario(cls, scenario, nominal: VehicleParams, **overrides: Any):
        """Build with the scenario's task and resolved gains."""
        g = scenario.resolved_gains()
        kwargs: dict[str, Any] = {
            "dt": scenario.dt,
            "alpha": g["alpha"],
            "k_v": g["k_v"],
            "adaptation_gain": g["adaptation_gain"],
            "max_reference_speed": g["max_reference_speed"],
        }
        kwargs.update(overrides)
        return cls(nominal, scenario.build_task(), **kwargs)

    def reset(
        self,
        batch_shape: tuple[int, ...],
        rng: np.random.Generator | None = None,
        nominal: list[VehicleParams] | None = None,
    ) -> None:
        super().reset(batch_shape, rng, nominal)
        n = self.task.n_vehicles
        if n and (not batch_shape or batch_shape[-1] != n):
            raise ValueError(f"AdaptiveBoundaryController.reset: batch_shape {tuple(batch_shape)} must end in the "
                             f"{n} vehicles of the task's slots")  # fmt: skip
        shape = (*batch_shape, self.theta0.size)
        if nominal is None:
            self.theta_hat = np.broadcast_to(self.theta0, shape).copy()
        else:
            self.theta_hat = theta_per_env(nominal, self.structure, shape)

    def reset_envs(self, env_ids: list[int], nominal: list[VehicleParams]) -> None:
        """Restart the estimate of some environments (auto-reset) from their nominal models."""
        if self.theta_hat is None:
            raise RuntimeError("AdaptiveBoundaryController: call reset first")
        for b, params in zip(env_ids, nominal, strict=True):
            self.theta_hat[b] = params.theta(self.structure)

    def compute(self, state: VehicleState, reference: PoseReference, t: float) -> Array:
        ev = self.task.evaluate(state.position, state.euler, reference.position, reference.euler, t)
        ref = reference_velocity(
            state,
            ev.grad,
            ev.hessian,
            reference.pose_rate,
            reference.pose_acceleration,
            self.alpha,
            self.max_reference_speed,
            ev.grad_t,
        )
        r = state.velocity - ref.nu_r
        y = regressor(state, ref.nu_r, ref.nu_r_dot, self.structure)
        theta = self.theta_hat
        tau = -ref.jt_grad - self.k_v * r + (y @ theta[..., None])[..., 0]
        self.diagnostics = {
            "delta_xi": ev.grad,
            "r": r,
            "potential": ev.potential,
            "union_potential": ev.union,
            "theta_hat": theta.copy(),
            "nu_r": ref.nu_r,
        }
        if self.adaptation_gain > 0:
            theta_dot = -self.adaptation_gain * (np.swapaxes(y, -1, -2) @ r[..., None])[..., 0]
            self.theta_hat = theta + self.dt * theta_dot
        return tau

    def get_state(self) -> dict[str, Any]:
        return {"theta_hat": None if self.theta_hat is None else self.theta_hat.copy()}


def theta_per_env(nominal: list[VehicleParams], structure: str, shape: tuple[int, ...]) -> Array:
    """Stack one parameter vector per environment and broadcast over the vehicles."""
    if len(nominal) != shape[0]:
        raise ValueError(f"nominal: {len(nominal)} models for {shape[0]} environments")
    per_env = np.stack([p.theta(structure) for p in nominal])
    return np.broadcast_to(
        per_env.reshape(shape[0], *([1] * (len(shape) - 2)), shape[-1]), shape
    ).copy()


def lyapunov_value(
    plant: VehicleParams,
    structure: str,
    r: Array,
    theta_hat: Array,
    potential: Array,
    adaptation_gain: float,
) -> Array:
    """``V`` of [A 27] per environment (summed over the vehicle axis ``-1``).

    Uses the plant's true mass matrix and parameters (for evaluation only). With
    ``adaptation_gain = 0`` the estimate is frozen and the ``theta_tilde`` term is a
    constant, left out.
    """
    m = plant.mass_matrix
    kinetic = 0.5 * np.sum(r * (r @ m.T), axis=-1)
    total = kinetic + potential
    if adaptation_gain > 0:
        tilde = theta_hat - plant.theta(structure)
        total = total + 0.5 * np.sum(tilde * tilde, axis=-1) / adaptation_gain
    return np.sum(total, axis=-1)
