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

Adaptive-robust law [B 49]-[B 56], implemented as printed::

    tau = K0 Kp e + K_r r + Y Phi_hat + v_R,    v_R = Y eps(t),
    Phi_hat = -(2 / sigma_r) e^{-sigma_r t} Y^T r + Phi_lower                 [B 54]
    eps(t) = rho e^{-(sigma_r / 2) t}                                         [B 56]

Notes on the printed form: (i) its gains **decay with time**: ``Phi_hat -> Phi_lower`` and
``eps -> 0`` as ``e^{-sigma_r t}`` (with ``sigma_r = 0.01`` the time constants are 100 s and
200 s), so after a few hundred seconds only ``K0 Kp e + K_r r + Y Phi_lower`` remains;
(ii) ``eps`` is printed as a scalar while ``Y eps`` needs a parameter-sized vector: here
``eps = rho e^{-sigma_r t / 2} Y^T r / (|Y^T r| + delta)`` (``delta = robust_delta``), the
direction for which ``-r^T v_R <= 0`` in the closed loop [B 55]; (iii) with ``r = zeta_r - zeta``
the printed minus sign of [B 54] makes ``Y Phi_hat`` contribute ``-(2/sigma_r) e^{-sigma_r t} Y Y^T r``,
i.e. ``+r^T (2/sigma_r) e^{-sigma_r t} Y Y^T r >= 0`` in ``V_dot`` (destabilising);
``robust_sign=+1`` flips it. As in [B section 7] the robust part applies to the vehicle
parameters only (``robust_block="vehicle"``); the arm's parameters follow [B 31].
(iv) ``Y`` is evaluated at the reference velocities (``zeta_r``, ``zeta_r_dot``): for a
vehicle whose sub-region moves slowly they are about zero, so ``Y^T r``, ``Phi_hat`` and
``v_R`` act through the restoring columns only (heave, roll, pitch) and never in surge;
inside the intersection ``e_pv = 0``, so at rest no surge force is produced at all and a
steady current cannot be balanced there (measured in the README: the vehicle leaves the
sphere intersection under the current of [B 98] and does not return).
``current=`` (a measured current, the dynamic compensation of [B 96]) puts the current
into the regressor's hydrodynamic terms (vehicle block only with the block-diagonal
regressor); with ``phi_lower="nominal"`` and the coupled regressor this is the
``uvms-robust-current-ff`` variant of :mod:`shoal.baselines.uvms_eval`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from shoal.envs.physics import uvms as U
from shoal.envs.physics.rotations import cross, quat_conjugate, quat_multiply, quat_to_rot
from shoal.envs.tasks.potentials import IntersectionPotential

Array = NDArray[np.float64]

__all__ = [
    "PAPER_GAINS_ROBUST",
    "PAPER_GAINS_SIM",
    "SubTask",
    "UVMSGains",
    "UVMSReference",
    "UVMSSubRegionController",
    "attitude_error",
]

_XZ = [0, 2]


class UVMSReference(NamedTuple):
    """Desired signals at time ``t`` (batch ``(...)``).

    ``p_v, p_v_dot, p_v_ddot (..., 3)``: vehicle sub-region reference point (NED, m);
    ``e_v (..., 4)``: desired vehicle attitude quaternion; ``w_v, w_v_dot (..., 3)``: desired
    angular velocity and acceleration (desired body frame, rad/s); ``p_m, p_m_dot, p_m_ddot
    (..., 3)``: end-effector sub-region reference point in the vehicle frame (m; only x, z used).
    """

    p_v: Array
    p_v_dot: Array
    p_v_ddot: Array
    e_v: Array
    w_v: Array
    w_v_dot: Array
    p_m: Array
    p_m_dot: Array
    p_m_ddot: Array


