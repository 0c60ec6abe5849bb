"""UVMS scenarios of [B section 7] (``MATH.md`` section 6): ``uvms-sim1``, ``uvms-sim2``, ``uvms-robust``.

Common to all three (the printed values):

* start at rest, ``p_v(0) = [2.2, 0, -1.6]`` m, identity attitude (printed ``[0 0 0 1]``,
  scalar last; here ``[1, 0, 0, 0]``, scalar first), ``q(0) = [pi/2.75, -pi/1.75, pi/18]`` rad;
* smooth ramp ``s(t) = (2 pi t/t_f - sin(2 pi t/t_f)) / (2 pi)``, ``t_f = 50`` s;
* end-effector circle centre in the vehicle frame ``x = 0.69 + 0.01 s``, ``z = -0.05 + 0.18 s``
  [B 93], [B 103]; desired vehicle attitude constant (identity), ``omega_d = 0``.

Scenarios:

* ``uvms-sim1``: vehicle sphere fixed at ``[2.2, 0, -1.6]``, radius 0.05 m; end-effector
  circle radius 0.09 m [B 92]; option ``manipulability`` (default True): the sub-task
  ``H = det(J J^T)`` [B 91] on or off; gains ``Kp = diag(208, 208, 208, 33, 99, 99, 42.5, 42.5, 42.5)``,
  ``Kr = diag(100, 100, 100, 30, 90, 90, 85, 85, 85)``.
* ``uvms-sim2``: as sim1 with the sphere centre moving ``[2.2 - 0.22 s, 0, -1.6 + 0.01 s]`` [B 94].
* ``uvms-robust-disturbed`` (for residual RL, not in the paper): the ``uvms-robust`` task with
  a :class:`~.uvms_randomization.UVMSDisturbance` drawn per episode from the env's seed: current
  speed ``U[0.15, 0.45]`` m/s and heading within +/- 45 deg of north, plus the [B 98] sinusoid
  along it and a Gauss-Markov part; the controller's nominal model x ``U[0.8, 1.2]`` per
  parameter group; the vehicle's force limits; measurement noise on the RL observation.
  Its ``current`` field is the printed one (the scenario without draws); an episode's current
  replaces it (:func:`episode_scenario`).
* ``uvms-robust``: current ``[0.3 + 0.03 sin(0.5 t), 0, 0]`` m/s [B 98]; ``H = 0.5 det(J J^T) - 0.5 H_jl``
  (joint-limit term descended) with ``C = [0.25, 0.5, 0.25]``, ``q_max = -q_min = 2.10`` rad [B 99];
  vehicle: two co-centred spheres of radii 0.18 (inner, ``b = 0.8``) and 0.20 m (outer,
  ``b = 0.2``) centred at ``[2.2 + s, 0, -1.6 - s]`` [B 100]-[B 101]; end-effector: circles
  of radii 0.20 (``b = 0.8``) and 0.25 m (``b = 0.2``) [B 102]-[B 103]; adaptive-robust law
  with ``sigma_r = 0.01``, ``rho = 30``, ``Phi_lower = 0`` (vehicle parameters);
  ``Kp = diag(200, 200, 200, 40, 90, 90, 55, 55, 55)``, ``Kr = diag(2, 2, 2, 1.33, 1, 1, 0.64, 0.64, 0.64)``.
  As printed in [B 45]-[B 46] the weights are divided by ``k_v1`` (``k_m1``); option
  ``divide_by_gain=False`` uses ``b_j`` alone.

Choices [choice] (none printed):

* region functions are the normalized (distance-like) forms of :mod:`.regions`
  (``(|d|^2 - r^2)/(2 r)``, m; ``MATH.md`` section 7) instead of the raw ``|d|^2 - r^2`` of [B 90];
* ``lambda_v1 = lambda_v2 = lambda_m1 = 1`` 1/s; sub-task gain ``k_sub`` (:data:`K_SUB_SIM` = 10 on
  ``det(J J^T)`` in sim1/sim2: ``|grad det| ~ 0.014`` at ``q(0)``; :data:`K_SUB_ROBUST` = 1 in the
  robust scenario, whose joint-limit gradient is ~20 at ``q2(0) = -1.80`` rad);
* ``Phi_hat(0)`` = the nominal (true) parameters; the paper's regressor ``blockdiag(Y_v, Y_m)``
  leaves the vehicle-arm coupling unmodelled, so the vehicle does not know the arm's net weight
  (~21 N) and moment: ``Gamma^-1`` adapts the restoring parameters (``W - B``, ``z_g W - z_b B``)
  of every body with gain :data:`GAMMA_RESTORING` = 2000 and nothing else (:func:`restoring_gamma`).
  This is the "mismatch in the restoring torque compensation" of [B section 7].

Rates: physics (RK4) and control at ``control_dt = 0.0005`` s (2 kHz), the controller
re-evaluated at every substep, grouped in environment steps of ``env_dt = 0.05`` s (100
substeps; the recording / RL period). ``MATH.md`` section 7 reports 1 kHz for its prototype;
with this model's link inertias the printed ``Kr = 85`` on the joints puts the fastest mode of
``M(q)^-1 Kr`` at 2215 1/s at ``q(0)``, beyond the explicit hold limit ``2 / dt = 2000`` 1/s of a
1 kHz loop. Measured at 1 kHz (uvms-sim1, 3 s): the loop chatters, joint torques up to 1.1e5 N m,
vehicle forces up to 4.9 kN, the vehicle pushed 0.24 m and the end-effector 0.17 m out of their
regions within 0.25 s; at 2 kHz the same scenario stays inside both regions with forces under 37 N.
``control_dt=0.001`` remains available as an option.

Integrator (``integrator``, :data:`PLANT_INTEGRATORS`): ``"rk4"`` (default; four model evaluations
per period, the reference every result of the README is measured with) or ``"semi-implicit-euler"``
(one evaluation: velocities first, then the pose with the new velocities,
:func:`~shoal.envs.physics.uvms_batch_kernels.euler_env`), a cheaper plant for training. The law's
force is held over each period either way, so the closed loop keeps its 2 kHz hold; measured over
20 s against RK4: ``uvms-sim1`` within 7e-6 m, ``uvms-robust`` within 1.5e-4 m (vehicle and
end-effector positions; tested to 1e-4 and 1e-3 m over 10 s).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
from numpy.typing import NDArray

from ..physics.current import Current, SinusoidalCurrent
from ..physics.uvms_params import UVMSParams
from ..physics.uvms_state import make_state
from ..physics.validation import finite_array
from . import uvms_task
from .field_types import check_episode_steps, check_whole_steps
from .potentials import IntersectionPotential
from .regions import PlanarCircle, Sphere
from .trajectories import SmoothRamp
from .uvms_randomization import EpisodeCurrent, UVMSDisturbance
from .uvms_task import PAPER_GAINS_ROBUST, PAPER_GAINS_SIM, SubTask, UVMSGains, UVMSReference

Array = NDArray[np.float64]

__all__ = ["BASE_SCENARIOS", "GAMMA_RESTORING", "PLANT_INTEGRATORS", "UVMSScenario", "episode_scenario",
           "make_uvms_scenario", "restoring_gamma"]  # fmt: skip

#: The plant integrators of ``UVMSScenario.integrator``, in the order of the compiled kernel's method index.
PLANT_INTEGRATORS = ("rk4", "semi-implicit-euler")

#: Printed initial conditions [B section 7].
P0 = (2.2, 0.0, -1.6)
Q0 = (np.pi / 2.75, -np.pi / 1.75, np.pi / 18.0)
T_F = 50.0
EE_START = (0.69, 0.0, -0.05)
EE_DELTA = (0.01, 0.0, 0.18)


@dataclass(frozen=True)
class UVMSScenario:
    """One UVMS scenario: plant, initial state, moving sub-regions, controller settings.

    ``controller_options`` are the scenario's own controller settings (a policy may replace them);
    ``controller_overrides`` are what a user set on the scenario (``get_scenario(name, rho=5)``,
    ``--set rho=5``) and win over both (:meth:`UVMSSubRegionController.from_scenario
    <shoal.controllers.uvms.UVMSSubRegionController.from_scenario>`). ``model_mismatch``: the relative
    spread of the simulated plant drawn from each episode's seed (``UVMSParams.perturbed``; 0: nominal).
    ``residual_start`` (s, >= 0, default 0): when a residual policy of ``shoal-eval`` (a trained one or a
    hand-set baseline of :mod:`shoal.baselines.uvms_feedback`) starts to act; before it the law acts
    alone (the residual is 0). A demonstration option (``--set residual_start=10`` on ``uvms-robust``:
    the printed law lets the vehicle leave, then the residual brings it back); the RL envs do not read
    it, their learner acts from the first step.
    """

    name: str
    params: UVMSParams
    vehicle_centre: SmoothRamp
    vehicle_region: IntersectionPotential
    ee_centre: SmoothRamp
    ee_region: IntersectionPotential
    gains: UVMSGains
    subtask: SubTask
    law: str = "adaptive"
    regressor: str = "blockdiag"
    current: Current | None = None
    p0: tuple[float, float, float] = P0
    q0: tuple[float, ...] = Q0
    attitude0: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    attitude_d: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0)
    duration: float = 60.0
    control_dt: float = 0.0005
    env_dt: float = 0.05
    controller_options: dict[str, Any] = field(default_factory=dict)
    description: str = ""
    disturbance: UVMSDisturbance | None = None
    controller_overrides: dict[str, Any] = field(default_factory=dict)
    model_mismatch: float = 0.0
    integrator: str = "rk4"
    residual_start: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "disturbance", UVMSDisturbance.coerce(self.disturbance))
        mm = self.model_mismatch
        if isinstance(mm, bool) or not isinstance(mm, int | float) or not (0.0 <= mm < 1.0):
            raise ValueError(f"UVMSScenario.model_mismatch: expected a number in [0, 1), got {mm!r}")
        for name in ("duration", "control_dt", "env_dt"):
            v = float(getattr(self, name))
            if not np.isfinite(v) or v <= 0:
                raise ValueError(f"UVMSScenario.{name}: must be positive, got {v}")
        check_episode_steps("UVMSScenario", self.duration / self.control_dt, "duration / control_dt")
        ratio = self.env_dt / self.control_dt
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ValueError(f"UVMSScenario.env_dt: must be an integer multiple (>= 1) of control_dt = "
                             f"{self.control_dt} s, got {self.env_dt}")  # fmt: skip
        check_whole_steps("UVMSScenario", self.duration, self.env_dt, "env_dt")
        start = self.residual_start
        if isinstance(start, bool) or not isinstance(start, int | float) or not (np.isfinite(start) and start >= 0):
            raise ValueError(f"UVMSScenario.residual_start: expected a finite number >= 0 (s), got {start!r}")
        if self.integrator not in PLANT_INTEGRATORS:
            raise ValueError(f"UVMSScenario.integrator: expected one of {PLANT_INTEGRATORS}, got {self.integrator!r}")
        self._check_model_and_start()

    def _check_model_and_start(self) -> None:
        """The plant, the law's names and the initial and desired poses (``ValueError`` naming the field)."""
        if not isinstance(self.params, UVMSParams):
            raise ValueError(f"UVMSScenario.params: expected UVMSParams, got {type(self.params).__name__}")
        if self.law not in uvms_task.UVMS_LAWS:
            raise ValueError(f"UVMSScenario.law: expected one of {uvms_task.UVMS_LAWS}, got {self.law!r}")
        if self.regressor not in uvms_task.UVMS_REGRESSORS:
            raise ValueError(
                f"UVMSScenario.regressor: expected one of {uvms_task.UVMS_REGRESSORS}, got {self.regressor!r}"
            )
        object.__setattr__(self, "p0", tuple(finite_array("UVMSScenario", "p0", self.p0, (3,)).tolist()))
        n = self.params.n_links
        object.__setattr__(self, "q0", tuple(finite_array("UVMSScenario", "q0", self.q0, (n,)).tolist()))
        for name in ("attitude0", "attitude_d"):  # unit quaternions, scalar first
            quat = finite_array("UVMSScenario", name, getattr(self, name), (4,))
            if abs(float(np.linalg.norm(quat)) - 1.0) > 1e-6:
                raise ValueError(f"UVMSScenario.{name}: expected a unit quaternion (w, x, y, z), "
                                 f"got {getattr(self, name)!r} of norm {np.linalg.norm(quat):.6g}")  # fmt: skip
            object.__setattr__(self, name, tuple(quat.tolist()))

    def to_dict(self) -> dict[str, Any]:
        """The scenario as JSON-ready data (the ``scenario_configs`` of ``results.json``)."""

        def regions(pot: Any) -> list[dict[str, Any]]:
            return [{"weight": float(w), "region": type(r).__name__, "radius": float(getattr(r, "radius", np.nan))}
                    for w, r in pot.terms]  # fmt: skip

        st, g = self.subtask, self.gains
        return {
            "name": self.name, "description": self.description, "duration": self.duration,
            "control_dt": self.control_dt, "env_dt": self.env_dt, "law": self.law, "regressor": self.regressor,
            "kp": list(g.kp), "kr": list(g.kr), "lambda": [g.lambda_v1, g.lambda_v2, g.lambda_m1], "k_sub": g.k_sub,
            "subtask": {"manipulability_weight": st.manipulability_weight, "joint_limit_weight": st.joint_limit_weight,
                        "q_min": st.q_min, "q_max": st.q_max, "c": st.c},
            "vehicle_regions": regions(self.vehicle_region), "ee_regions": regions(self.ee_region),
            "current": None if self.current is None else repr(self.current),
            "p0": list(self.p0), "q0": list(self.q0),
            "controller_options": {**self.controller_options, **self.controller_overrides},
            "model_mismatch": self.model_mismatch, "integrator": self.integrator, "residual_start": self.residual_start,
            "disturbance": None if self.disturbance is None else self.disturbance.to_dict(),
        }  # fmt: skip

    @property
    def substeps(self) -> int:
        """Physics/control substeps per environment step."""
        return round(self.env_dt / self.control_dt)

    def initial_state(self, batch_shape: tuple[int, ...] = ()) -> Array:
        """State ``batch_shape + (13 + 2 n,)`` at rest."""
        x = make_state(self.p0, self.q0, self.attitude0)
        return np.broadcast_to(x, (*batch_shape, x.shape[-1])).copy()

    def reference(self, t: Any, batch_shape: tuple[int, ...] = ()) -> UVMSReference:
        """Desired signals at ``t``: a float, or per-environment times ``(B,)`` (the moving centres
        come out ``(B, 3)``, the constant signals stay unbatched and broadcast). ``batch_shape``
        broadcasts every field to ``batch_shape + (size,)``."""
        pv, pvd, pvdd = self.vehicle_centre.sample(t)
        pm, pmd, pmdd = self.ee_centre.sample(t)
        z3 = np.zeros(3)
        if not batch_shape:  # hot path of simulate_uvms: no broadcasting needed
            e_d = np.asarray(self.attitude_d, dtype=float)
            return UVMSReference(pv, pvd, pvdd, e_d, z3, z3, pm, pmd, pmdd)

        def b(x: Any) -> Array:
            x = np.asarray(x, dtype=float)
            return np.broadcast_to(x, (*batch_shape, x.shape[-1]))

        return UVMSReference(b(pv), b(pvd), b(pvdd), b(self.attitude_d), b(z3), b(z3), b(pm), b(pmd), b(pmdd))


