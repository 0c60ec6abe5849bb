"""Sub-region tracking control of an underwater vehicle-manipulator system [B 16]-[B 56].

Two laws on the model of :mod:`shoal.envs.physics.uvms` (``MATH.md`` section 6):

* :class:`UVMSSubRegionController` (``law="adaptive"``): the adaptive sub-region law
  [B 16]-[B 31] with the multiple-sub-region intersection [B 45]-[B 48] and the
  null-space sub-task velocity ``z = k grad H`` [B 13];
* the same class with ``law="robust"``: the adaptive-robust law [B 49]-[B 56].

Errors and reference velocities (paper signs: ``dp = p_d - p`` [B 16]-[B 19])::

    e_pv = sum_j b_j max(0, f_j(dp_v)) df_j/d(dp_v)          (IntersectionPotential.error)
    e~ = e^* (x) e_d  (scalar part e~0 >= 0),  R~ = R(e~) = R^T R_d
    e_pm = sum_i b_i max(0, f_i(dp_m)) df_i/d(dp_m)           (vehicle frame, x-z plane)
    zeta_r = [R^T (p_vd_dot + lambda_v1 e_pv);
              R~ omega_d + lambda_v2 e~1;
              J^+ (p_md_dot + lambda_m1 e_pm) + (I - J^+ J) z]          [B 21]-[B 26]
    r = zeta_r - zeta,   e_sub = (I - J^+ J) r_m                        [B 27]-[B 28]
    tau = K0 Kp [e_pv; e~1; e_pm] + K_r r + Y(q, eta, zeta, zeta_r, zeta_r_dot) Phi_hat   [B 30]
    Phi_hat_dot = Gamma^-1 Y^T r                                        [B 31]

with ``K0 = blockdiag(R^T, I3, J^T)``. The attitude error quaternion is written so
that ``e~1`` is the body-frame rotation towards the desired attitude; its propagation is
``e~0_dot = -1/2 e~1^T w~``, ``e~1_dot = 1/2 (e~0 I - S(e~1)) w~``, ``w~ = R~ omega_d - omega``
(the body-frame form of [B 24]; [B 24] prints ``+S(e~1)`` for the transposed
convention of [B 2]). ``e~0 != 0`` is needed [B Remark 3]; ``e~`` is sign-flipped to keep
``e~0 >= 0`` (shortest rotation). ``zeta_r_dot`` is analytic: region Hessians for
``e_pv_dot``/``e_pm_dot``, ``d/dt J^+`` from ``J_dot``, the sub-task Hessian (analytic for
the joint-limit term, a central difference of the analytic gradient along ``q_dot``,
step 1e-6 rad, for the manipulability term).

Gains (``MATH.md`` section 6) ``Kp`` has 9 entries: vehicle position (3), vehicle attitude
(3), end-effector (3). The end-effector task here is the planar position ``(x, z)``
(``J_M`` 2 x n, one redundant DOF): the first two end-effector entries are used and the
third (the printed ``km2`` slot) is ignored. ``lambda_v1, lambda_v2, lambda_m1``, the
sub-task gain ``k`` and ``Gamma^-1`` are not printed: they are named, documented
parameters of :class:`UVMSGains` [choice].

Regressor options (``regressor=``):

* ``"blockdiag"`` (the paper's [B 89]): ``Y = blockdiag(Y_v, Y_m)``. ``Y_v`` is the
  vehicle-alone regressor (6 x 20); ``Y_m`` the arm's joint-torque regressor with the
  vehicle held still (``nu = 0``, vehicle parts of ``zeta_r``, ``zeta_r_dot`` zero), gravity
  still seen through the vehicle attitude (``n x 20 n``). The vehicle-arm coupling is
  unmodelled: the feedback must reject it.
* ``"coupled"``: the exact regressor of the full coupled model (``(6 + n) x 20 (1 + n)``).

Both come from :func:`shoal.envs.physics.uvms.regressor` (the plant's own kernel), so
with the exact regressor ``Y Phi = M zeta_r_dot + C zeta_r + D zeta_r + g`` holds to
round-off for the true ``Phi`` (no current).

The adaptive-robust law [B 49]-[B 56] as printed, and how it behaves: :mod:`.uvms_laws`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from shoal.envs.physics import uvms as U
from shoal.envs.physics.rotations import cross, quat_to_rot
from shoal.envs.physics.uvms_state import UVMSState
from shoal.envs.tasks.potentials import IntersectionPotential
from shoal.envs.tasks.uvms_task import PAPER_GAINS_ROBUST, PAPER_GAINS_SIM, SubTask, UVMSGains, UVMSReference

from .base import Controller
from .uvms_laws import (
    adaptive_update,
    attitude_error,
    attitude_reference_velocity,
    control_torque,
    joint_reference_velocity,
    lyapunov_terms,
    mv,
    null_space_term,
    regressor_transpose_times,
    robust_epsilon,
    robust_parameter_estimate,
    vehicle_reference_velocity,
)

Array = NDArray[np.float64]

__all__ = [
    "PAPER_GAINS_ROBUST",
    "PAPER_GAINS_SIM",
    "SubTask",
    "UVMSGains",
    "UVMSReference",
    "UVMSSubRegionController",
    "adaptive_update",
    "attitude_error",
    "attitude_reference_velocity",
    "control_torque",
    "joint_reference_velocity",
    "null_space_term",
    "robust_epsilon",
    "robust_parameter_estimate",
    "vehicle_reference_velocity",
]

_XZ = [0, 2]


def _column(t: Any) -> Array:
    """Per-environment times ``(B,)`` as a column ``(B, 1)`` (broadcasts against parameter axes); floats as they are."""
    t = np.asarray(t, dtype=float)
    return t[..., None] if t.ndim else t
_LAWS = ("adaptive", "robust")
_REGRESSORS = ("blockdiag", "coupled")


@dataclass
class UVMSSubRegionController(Controller):
    """Adaptive (or adaptive-robust) sub-region tracking controller of a UVMS.

    Args:
        params: nominal model (only its kinematics enter the regressor; its dynamic
            parameters give ``Phi_hat(0)``).
        vehicle_region: :class:`IntersectionPotential` of the vehicle sub-regions in the
            offset ``dp_v`` (m); weights are the paper's ``b_j`` (already divided by
            ``k_v1`` where [B 45] says so).
        ee_region: the same for the end-effector, in the vehicle frame (planar regions in
            the x-z plane, e.g. :class:`~shoal.envs.tasks.regions.PlanarCircle`).
        gains: :class:`UVMSGains`.
        subtask: :class:`SubTask` (default none).
        law: ``"adaptive"`` [B 30]-[B 31] or ``"robust"`` [B 51]-[B 56].
        regressor: ``"blockdiag"`` (paper) or ``"coupled"`` (exact).
        phi0_scale: ``Phi_hat(0) = phi0_scale * Phi_nominal`` (adaptive parameters).
        sigma_r, rho, phi_lower: robust-law constants (``phi_lower`` scalar or vector for
            the robust block, or ``"nominal"`` for the nominal parameters of that block; the paper: 0).
        robust_block: ``"vehicle"`` (paper) or ``"all"``: the parameters under [B 54].
        robust_sign: -1 as printed in [B 54]; +1 the stabilising sign (module docstring).
        robust_delta: smoothing of the direction of ``eps`` (N m units of ``Y^T r``).
        tau_max: optional per-axis saturation ``(6 + n,)`` (None: none).
        current: ``None`` (the paper's robust simulation: the current is an unknown bounded
            disturbance, [B 97]) or a measured current ``current(t) -> (v_c, v_c_dot)`` (NED)
            whose relative velocities enter the regressor's hydrodynamic terms: the dynamic
            compensation of [B 96] (vehicle block only with ``regressor="blockdiag"``). The
            paper's parameter structure lumps the added mass into the rigid-body mass, so
            only the damping (and restoring) terms see the relative velocity: the
            compensation is exact for drag, not for the added-mass (Munk) terms.
    """

    params: U.UVMSParams
    vehicle_region: IntersectionPotential
    ee_region: IntersectionPotential
    gains: UVMSGains = field(default_factory=UVMSGains)
    subtask: SubTask = field(default_factory=SubTask)
    law: str = "adaptive"
    regressor: str = "blockdiag"
    phi0_scale: float = 1.0
    sigma_r: float = 0.01
    rho: float = 30.0
    phi_lower: Any = 0.0
    robust_block: str = "vehicle"
    robust_sign: float = -1.0
    robust_delta: float = 1e-3
    tau_max: Any = None
    current: Any = None

    name = "uvms-subregion"

    def __post_init__(self) -> None:
        Controller.__init__(self)
        o = type(self).__name__
        if not isinstance(self.params, U.UVMSParams):
            raise ValueError(f"{o}.params: expected UVMSParams")
        for name in ("vehicle_region", "ee_region"):
            if not isinstance(getattr(self, name), IntersectionPotential):
                raise ValueError(f"{o}.{name}: expected an IntersectionPotential")
        if self.law not in _LAWS:
            raise ValueError(f"{o}.law: expected one of {_LAWS}, got {self.law!r}")
        if self.regressor not in _REGRESSORS:
            raise ValueError(f"{o}.regressor: expected one of {_REGRESSORS}, got {self.regressor!r}")
        if self.robust_block not in ("vehicle", "all"):
            raise ValueError(f"{o}.robust_block: expected 'vehicle' or 'all', got {self.robust_block!r}")
        if self.robust_sign not in (-1.0, 1.0, -1, 1):
            raise ValueError(f"{o}.robust_sign: expected -1 or +1, got {self.robust_sign!r}")
        if not (np.isfinite(self.sigma_r) and self.sigma_r > 0):
            raise ValueError(f"{o}.sigma_r: must be positive")
        if isinstance(self.phi_lower, str) and self.phi_lower != "nominal":
            raise ValueError(f"{o}.phi_lower: expected a number, a vector or 'nominal', got {self.phi_lower!r}")
        if self.current is not None and not callable(self.current):
            raise ValueError(f"{o}.current: expected None or a callable current(t) -> (v_c, v_c_dot)")
        if not (np.isfinite(self.rho) and self.rho >= 0):
            raise ValueError(f"{o}.rho: must be non-negative")
        if len(self.gains.kr) != self.params.n_dof:
            raise ValueError(f"{o}.gains.kr: expected {self.params.n_dof} entries, got {len(self.gains.kr)}")
        self._k_body = 20
        self._n_theta = U.theta_size(self.params, "paper")
        self._kp = np.asarray(self.gains.kp)
        self._kr = np.asarray(self.gains.kr)
        self._gamma = np.asarray(self.gains.gamma_inv)

    @classmethod
    def from_scenario(cls, scenario: Any, **overrides: Any) -> UVMSSubRegionController:
        """The controller of a UVMS scenario (:class:`shoal.envs.uvms_scenarios.UVMSScenario`): its nominal
        model, sub-regions, gains, sub-task, law, regressor and ``controller_options``; ``overrides``
        replace any constructor argument (``current="measured"`` gives it the scenario's current)."""
        kwargs: dict[str, Any] = {
            "params": scenario.params,
            "vehicle_region": scenario.vehicle_region,
            "ee_region": scenario.ee_region,
            "gains": scenario.gains,
            "subtask": scenario.subtask,
            "law": scenario.law,
            "regressor": scenario.regressor,
            **scenario.controller_options,
            **overrides,
        }
        if isinstance(kwargs.get("current"), str):
            if kwargs["current"] != "measured":
                raise ValueError(f"{cls.__name__}.current: expected None, a callable or 'measured'")
            kwargs["current"] = scenario.current
        return cls(**kwargs)

    # ------------------------------------------------------------------ interface
    def reset(
        self, batch_shape: tuple[int, ...], rng: np.random.Generator | None = None, nominal: list | None = None
    ) -> None:
        """Start an episode for states ``batch_shape + (13 + 2 n,)``; ``nominal`` optionally
        gives one nominal :class:`UVMSParams` per environment (first batch axis)."""
        super().reset(batch_shape, rng, nominal)
        if nominal is None:
            phi = np.broadcast_to(U.theta_from_params(self.params, "paper"), (*self._batch_shape, self._n_theta))
        else:
            rows = np.stack([U.theta_from_params(p, "paper") for p in nominal])
            phi = np.broadcast_to(
                rows.reshape(len(nominal), *([1] * (len(batch_shape) - 1)), -1), (*self._batch_shape, self._n_theta)
            )
        self.phi_hat = self.phi0_scale * np.array(phi, dtype=float)
        self._t_last: float | None = None

    def lyapunov(self, plant: U.UVMSParams, state: Any, reference: UVMSReference) -> dict[str, Array]:
        """The terms of ``V`` [B 33]-[B 42], [B 58] (:func:`~.uvms_laws.lyapunov_terms`) and their sum
        ``"V"`` per environment, at the controller's current estimate, with the true ``plant`` (for
        evaluation only: ``M(q)`` and ``Phi`` of the plant)."""
        s = self.reference_velocity(state, reference)
        view = state if isinstance(state, UVMSState) else UVMSState.of(self.params, state)
        mass = U.mass_matrix(plant, view.q)
        tilde = gamma = None
        if self.law == "adaptive":
            tilde, gamma = self.phi_hat - U.theta_from_params(plant, "paper"), self._gamma
        elif self.robust_block == "vehicle":  # the arm's parameters still follow [B 31]
            rest = slice(self._k_body, self._n_theta)
            gam = self._gamma if self._gamma.size == 1 else self._gamma[rest]
            tilde, gamma = self.phi_hat[..., rest] - U.theta_from_params(plant, "paper")[rest], gam
        terms = lyapunov_terms(mass, s["r"], s["P_v"], s["P_m"], s["e0"], self._kp, tilde, gamma)
        terms["V"] = sum(terms.values())
        return terms

    def get_state(self) -> dict[str, Any]:
        return {"phi_hat": self.phi_hat.copy(), "t_last": self._t_last}

    def set_state(self, saved: dict[str, Any]) -> None:
        """Restore what :meth:`get_state` returned (e.g. to evaluate the law without advancing it)."""
        self.phi_hat = np.array(saved["phi_hat"], dtype=float)
        self._t_last = saved["t_last"]

    def __call__(self, state: Any, reference: UVMSReference, t: Any) -> Array:
        """``tau (..., 6 + n)`` for a :class:`UVMSState` (or its array) measured at time ``t`` (s): a
        float, or one time per environment ``(B,)`` for a batch whose episodes started at different times."""
        t = np.asarray(t, dtype=float)
        if t.ndim and t.shape != self._batch_shape[:1]:
            raise ValueError(f"t: expected a float or shape {self._batch_shape[:1]}, got {t.shape}")
        view = state if isinstance(state, UVMSState) else UVMSState.of(self.params, state)
        return super().__call__(view, reference, t)

    # ------------------------------------------------------------------ the law
    def reference_velocity(self, state: Any, ref: UVMSReference) -> dict[str, Array]:
        """Errors, ``zeta_r``, ``zeta_r_dot`` and ``r`` (all batch-last); no side effects."""
        prm, g = self.params, self.gains
        s = state if isinstance(state, UVMSState) else UVMSState.of(prm, state)
        n = prm.n_links
        p, e, q, qd = s.position, s.quaternion, s.q, s.q_dot
        v, w = s.linear_velocity, s.angular_velocity
        rot = quat_to_rot(e)
        rt = np.swapaxes(rot, -1, -2)
        # vehicle sub-region error [B 16], [B 45]
        pot_v, e_pv, hess_v = self.vehicle_region.potential(np.asarray(ref.p_v) - p)
        # attitude error [B 23]-[B 24]
        et = attitude_error(e, ref.e_v)
        e0, e1 = et[..., 0], et[..., 1:]
        rtil = quat_to_rot(et)
        w_db = mv(rtil, np.asarray(ref.w_v, dtype=float))
        # end-effector sub-region error [B 17], [B 46] (vehicle frame, x-z)
        jac = U.arm_jacobian(prm, q)
        pot_m, e_pm3, hess_m3 = self.ee_region.potential(np.asarray(ref.p_m) - U.end_effector_position(prm, q))
        e_pm = e_pm3[..., _XZ]
        hess_m = hess_m3[..., _XZ, :][..., :, _XZ]
        # J^+ [B 12] and the null-space projector [B 11]
        jt = np.swapaxes(jac, -1, -2)
        a_inv = np.linalg.inv(jac @ jt)
        jp = jt @ a_inv
        nsp = np.eye(n) - jp @ jac
        if self.subtask.active:  # z = k grad H [B 13]
            grad, hess_qd = self.subtask.gradient_and_hessian_times(prm, q, qd)
            z, z_dot = g.k_sub * grad, g.k_sub * hess_qd
        else:
            z = z_dot = np.zeros_like(q)
        # reference velocities [B 21]-[B 26]
        pmd_dot = np.asarray(ref.p_m_dot)[..., _XZ]
        nu_r1 = vehicle_reference_velocity(rt, np.asarray(ref.p_v_dot), e_pv, g.lambda_v1)
        nu_r2 = attitude_reference_velocity(w_db, e1, g.lambda_v2)
        qd_r = joint_reference_velocity(jp, nsp, pmd_dot, e_pm, g.lambda_m1, z)
        zeta_r = np.concatenate((nu_r1, nu_r2, qd_r), axis=-1)
        r = zeta_r - s.zeta  # [B 27]
        # derivatives of zeta_r (analytic): the same functions at the rates of their arguments
        e_pv_dot = mv(hess_v, np.asarray(ref.p_v_dot) - mv(rot, v))
        nu_r1_dot = vehicle_reference_velocity(rt, np.asarray(ref.p_v_ddot), e_pv_dot, g.lambda_v1) - cross(w, nu_r1)
        w_til = w_db - w
        e1_dot = 0.5 * (e0[..., None] * w_til - cross(e1, w_til))
        w_db_dot = mv(rtil, np.asarray(ref.w_v_dot, dtype=float)) - cross(w, w_db)
        nu_r2_dot = attitude_reference_velocity(w_db_dot, e1_dot, g.lambda_v2)
        jd = U.arm_jacobian_dot(prm, q, qd)
        e_pm_dot = mv(hess_m, pmd_dot - mv(jac, qd))
        sm = pmd_dot + g.lambda_m1 * e_pm
        jdt = np.swapaxes(jd, -1, -2)
        jp_dot = jdt @ a_inv - jp @ (jd @ jt + jac @ jdt) @ a_inv
        nsp_dot = -(jp_dot @ jac + jp @ jd)
        qd_r_dot = (
            mv(jp_dot, sm)
            + joint_reference_velocity(jp, nsp, np.asarray(ref.p_m_ddot)[..., _XZ], e_pm_dot, g.lambda_m1, z_dot)
            + null_space_term(nsp_dot, z)
        )
        zeta_r_dot = np.concatenate((nu_r1_dot, nu_r2_dot, qd_r_dot), axis=-1)
        return {
            "e_pv": e_pv, "e0": e0, "e1": e1, "e_pm": e_pm, "P_v": pot_v, "P_m": pot_m, "jacobian": jac, "pinv": jp,
            "null": nsp, "z": z, "zeta_r": zeta_r, "zeta_r_dot": zeta_r_dot, "r": r, "rot": rot,
            "manipulability": np.linalg.det(jac @ jt), "e_sub": mv(nsp, r[..., 6:]),  # e_sub [B 28]
        }  # fmt: skip

    def _regressor(self, state: Any, zeta_r: Array, zeta_r_dot: Array, t: Any = 0.0) -> Array:
        cur = None if self.current is None else self.current(_column(t))
        state = state if isinstance(state, UVMSState) else UVMSState.of(self.params, state)
        if self.regressor == "coupled":
            return U.regressor(self.params, state.array, zeta_r, zeta_r_dot, "paper", current=cur)
        return U.regressor_blockdiag(self.params, state.array, zeta_r, zeta_r_dot, "paper", current=cur)

    def _phi_lower(self, cols: slice) -> Array:
        if isinstance(self.phi_lower, str):
            return U.theta_from_params(self.params, "paper")[cols]
        return np.asarray(self.phi_lower, dtype=float)

    def compute(self, state: UVMSState, ref: UVMSReference, t: Any) -> Array:
        s = self.reference_velocity(state, ref)
        r, kp = s["r"], self._kp
        force = mv(np.swapaxes(s["rot"], -1, -2), kp[:3] * s["e_pv"])
        joint = mv(np.swapaxes(s["jacobian"], -1, -2), kp[6:8] * s["e_pm"])
        tau_p = np.concatenate((force, kp[3:6] * s["e1"], joint), axis=-1)  # K0 Kp e  [B 30]
        y = self._regressor(state, s["zeta_r"], s["zeta_r_dot"], t)
        t = np.asarray(t, dtype=float)
        # a restarted environment's last time is NaN: no update for it this period
        dt = np.zeros_like(t) if self._t_last is None else np.nan_to_num(np.maximum(t - self._t_last, 0.0), nan=0.0)
        self._t_last = t.copy()
        dt, tc = _column(dt), _column(t)
        if self.law == "adaptive":
            tau_ff = mv(y, self.phi_hat)  # the estimate used now is Phi_hat(t)
            self.phi_hat = adaptive_update(self.phi_hat, y, r, self._gamma, dt)
            v_r = np.zeros_like(r)
        else:
            kb = self._k_body
            cols = slice(0, kb) if self.robust_block == "vehicle" else slice(0, self._n_theta)
            yb = y[..., cols]
            ytr = regressor_transpose_times(yb, r)
            phi_rob = robust_parameter_estimate(ytr, tc, self.sigma_r, self._phi_lower(cols), self.robust_sign)
            phi = np.array(self.phi_hat)
            phi[..., cols] = phi_rob
            tau_ff = mv(y, phi)
            eps = robust_epsilon(ytr, tc, self.sigma_r, self.rho, self.robust_delta)
            v_r = mv(yb, eps)  # v_R = Y eps [B 52]
            if self.robust_block == "vehicle":  # arm parameters: [B 31]
                rest = slice(kb, self._n_theta)
                gam = self._gamma if self._gamma.size == 1 else self._gamma[rest]
                self.phi_hat[..., rest] = adaptive_update(self.phi_hat[..., rest], y[..., rest], r, gam, dt)
            self.phi_hat[..., cols] = phi_rob
        tau = control_torque(tau_p, self._kr, r, tau_ff, v_r)
        if self.tau_max is not None:
            tmax = np.asarray(self.tau_max, dtype=float)
            tau = np.clip(tau, -tmax, tmax)
        self.diagnostics = {
            **{k: s[k] for k in ("e_pv", "e_pm", "e0", "e1", "r", "e_sub", "manipulability", "P_v", "P_m", "z")},
            "tau": tau,
            "tau_feedback": tau_p + self._kr * r,
            "tau_robust": v_r,
        }
        return tau