def _vec(owner: str, name: str, x: Any, size: int | None = None, positive: bool = False) -> Array:
    a = np.atleast_1d(np.asarray(x, dtype=float)).copy()
    if size is not None and a.shape != (size,):
        raise ValueError(f"{owner}.{name}: expected {size} values, got {x!r}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{owner}.{name}: must be finite, got {x!r}")
    if positive and np.any(a <= 0):
        raise ValueError(f"{owner}.{name}: must be positive, got {x!r}")
    if not positive and np.any(a < 0):
        raise ValueError(f"{owner}.{name}: must be non-negative, got {x!r}")
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class UVMSGains:
    """Gains of [B 30] (``Kp``, ``Kr``, the paper's), plus the unprinted ones [choice].

    Attributes:
        kp: ``Kp`` diagonal, 9 entries ``[k_v1 (3), k_v2 (3), k_m1 (3)]`` (see module docstring).
        kr: ``K_r`` diagonal, ``6 + n`` entries.
        lambda_v1: ``lambda_v1`` of [B 21] (1/s) [choice 1.0].
        lambda_v2: ``lambda_v2`` of [B 25] (1/s) [choice 1.0].
        lambda_m1: ``lambda_m1`` of [B 22] (1/s) [choice 1.0].
        k_sub: ``k`` of ``z = k grad H`` [B 13] [choice 1.0].
        gamma_inv: ``Gamma^-1`` of [B 31], scalar or per-parameter [choice 0.0: no adaptation].
    """

    kp: tuple[float, ...] = (208.0, 208.0, 208.0, 33.0, 99.0, 99.0, 42.5, 42.5, 42.5)
    kr: tuple[float, ...] = (100.0, 100.0, 100.0, 30.0, 90.0, 90.0, 85.0, 85.0, 85.0)
    lambda_v1: float = 1.0
    lambda_v2: float = 1.0
    lambda_m1: float = 1.0
    k_sub: float = 1.0
    gamma_inv: Any = 0.0

    def __post_init__(self) -> None:
        o = "UVMSGains"
        object.__setattr__(self, "kp", tuple(_vec(o, "kp", self.kp, 9, positive=True)))
        object.__setattr__(self, "kr", tuple(_vec(o, "kr", self.kr, None, positive=True)))
        for name in ("lambda_v1", "lambda_v2", "lambda_m1"):
            object.__setattr__(self, name, float(_vec(o, name, getattr(self, name), 1, positive=True)[0]))
        object.__setattr__(self, "k_sub", float(_vec(o, "k_sub", self.k_sub, 1)[0]))
        object.__setattr__(self, "gamma_inv", _vec(o, "gamma_inv", self.gamma_inv))


#: Gains of simulations 1 and 2 [B section 7].
PAPER_GAINS_SIM = UVMSGains()
#: Gains of the robust simulation [B section 7].
PAPER_GAINS_ROBUST = UVMSGains(
    kp=(200.0, 200.0, 200.0, 40.0, 90.0, 90.0, 55.0, 55.0, 55.0),
    kr=(2.0, 2.0, 2.0, 1.33, 1.0, 1.0, 0.64, 0.64, 0.64),
)