def episode_scenario(sc: UVMSScenario, n_envs: int, duration: float | None = None) -> UVMSScenario:
    """``sc`` ready for per-episode draws of ``n_envs`` environments: its current replaced by an
    :class:`~.uvms_randomization.EpisodeCurrent` (rows set at every reset from the draws;
    ``duration`` (s, default the scenario's) sizes its Gauss-Markov table). ``sc`` itself
    when it has no disturbance."""
    if sc.disturbance is None:
        return sc
    length = sc.duration if duration is None else max(float(duration), sc.duration)
    return replace(sc, current=EpisodeCurrent(sc.disturbance, n_envs, length))


def restoring_gamma(params: UVMSParams, value: float) -> Array:
    """``Gamma^-1`` adapting only the restoring parameters (``W - B``, ``z_g W - z_b B``) of every body."""
    g = np.zeros(params.n_bodies * 20)
    for b in range(params.n_bodies):
        g[20 * b + 18 : 20 * b + 20] = value
    return g


#: Sub-task gain ``k`` of ``z = k grad det(J J^T)`` in sim1/sim2 [choice].
K_SUB_SIM = 10.0
#: Sub-task gain in the robust scenario (its joint-limit gradient is large near q2(0) = -1.80) [choice].
K_SUB_ROBUST = 1.0
#: Default adaptation gain on the restoring parameters [choice].
GAMMA_RESTORING = 2000.0


