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

from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np
from numpy.typing import NDArray

from shoal.envs.physics import uvms as U
from shoal.envs.physics.kernel_arrays import kernel_array
from shoal.envs.physics.uvms_state import UVMSState
from shoal.envs.physics.validation import finite_array, holds_bool, real_array, real_number, reject_unknown
from shoal.envs.tasks.potentials import IntersectionPotential
from shoal.envs.tasks.uvms_task import (
    PAPER_GAINS_ROBUST,
    PAPER_GAINS_SIM,
    UVMS_LAWS,
    UVMS_REGRESSORS,
    SubTask,
    UVMSGains,
    UVMSReference,
)

from .base import Controller
from .uvms_kernels import LawSpec
from .uvms_laws import lyapunov_terms
from .uvms_loop_kernels import control_batch, reference_velocity_batch
from .uvms_spec import law_spec, pack_reference

Array = NDArray[np.float64]

__all__ = [
    "PAPER_GAINS_ROBUST",
    "PAPER_GAINS_SIM",
    "SubTask",
    "UVMSGains",
    "UVMSReference",
    "UVMSSubRegionController",
]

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
        for name, kind in (("gains", UVMSGains), ("subtask", SubTask)):
            if not isinstance(getattr(self, name), kind):
                raise ValueError(f"{o}.{name}: expected a {kind.__name__}, got {getattr(self, name)!r}")
        if self.law not in UVMS_LAWS:
            raise ValueError(f"{o}.law: expected one of {UVMS_LAWS}, got {self.law!r}")
        if self.regressor not in UVMS_REGRESSORS:
            raise ValueError(f"{o}.regressor: expected one of {UVMS_REGRESSORS}, got {self.regressor!r}")
        if self.robust_block not in ("vehicle", "all"):
            raise ValueError(f"{o}.robust_block: expected 'vehicle' or 'all', got {self.robust_block!r}")
        if isinstance(self.robust_sign, bool | np.bool_) or self.robust_sign not in (-1.0, 1.0, -1, 1):
            raise ValueError(f"{o}.robust_sign: expected -1 or +1, got {self.robust_sign!r}")
        for name in ("sigma_r", "rho", "robust_delta", "phi0_scale"):  # real numbers, not strings or booleans
            real_number(o, name, getattr(self, name))
        if not (np.isfinite(self.sigma_r) and self.sigma_r > 0):
            raise ValueError(f"{o}.sigma_r: must be positive")
        if isinstance(self.phi_lower, str) and self.phi_lower != "nominal":
            raise ValueError(f"{o}.phi_lower: expected a number, a vector or 'nominal', got {self.phi_lower!r}")
        if self.current is not None and not callable(self.current):
            raise ValueError(f"{o}.current: expected None or a callable current(t) -> (v_c, v_c_dot)")
        if not (np.isfinite(self.rho) and self.rho >= 0):
            raise ValueError(f"{o}.rho: must be non-negative")
        # the robust direction ([B 56], note ii of .uvms_laws) divides by |Y^T r| + delta;
        # Phi_hat(0) = phi0_scale * nominal
        if not (np.isfinite(self.robust_delta) and self.robust_delta > 0):
            raise ValueError(f"{o}.robust_delta: must be finite and > 0, got {self.robust_delta!r}")
        if not (np.isfinite(self.phi0_scale) and self.phi0_scale >= 0):
            raise ValueError(f"{o}.phi0_scale: must be finite and >= 0, got {self.phi0_scale!r}")
        if len(self.gains.kr) != self.params.n_dof:
            raise ValueError(f"{o}.gains.kr: expected {self.params.n_dof} entries, got {len(self.gains.kr)}")
        if self.tau_max is not None:  # a bound per axis, or one for all (N, N m; inf: none on that axis)
            t = real_array(self.tau_max, f"{o}.tau_max")
            if np.asarray(self.tau_max).dtype.kind == "b" or holds_bool(self.tau_max):
                raise ValueError(f"{o}.tau_max: expected numbers (N, N m), got {self.tau_max!r}")
            if t.ndim > 1 or t.size not in (1, self.params.n_dof):
                raise ValueError(f"{o}.tau_max: expected one bound or {self.params.n_dof}, got shape {t.shape}")
            if not np.all(t > 0):  # also NaN
                raise ValueError(f"{o}.tau_max: every bound must be > 0 (inf: none), got {self.tau_max!r}")
        self._k_body = 20
        self._n_theta = U.theta_size(self.params, "paper")
        if not isinstance(self.phi_lower, str):  # finite, one value or one per robust parameter (NaN diverged)
            lower = finite_array(o, "phi_lower", self.phi_lower, (None,) if np.ndim(self.phi_lower) else ())
            size = self._k_body if self.robust_block == "vehicle" else self._n_theta
            if lower.ndim and lower.size != size:
                raise ValueError(f"{o}.phi_lower: expected one number or {size}, got {lower.size}")
        self._kp = np.asarray(self.gains.kp)
        self._kr = np.asarray(self.gains.kr)
        self._gamma = np.asarray(self.gains.gamma_inv)
        self._spec: LawSpec | None = None
        self._spec = law_spec(self)  # validates the regions for the compiled law now

    @classmethod
    def from_scenario(cls, scenario: Any, **overrides: Any) -> UVMSSubRegionController:
        """The controller of a UVMS scenario (:class:`shoal.envs.tasks.uvms_scenarios.UVMSScenario`): its nominal
        model, sub-regions, gains, sub-task, law, regressor and ``controller_options``; ``overrides``
        replace any constructor argument (``current="measured"`` gives it the scenario's current), and
        the scenario's ``controller_overrides`` (what its user set) replace those in turn."""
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
            **scenario.controller_overrides,
        }
        reject_unknown(f"{cls.__name__}.from_scenario()", kwargs, [f.name for f in fields(cls)])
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
        self._t_last: Array = np.full(self._batch_shape, np.nan)  # NaN: no update yet

    def lyapunov(
        self, plant: U.UVMSParams, state: Any, reference: UVMSReference, phi_hat: Array | None = None
    ) -> dict[str, Array]:
        """The terms of ``V`` [B 33]-[B 42], [B 58] (:func:`~.uvms_laws.lyapunov_terms`) and their sum
        ``"V"`` per environment, at the controller's current estimate (or at ``phi_hat``, one per state:
        a recorded history), with the true ``plant`` (for evaluation only: ``M(q)`` and ``Phi`` of the plant)."""
        phi = self.phi_hat if phi_hat is None else np.asarray(phi_hat, dtype=float)
        s = self.reference_velocity(state, reference)
        view = state if isinstance(state, UVMSState) else UVMSState.of(self.params, state)
        mass = U.mass_matrix(plant, view.q)
        tilde = gamma = None
        if self.law == "adaptive":
            tilde, gamma = phi - U.theta_from_params(plant, "paper"), self._gamma
        elif self.robust_block == "vehicle":  # the arm's parameters still follow [B 31]
            rest = slice(self._k_body, self._n_theta)
            gam = self._gamma if self._gamma.size == 1 else self._gamma[rest]
            tilde, gamma = phi[..., rest] - U.theta_from_params(plant, "paper")[rest], gam
        terms = lyapunov_terms(mass, s["r"], s["P_v"], s["P_m"], s["e0"], self._kp, tilde, gamma)
        terms["V"] = sum(terms.values())
        return terms

    def get_state(self) -> dict[str, Any]:
        return {"phi_hat": self.phi_hat.copy(), "t_last": self._t_last.copy()}

    def set_state(self, saved: dict[str, Any]) -> None:
        """Restore what :meth:`get_state` returned (e.g. to evaluate the law without advancing it)."""
        self.phi_hat = np.array(saved["phi_hat"], dtype=float)
        self._t_last = np.array(saved["t_last"], dtype=float)

    def __call__(self, state: Any, reference: UVMSReference, t: Any) -> Array:
        """``tau (..., 6 + n)`` for a :class:`UVMSState` (or its array) measured at time ``t`` (s): a
        float, or one time per environment ``(B,)`` for a batch whose episodes started at different times.
        Where the law is not defined (a singular arm: non-finite output) a ``ValueError``, the estimates kept."""
        if self._batch_shape is None:
            raise RuntimeError(f"{type(self).__name__}: call reset(batch_shape) first")
        t = np.asarray(t, dtype=float)
        if t.ndim and t.shape != self._batch_shape[:1]:
            raise ValueError(f"t: expected a float or shape {self._batch_shape[:1]}, got {t.shape}")
        view = state if isinstance(state, UVMSState) else UVMSState.of(self.params, state)
        saved = self.get_state()
        tau = super().__call__(view, reference, t)
        if not np.all(np.isfinite(tau)):  # the state and reference were finite (checked)
            self.set_state(saved)  # the estimates stay those before the call, not NaN
            raise ValueError(f"{type(self).__name__}: the law is not defined at this state (non-finite force): [B 12] "
                             f"needs the arm Jacobian of full row rank, and q = {np.asarray(view.q).tolist()} may be a "
                             "singular arm configuration (e.g. a straight arm)")  # fmt: skip
        return tau

    @property
    def phi_size(self) -> int:
        """Length of ``Phi_hat`` (the paper's parameter structure, 20 per body)."""
        return self._n_theta

    # ------------------------------------------------------------------ the law (compiled)
    @property
    def spec(self) -> LawSpec:
        """The compiled law's description of this controller (:func:`.uvms_spec.law_spec`)."""
        if self._spec is None:
            self._spec = law_spec(self)
        return self._spec

    def _batch(self, state: Any) -> tuple[Array, tuple[int, ...]]:
        s = state if isinstance(state, UVMSState) else UVMSState.of(self.params, state)
        x = np.asarray(s.array, dtype=float)
        batch = x.shape[:-1]
        return kernel_array(x).reshape(-1, x.shape[-1]), batch

    def _outputs(self, flat: int) -> tuple[Array, ...]:
        n, nd = self.params.n_links, self.params.n_dof
        shapes = ((3,), (3,), (2,), (4,), (2, n), (n, 2), (n, n), (n,), (nd,), (nd,), (nd,), (3, 3), (n,))
        return tuple(np.zeros((flat, *shape)) for shape in shapes)

    @staticmethod
    def _named(outs: tuple[Array, ...], batch: tuple[int, ...]) -> dict[str, Array]:
        e_pv, e1, e_pm, scal, jac, jp, nsp, z, zr, zrd, r, rot, e_sub = (o.reshape(*batch, *o.shape[1:]) for o in outs)
        return {
            "e_pv": e_pv, "e0": scal[..., 0], "e1": e1, "e_pm": e_pm, "P_v": scal[..., 1], "P_m": scal[..., 2],
            "jacobian": jac, "pinv": jp, "null": nsp, "z": z, "zeta_r": zr, "zeta_r_dot": zrd, "r": r,
            "rot": rot, "manipulability": scal[..., 3], "e_sub": e_sub,
        }  # fmt: skip

    def reference_velocity(self, state: Any, ref: UVMSReference) -> dict[str, Array]:
        """Errors, ``zeta_r``, ``zeta_r_dot`` and ``r`` [B 16]-[B 28] (batch-first); no side effects
        (:func:`.uvms_kernels.env_reference_velocity`)."""
        xs, batch = self._batch(state)
        outs = self._outputs(xs.shape[0])
        reference_velocity_batch(xs, pack_reference(ref, batch), self.spec, outs)
        return self._named(outs, batch)

    def _times(self, t: Any, batch: tuple[int, ...]) -> Array:
        t = np.asarray(t, dtype=float)
        if t.ndim:
            t = t.reshape(t.shape + (1,) * (len(batch) - t.ndim))
        return kernel_array(t, batch).reshape(-1)

    def measured_current(self, t: Array) -> tuple[Array, Array]:
        """The measured current ``(v_c, v_c_dot)`` ``(B, 3)`` at times ``t (B,)`` (zeros without one)."""
        if self.current is None:
            z = np.zeros((t.shape[0], 3))
            return z, z
        vc, vcd = self.current(t[:, None])
        return kernel_array(vc, (t.shape[0], 3)), kernel_array(vcd, (t.shape[0], 3))

    def compute(self, state: UVMSState, ref: UVMSReference, t: Any) -> Array:
        """``tau`` of [B 30]-[B 31] or [B 51]-[B 56] (:func:`.uvms_kernels.env_control`); advances
        ``Phi_hat`` by the time since the last call (0 for the first, and for an environment restarted
        by :meth:`shoal.envs.uvms_world.UVMSWorld.reset_envs`)."""
        xs, batch = self._batch(state)
        flat, nd = xs.shape[0], self.params.n_dof
        ts = self._times(t, batch)
        last = self._times(self._t_last, batch)
        dts = np.where(np.isnan(last), 0.0, np.maximum(ts - last, 0.0))
        self._t_last = ts.reshape(batch).copy()
        phi = kernel_array(self.phi_hat).reshape(flat, self._n_theta)
        vc, vcd = self.measured_current(ts)
        outs = self._outputs(flat)
        tau, fb, rob = np.zeros((flat, nd)), np.zeros((flat, nd)), np.zeros((flat, nd))
        control_batch(xs, pack_reference(ref, batch), ts, dts, phi, vc, vcd, self.spec, outs, tau, fb, rob)
        self.phi_hat = phi.reshape(*batch, self._n_theta)
        self.set_diagnostics(self._named(outs, batch), tau.reshape(*batch, nd), fb.reshape(*batch, nd),
                             rob.reshape(*batch, nd))  # fmt: skip
        return tau.reshape(*batch, nd)

    def set_diagnostics(self, named: dict[str, Array], tau: Array, feedback: Array, robust: Array) -> None:
        """What evaluation reads after a control period (also set by the compiled closed loop)."""
        keys = ("e_pv", "e_pm", "e0", "e1", "r", "e_sub", "manipulability", "P_v", "P_m", "z")
        self.diagnostics = {**{k: named[k] for k in keys}, "tau": tau, "tau_feedback": feedback, "tau_robust": robust}