@dataclass(frozen=True)
class SubTask:
    """Null-space criterion ``H = a_man H_man - a_jl H_jl`` climbed by ``z = k grad H`` [B 13], [B 85].

    ``H_man`` is ``det(J J^T)`` [B 91] (``sqrt_manipulability=False``) or
    ``sqrt(det(J J^T))`` [B 86]; ``H_jl`` the joint-limit criterion [B 87], entered with a
    minus sign because it is to be minimised (``MATH.md`` section 6: the paper's
    ``0.5 det + 0.5 H_jl`` [B 99] read as "climb the first, descend the second").
    ``SubTask()`` (both weights 0) is the "no sub-task" case (``z = 0``).
    """

    manipulability_weight: float = 0.0
    joint_limit_weight: float = 0.0
    sqrt_manipulability: bool = False
    q_min: float | tuple[float, ...] = -2.10
    q_max: float | tuple[float, ...] = 2.10
    c: float | tuple[float, ...] = 1.0

    def __post_init__(self) -> None:
        for name in ("manipulability_weight", "joint_limit_weight"):
            v = float(getattr(self, name))
            if not np.isfinite(v) or v < 0:
                raise ValueError(f"SubTask.{name}: must be finite and >= 0, got {v}")
            object.__setattr__(self, name, v)
        if np.any(np.asarray(self.q_max, dtype=float) <= np.asarray(self.q_min, dtype=float)):
            raise ValueError("SubTask.q_max: must exceed q_min")
        if np.any(np.asarray(self.c, dtype=float) <= 0):
            raise ValueError("SubTask.c: weights must be positive")

    @property
    def active(self) -> bool:
        return self.manipulability_weight > 0 or self.joint_limit_weight > 0

    def value(self, params: U.UVMSParams, q: Array) -> Array:
        """``H(q)`` ``(...)`` (the signed combination that is climbed)."""
        h = np.zeros(q.shape[:-1])
        if self.manipulability_weight > 0:
            h = h + self.manipulability_weight * U.manipulability(params, q, self.sqrt_manipulability)
        if self.joint_limit_weight > 0:
            h = h - self.joint_limit_weight * U.joint_limit_criterion(q, self.q_min, self.q_max, self.c)
        return h

    def gradient(self, params: U.UVMSParams, q: Array) -> Array:
        """``grad H`` ``(..., n)``."""
        g = np.zeros(q.shape)
        if self.manipulability_weight > 0:
            g = g + self.manipulability_weight * U.manipulability_gradient(params, q, self.sqrt_manipulability)
        if self.joint_limit_weight > 0:
            g = g - self.joint_limit_weight * U.joint_limit_gradient(q, self.q_min, self.q_max, self.c)
        return g

    def gradient_and_hessian_times(self, params: U.UVMSParams, q: Array, q_dot: Array) -> tuple[Array, Array]:
        """``(grad H, (d^2 H / dq^2) q_dot)`` as :meth:`gradient` and :meth:`hessian_times`, with the
        manipulability gradient at ``q`` and ``q +- h q_dot`` in one batched call."""
        g = np.zeros(q.shape)
        out = np.zeros(q.shape)
        if self.manipulability_weight > 0:
            h = 1e-6
            qs = np.stack((q, q + h * q_dot, q - h * q_dot))
            g3 = U.manipulability_gradient(params, qs, self.sqrt_manipulability)
            g = g + self.manipulability_weight * g3[0]
            out = out + self.manipulability_weight * (g3[1] - g3[2]) / (2.0 * h)
        if self.joint_limit_weight > 0:
            g = g - self.joint_limit_weight * U.joint_limit_gradient(q, self.q_min, self.q_max, self.c)
            out = out - self.joint_limit_weight * U.joint_limit_hessian(q, self.q_min, self.q_max, self.c) * q_dot
        return g, out

    def hessian_times(self, params: U.UVMSParams, q: Array, q_dot: Array) -> Array:
        """``(d^2 H / dq^2) q_dot`` ``(..., n)`` (central difference for the manipulability part)."""
        out = np.zeros(q.shape)
        if self.manipulability_weight > 0:
            h = 1e-6
            g2 = U.manipulability_gradient(params, np.stack((q + h * q_dot, q - h * q_dot)), self.sqrt_manipulability)
            out = out + self.manipulability_weight * (g2[0] - g2[1]) / (2.0 * h)
        if self.joint_limit_weight > 0:
            out = out - self.joint_limit_weight * U.joint_limit_hessian(q, self.q_min, self.q_max, self.c) * q_dot
        return out