def _single(radius: float, axes: tuple[int, int] | None = None) -> IntersectionPotential:
    region = Sphere(radius) if axes is None else PlanarCircle(radius, plane_axes=axes)
    return IntersectionPotential(((1.0, region),))


def _ramp(start: tuple[float, float, float], delta: tuple[float, float, float]) -> SmoothRamp:
    return SmoothRamp(start, delta, T_F)


def _sim(name: str, vehicle_delta: tuple[float, float, float], options: dict[str, Any]) -> UVMSScenario:
    manip = bool(options.pop("manipulability", True))
    k_sub = float(options.pop("k_sub", K_SUB_SIM))
    params = options.pop("params", None) or UVMSParams()
    gamma = options.pop("gamma_inv", restoring_gamma(params, GAMMA_RESTORING))
    gains = options.pop("gains", None) or replace(PAPER_GAINS_SIM, k_sub=k_sub, gamma_inv=gamma)
    subtask = options.pop("subtask", None) or SubTask(manipulability_weight=1.0 if manip else 0.0)
    return UVMSScenario(
        name=name,
        params=params,
        vehicle_centre=_ramp(P0, vehicle_delta),
        vehicle_region=_single(0.05),
        ee_centre=_ramp(EE_START, EE_DELTA),
        ee_region=_single(0.09, (0, 2)),
        gains=gains,
        subtask=subtask,
        description=f"[B section 7] {name}, manipulability sub-task {'on' if manip else 'off'}",
        **options,
    )


def _robust(options: dict[str, Any], name: str = "uvms-robust") -> UVMSScenario:
    params = options.pop("params", None) or UVMSParams()
    gamma = options.pop("gamma_inv", restoring_gamma(params, GAMMA_RESTORING))
    gains = options.pop("gains", None) or replace(
        PAPER_GAINS_ROBUST, k_sub=float(options.pop("k_sub", K_SUB_ROBUST)), gamma_inv=gamma
    )
    divide = bool(options.pop("divide_by_gain", True))
    kv1, km1 = (gains.kp[0], gains.kp[6]) if divide else (1.0, 1.0)
    vehicle = IntersectionPotential(((0.8 / kv1, Sphere(0.18)), (0.2 / kv1, Sphere(0.20))))
    ee = IntersectionPotential(
        ((0.8 / km1, PlanarCircle(0.20, plane_axes=(0, 2))), (0.2 / km1, PlanarCircle(0.25, plane_axes=(0, 2))))
    )
    ctrl = {"sigma_r": 0.01, "rho": 30.0, "phi_lower": 0.0, "robust_block": "vehicle"}
    for key in ("sigma_r", "rho", "phi_lower", "robust_block", "robust_sign", "robust_delta", "phi0_scale"):
        if key in options:
            ctrl[key] = options.pop(key)
    subtask = options.pop("subtask", None) or SubTask(
        manipulability_weight=0.5, joint_limit_weight=0.5, q_min=-2.10, q_max=2.10, c=(0.25, 0.5, 0.25)
    )
    disturbed = name == "uvms-robust-disturbed"
    disturbance = options.pop("disturbance", UVMSDisturbance() if disturbed else None)
    description = (
        "uvms-robust with current, nominal model, force limits and sensor noise drawn per episode"
        if disturbed
        else "[B section 7] adaptive-robust sub-region control under current [B 98]"
    )
    return UVMSScenario(
        name=name,
        params=params,
        vehicle_centre=_ramp(P0, (1.0, 0.0, -1.0)),
        vehicle_region=vehicle,
        ee_centre=_ramp(EE_START, EE_DELTA),
        ee_region=ee,
        gains=gains,
        subtask=subtask,
        law=options.pop("law", "robust"),
        current=options.pop("current", SinusoidalCurrent()),
        controller_options=ctrl,
        description=description,
        disturbance=disturbance,
        **options,
    )


def make_uvms_scenario(name: str, **options: Any) -> UVMSScenario:
    """Build a UVMS scenario by name; ``options`` override fields (``duration``, ``control_dt``,
    ``regressor``, ``gains``, ``k_sub``, ``manipulability`` (sim1/sim2), ``divide_by_gain``,
    ``robust_sign``, ``current`` ... (robust), ``disturbance`` (a :class:`UVMSDisturbance` or a
    mapping of its fields; ``uvms-robust-disturbed``))."""
    options = dict(options)
    if name == "uvms-sim1":
        return _sim(name, (0.0, 0.0, 0.0), options)
    if name == "uvms-sim2":
        return _sim(name, (-0.22, 0.0, 0.01), options)
    if name in ("uvms-robust", "uvms-robust-disturbed"):
        return _robust(options, name)
    raise ValueError(f"unknown UVMS scenario {name!r}; expected one of {BASE_SCENARIOS}")


#: The base scenarios :func:`make_uvms_scenario` builds; the registry's named scenarios
#: (:data:`~.uvms_registry.UVMS_SCENARIO_TABLE`, ``get_scenario``) are these with options.
BASE_SCENARIOS = ("uvms-sim1", "uvms-sim2", "uvms-robust", "uvms-robust-disturbed")