def attitude_error(e: ArrayLike, e_d: ArrayLike) -> Array:
    """``e~ = e^* (x) e_d`` ``(..., 4)`` with ``e~0 >= 0``: ``R(e~) = R^T R_d`` (see the module docstring)."""
    e = np.asarray(e, dtype=float)
    e_d = np.asarray(e_d, dtype=float)
    if e.shape == e_d.shape == (4,):  # hot path: Hamilton product of [w, -v] and [w_d, v_d] written out
        w, x, y, z = e
        wd, xd, yd, zd = e_d
        et = np.array(
            (
                w * wd + x * xd + y * yd + z * zd,
                w * xd - wd * x - (y * zd - z * yd),
                w * yd - wd * y - (z * xd - x * zd),
                w * zd - wd * z - (x * yd - y * xd),
            )
        )
    else:
        et = quat_multiply(quat_conjugate(e), e_d)
    return np.where(et[..., :1] < 0.0, -et, et)


_LAWS = ("adaptive", "robust")
_REGRESSORS = ("blockdiag", "coupled")


@dataclass
class UVMSSubRegionController:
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
        self.diagnostics: dict[str, Array] = {}
        self._batch_shape: tuple[int, ...] | None = None
        self._k_body = 20
        self._n_theta = U.theta_size(self.params, "paper")

    # ------------------------------------------------------------------ interface
    def reset(
        self, batch_shape: tuple[int, ...], rng: np.random.Generator | None = None, nominal: list | None = None
    ) -> None:
        """Start an episode for states ``batch_shape + (13 + 2 n,)``; ``nominal`` optionally
        gives one nominal :class:`UVMSParams` per environment (first batch axis)."""
        self._batch_shape = tuple(batch_shape)
        if nominal is None:
            phi = np.broadcast_to(U.theta_from_params(self.params, "paper"), (*self._batch_shape, self._n_theta))
        else:
            rows = np.stack([U.theta_from_params(p, "paper") for p in nominal])
            phi = np.broadcast_to(
                rows.reshape(len(nominal), *([1] * (len(batch_shape) - 1)), -1), (*self._batch_shape, self._n_theta)
            )
        self.phi_hat = self.phi0_scale * np.array(phi, dtype=float)
        self._t_last: float | None = None
        self.diagnostics = {}

    def get_state(self) -> dict[str, Any]:
        return {"phi_hat": self.phi_hat.copy()}

    def __call__(self, state: Array, reference: UVMSReference, t: float) -> Array:
        if self._batch_shape is None:
            raise RuntimeError(f"{type(self).__name__}: call reset(batch_shape) first")
        state = np.asarray(state, dtype=float)
        if state.shape[:-1] != self._batch_shape:
            raise ValueError(f"state batch shape {state.shape[:-1]} differs from reset shape {self._batch_shape}")
        if not np.all(np.isfinite(state)):
            raise ValueError(f"{type(self).__name__}: state contains non-finite values")
        return self.compute(state, reference, float(t))

    # ------------------------------------------------------------------ the law
    def reference_velocity(self, state: Array, ref: UVMSReference) -> dict[str, Array]:
        """Errors, ``zeta_r``, ``zeta_r_dot`` and ``r`` (all batch-last); no side effects."""
        prm, g, n = self.params, self.gains, self.params.n_links
        p, e = state[..., 0:3], state[..., 3:7]
        nu, q, qd = state[..., 7:13], state[..., 13 : 13 + n], state[..., 13 + n :]
        v, w = nu[..., :3], nu[..., 3:]
        rot = quat_to_rot(e)
        rt = np.swapaxes(rot, -1, -2)

        def mv(m: Array, x: Array) -> Array:
            return (m @ x[..., None])[..., 0]

        # vehicle sub-region [B 16], [B 45]
        dp = np.asarray(ref.p_v) - p
        pot_v, e_pv, hess_v = self.vehicle_region.potential(dp)
        # attitude [B 23]-[B 24]
        et = attitude_error(e, ref.e_v)
        e0, e1 = et[..., 0], et[..., 1:]
        rtil = quat_to_rot(et)
        w_db = mv(rtil, np.asarray(ref.w_v, dtype=float))
        # end-effector sub-region [B 17], [B 46] (vehicle frame, x-z)
        jac = U.arm_jacobian(prm, q)
        p_m = U.end_effector_position(prm, q)
        dpm = np.asarray(ref.p_m) - p_m
        pot_m, e_pm3, hess_m3 = self.ee_region.potential(dpm)
        e_pm = e_pm3[..., _XZ]
        hess_m = hess_m3[..., _XZ, :][..., :, _XZ]
        # reference velocities [B 21]-[B 26]
        sv = np.asarray(ref.p_v_dot) + g.lambda_v1 * e_pv
        nu_r1 = mv(rt, sv)
        nu_r2 = w_db + g.lambda_v2 * e1
        jt = np.swapaxes(jac, -1, -2)
        a_inv = np.linalg.inv(jac @ jt)
        jp = jt @ a_inv
        nsp = np.eye(n) - jp @ jac
        if self.subtask.active:
            grad, hess_qd = self.subtask.gradient_and_hessian_times(prm, q, qd)
            z = g.k_sub * grad
            z_dot = g.k_sub * hess_qd
        else:
            z = np.zeros_like(q)
            z_dot = np.zeros_like(q)
        pmd_dot = np.asarray(ref.p_m_dot)[..., _XZ]
        sm = pmd_dot + g.lambda_m1 * e_pm
        qd_r = mv(jp, sm) + mv(nsp, z)
        zeta_r = np.concatenate((nu_r1, nu_r2, qd_r), axis=-1)
        zeta = np.concatenate((nu, qd), axis=-1)
        r = zeta_r - zeta
        # derivatives of zeta_r (analytic)
        p_dot = mv(rot, v)
        e_pv_dot = mv(hess_v, np.asarray(ref.p_v_dot) - p_dot)
        sv_dot = np.asarray(ref.p_v_ddot) + g.lambda_v1 * e_pv_dot
        nu_r1_dot = mv(rt, sv_dot) - cross(w, nu_r1)
        w_til = w_db - w
        e1_dot = 0.5 * (e0[..., None] * w_til - cross(e1, w_til))
        w_db_dot = mv(rtil, np.asarray(ref.w_v_dot, dtype=float)) - cross(w, w_db)
        nu_r2_dot = w_db_dot + g.lambda_v2 * e1_dot
        jd = U.arm_jacobian_dot(prm, q, qd)
        e_pm_dot = mv(hess_m, pmd_dot - mv(jac, qd))
        sm_dot = np.asarray(ref.p_m_ddot)[..., _XZ] + g.lambda_m1 * e_pm_dot
        jdt = np.swapaxes(jd, -1, -2)
        jp_dot = jdt @ a_inv - jp @ (jd @ jt + jac @ jdt) @ a_inv
        nsp_dot = -(jp_dot @ jac + jp @ jd)
        qd_r_dot = mv(jp_dot, sm) + mv(jp, sm_dot) + mv(nsp_dot, z) + mv(nsp, z_dot)
        zeta_r_dot = np.concatenate((nu_r1_dot, nu_r2_dot, qd_r_dot), axis=-1)
        return {
            "e_pv": e_pv,
            "e0": e0,
            "e1": e1,
            "e_pm": e_pm,
            "P_v": pot_v,
            "P_m": pot_m,
            "jacobian": jac,
            "pinv": jp,
            "null": nsp,
            "z": z,
            "zeta_r": zeta_r,
            "zeta_r_dot": zeta_r_dot,
            "r": r,
            "rot": rot,
            "manipulability": np.linalg.det(jac @ jt),
            "e_sub": mv(nsp, r[..., 6:]),
        }

    def _regressor(self, state: Array, zeta_r: Array, zeta_r_dot: Array, t: float = 0.0) -> Array:
        cur = None if self.current is None else self.current(t)
        if self.regressor == "coupled":
            return U.regressor(self.params, state, zeta_r, zeta_r_dot, "paper", current=cur)
        return U.regressor_blockdiag(self.params, state, zeta_r, zeta_r_dot, "paper", current=cur)

    def _phi_lower(self, cols: slice) -> Array:
        if isinstance(self.phi_lower, str):
            return U.theta_from_params(self.params, "paper")[cols]
        return np.asarray(self.phi_lower, dtype=float)

    def compute(self, state: Array, ref: UVMSReference, t: float) -> Array:
        g = self.gains
        s = self.reference_velocity(state, ref)
        r = s["r"]
        kp = np.asarray(g.kp)
        force = (s["rot"].swapaxes(-1, -2) @ (kp[:3] * s["e_pv"])[..., None])[..., 0]
        moment = kp[3:6] * s["e1"]
        joint = (s["jacobian"].swapaxes(-1, -2) @ (kp[6:8] * s["e_pm"])[..., None])[..., 0]
        tau_p = np.concatenate((force, moment, joint), axis=-1)  # K0 Kp e  [B 30]
        y = self._regressor(state, s["zeta_r"], s["zeta_r_dot"], t)
        dt = 0.0 if self._t_last is None else max(t - self._t_last, 0.0)
        self._t_last = t
        gamma = np.asarray(g.gamma_inv)
        if self.law == "adaptive":
            # [B 31], explicit Euler over the control period (the estimate used now is Phi_hat(t))
            tau_ff = (y @ self.phi_hat[..., None])[..., 0]
            self.phi_hat = self.phi_hat + dt * gamma * (np.swapaxes(y, -1, -2) @ r[..., None])[..., 0]
            v_r = np.zeros_like(r)
        else:
            kb = self._k_body
            cols = slice(0, kb) if self.robust_block == "vehicle" else slice(0, self._n_theta)
            yb = y[..., cols]
            ytr = (np.swapaxes(yb, -1, -2) @ r[..., None])[..., 0]
            phi_rob = self.robust_sign * (2.0 / self.sigma_r) * np.exp(-self.sigma_r * t) * ytr + np.broadcast_to(
                self._phi_lower(cols), ytr.shape
            )  # [B 54]
            phi = np.array(self.phi_hat)
            phi[..., cols] = phi_rob
            tau_ff = (y @ phi[..., None])[..., 0]
            eps = (
                (self.rho * np.exp(-0.5 * self.sigma_r * t))
                * ytr
                / (np.linalg.norm(ytr, axis=-1, keepdims=True) + self.robust_delta)
            )  # [B 56]
            v_r = (yb @ eps[..., None])[..., 0]  # [B 52]
            if self.robust_block == "vehicle":  # arm parameters: [B 31]
                rest = slice(kb, self._n_theta)
                upd = (np.swapaxes(y[..., rest], -1, -2) @ r[..., None])[..., 0]
                gam = gamma if gamma.size == 1 else gamma[rest]
                self.phi_hat[..., rest] = self.phi_hat[..., rest] + dt * gam * upd
            self.phi_hat[..., cols] = phi_rob
        tau = tau_p + np.asarray(g.kr) * r + tau_ff + v_r
        if self.tau_max is not None:
            tmax = np.asarray(self.tau_max, dtype=float)
            tau = np.clip(tau, -tmax, tmax)
        self.diagnostics = {
            "e_pv": s["e_pv"],
            "e_pm": s["e_pm"],
            "e0": s["e0"],
            "e1": s["e1"],
            "r": r,
            "e_sub": s["e_sub"],
            "manipulability": s["manipulability"],
            "P_v": s["P_v"],
            "P_m": s["P_m"],
            "z": s["z"],
            "tau": tau,
            "tau_feedback": tau_p + np.asarray(g.kr) * r,
            "tau_robust": v_r,
        }
        return tau
