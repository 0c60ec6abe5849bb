"""Underwater vehicle-manipulator system (UVMS): parameters, kinematics, coupled dynamics.

The system of [B section 7] (``MATH.md`` section 6, ``VEHICLES.md`` "The UVMS arm"): a
6-DOF ellipsoid-shaped vehicle carrying an ``n``-link planar arm (default 3 links) whose
revolute joints all turn about the vehicle's body y-axis, so the arm moves in the
vehicle's x-z plane. The arm base is at the vehicle's body origin and the link angles
accumulate in that plane (the reading ``MATH.md`` section 7 confirms: the printed
``q(0)`` puts the end-effector at the circle centre ``(0.692, -0.052)`` m).

Frames and state
----------------
* Vehicle body frame: x forward, y starboard, z down; the body origin is the vehicle's
  centre of gravity. Pose: NED position ``p_v`` and unit quaternion ``e`` (scalar first,
  :mod:`.rotations`).
* Link ``i`` (0-based) has the cumulative angle ``theta_i = q_0 + ... + q_i``, axis
  ``u_i = [cos theta_i, 0, sin theta_i]`` and normal ``w_i = [-sin theta_i, 0, cos theta_i]``
  (vehicle frame). Its body frame is centred on the link's centre (centre of gravity
  and of buoyancy of a uniform cylinder) with axes ``[u_i, e_y, w_i]``, i.e. the rotation
  ``R_i = R_y(-theta_i)`` relative to the vehicle; its angular velocity relative to the
  vehicle is ``-theta_dot_i e_y``. Joint ``i`` sits at ``o_i = base + L sum_{k<i} u_k``;
  the end-effector is ``o_n``. Positive ``q`` turns the links from x towards z (down).
* Batched state ``(..., 13 + 2 n)`` (:data:`STATE_LAYOUT`)::

      [p_v (3), e (4), nu = [v; omega] (6, vehicle body frame), q (n), q_dot (n)]

  Generalised velocity ``zeta = [nu; q_dot]`` (``6 + n``).

Dynamics: composite rigid body via body Jacobians (spatial-velocity formulation)
-------------------------------------------------------------------------------
Each body ``b`` (vehicle, links) has a body-frame spatial velocity ``V_b = J_b(q) zeta``
(:func:`body_jacobians`; ``J_vehicle = [I6, 0]``) and obeys Kirchhoff's equations in its
own frame with the vehicle model of :mod:`.dynamics` (rigid body plus added mass, the
Fossen Coriolis parametrisation, linear plus quadratic damping, restoring forces). The
generalised equations are their projection by virtual power (Kane)::

    tau = sum_b J_b^T f_b,
    f_b = M_RB,b a_b + C_RB(V_b) v_b + M_A,b a_h,b + C_A(V_h,b) v_h,b + D_b(V_h,b) v_h,b + g_b,
    v_b = J_b v,   a_b = J_b a + J_b_dot(q, q_dot) v,

evaluated by :func:`lhs` at generalised "velocity" ``v`` and "acceleration" ``a``
(``v = zeta, a = zeta_dot`` for the plant; ``v = zeta_r, a = zeta_r_dot`` for the
regressor of [B 29]). This is ``M(q) a + C(q, zeta) v + D v + g`` with
``M = sum_b J_b^T (M_RB,b + M_A,b) J_b`` and ``C = sum_b J_b^T (M_b J_b_dot + C_b(V_b) J_b)``,
for which ``M_dot - 2 C`` is skew-symmetric [B Property 2] (``J^T M J_dot`` terms pair
into ``A^T - A`` and each ``C_b`` is skew). Ocean current: the hydrodynamic terms of
every body act on its relative velocity ``V_h,b = V_b - [R_wb^T v_c; 0]`` [B 95] (``R_wb``
body -> NED); the controller never sees it.

Parameters and regressor (written once)
---------------------------------------
Per body the parameter vector is the vehicle layout of :mod:`.dynamics` ("full": 58
entries; "paper": 20 entries, diagonal inertia, damping, ``W - B``, ``z_g W - z_b B``,
exact for every body here: diagonal mass matrices about centres of gravity, centres of
buoyancy on the body z-axis). The UVMS vector stacks the bodies
``theta = [theta_vehicle, theta_link_0, ..., theta_link_{n-1}]`` (``(1 + n) * 58`` or
``(1 + n) * 20`` entries; :func:`theta_size`). :func:`lhs` and :func:`regressor` both call
the single kernel :func:`shoal.envs.physics.dynamics.lhs_cf`, the regressor at the unit
parameter vectors of each body, so ``regressor(...) @ theta == lhs(...)`` by construction
(tested). The "paper" layout is 80 parameters for 3 links, not the paper's minimal 29
(``Y_v 6x19``, ``Y_m 3x10`` [B 89]): link parameters the planar motion never excites
(sway, roll, yaw of the links) are kept, which the adaptive law tolerates.

Arm kinematics and sub-task criteria
------------------------------------
End-effector task: position in the vehicle's x-z plane, ``J_M`` is ``2 x n`` (rows x, z)
so a 3-link arm has one redundant degree of freedom (``task="position"``, default);
``task="pose"`` appends the planar orientation ``theta_{n-1}`` (row of ones, ``3 x n``).
Right pseudo-inverse ``J^+ = J^T (J J^T)^-1`` [B 12], null-space projector
``I - J^+ J`` [B 11]. Criteria with analytic gradients: manipulability ``det(J J^T)``
[B 91] and ``sqrt(det(J J^T))`` [B 86] (to maximise), joint-limit criterion ``H_jl``
[B 87] (to minimise).

Units: SI (m, kg, s, N, N m, rad). Every function is batched over leading axes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import cached_property
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.linalg.lapack import dgesv as _dgesv

from . import dynamics as dyn
from .params import GRAVITY, SEAWATER_DENSITY, VehicleParams
from .rotations import quat_derivative_cf, quat_normalize, quat_to_rot, rot_cf
from .vehicle_models import lamb_k_factors

Array = NDArray[np.float64]

__all__ = [
    "STATE_LAYOUT",
    "ArmKinematics",
    "UVMSParams",
    "arm_jacobian",
    "arm_jacobian_dot",
    "arm_jacobian_partials",
    "arm_kinematics",
    "body_jacobians",
    "ellipsoid_vehicle",
    "end_effector_inertial",
    "end_effector_position",
    "forward_dynamics",
    "generalized_velocity",
    "joint_limit_criterion",
    "joint_limit_gradient",
    "joint_limit_hessian",
    "kinetic_energy",
    "lamb_k_factors",
    "lhs",
    "make_state",
    "manipulability",
    "manipulability_gradient",
    "mass_matrix",
    "null_space_projector",
    "pseudo_inverse",
    "regressor",
    "regressor_blockdiag",
    "rk4_step",
    "state_derivative",
    "state_size",
    "theta_from_params",
    "theta_size",
]


def state_size(n_links: int) -> int:
    """Length of the UVMS state vector, ``13 + 2 n``."""
    return 13 + 2 * n_links


def STATE_LAYOUT(n_links: int) -> dict[str, slice]:
    """Slices of the state vector for an ``n_links`` arm."""
    n = n_links
    return {
        "position": slice(0, 3),
        "quaternion": slice(3, 7),
        "velocity": slice(7, 13),
        "q": slice(13, 13 + n),
        "q_dot": slice(13 + n, 13 + 2 * n),
    }


# ============================================================================ parameters


def ellipsoid_vehicle(
    semi_axes: tuple[float, float] = (0.5, 0.25),
    cb_above_cg: float = 0.05,
    rho: float = SEAWATER_DENSITY,
    damping_linear: ArrayLike = (10.0, 50.0, 50.0, 5.0, 20.0, 20.0),
    damping_quadratic: ArrayLike | None = None,
    roll_added_fraction: float = 0.3,
) -> VehicleParams:
    """The ellipsoid-shaped vehicle of [B section 7] (dimensions not printed: all [choice]).

    Prolate spheroid with semi-axes ``a`` (x) and ``b = c`` (y, z), default
    ``0.5 x 0.25 x 0.25`` m (1 m long, 0.5 m diameter; ``m = 4/3 pi rho a b^2 = 134.2 kg``,
    an ODIN-sized vehicle, and short enough that the end-effector circle of the scenarios,
    0.69 m ahead of the arm base, lies outside the hull). Neutrally buoyant (``W = B``),
    body origin at the centre of gravity (``r_g = 0``), centre of buoyancy
    ``cb_above_cg = 0.05`` m above it (``r_b = [0, 0, -0.05]``, z down): a restoring
    moment in roll and pitch. Inertia ``Ix = 2/5 m b^2``, ``Iy = Iz = 1/5 m (a^2 + b^2)``.
    Added mass from Lamb's k-factors (:func:`lamb_k_factors`) as for REMUS 100 in
    ``VEHICLES.md``: ``diag(m k1, m k2, m k2, 0.3 Ix, k' Iy, k' Iy)``. Damping [choice]:
    linear ``damping_linear``; quadratic ``0.5 rho C_d A`` with ``C_d = 0.2`` over the
    frontal area ``pi b^2`` (surge) and ``C_d = 1.0`` over the side area ``pi a b``
    (sway, heave), rotational ``(2, 10, 10)`` N m s^2.
    """
    a, b = (float(x) for x in semi_axes)
    mass = 4.0 / 3.0 * math.pi * rho * a * b * b
    ix = 0.4 * mass * b * b
    iy = 0.2 * mass * (a * a + b * b)
    k1, k2, kp = lamb_k_factors(a, b)
    added = np.diag([mass * k1, mass * k2, mass * k2, roll_added_fraction * ix, kp * iy, kp * iy])
    if damping_quadratic is None:
        surge = 0.5 * rho * 0.2 * math.pi * b * b
        side = 0.5 * rho * 1.0 * math.pi * a * b
        damping_quadratic = (surge, side, side, 2.0, 10.0, 10.0)
    return VehicleParams(
        name="uvms-ellipsoid",
        mass=mass,
        inertia=np.diag([ix, iy, iy]),
        r_g=np.zeros(3),
        r_b=np.array([0.0, 0.0, -float(cb_above_cg)]),
        volume=mass / rho,
        rho=rho,
        added_mass=added,
        damping_linear=np.asarray(damping_linear, dtype=float),
        damping_quadratic=np.asarray(damping_quadratic, dtype=float),
        source="MATH.md section 6 / VEHICLES.md: ellipsoid vehicle of [B section 7], dimensions [choice]",
    )


def _vec(owner: str, name: str, value: ArrayLike, size: int, nonneg: bool = False) -> tuple[float, ...]:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (size,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{owner}.{name}: expected {size} finite values, got {value!r}")
    if nonneg and np.any(arr < 0):
        raise ValueError(f"{owner}.{name}: values must be non-negative, got {value!r}")
    return tuple(float(x) for x in arr)


@dataclass(frozen=True)
class UVMSParams:
    """Vehicle plus planar ``n``-link arm (``VEHICLES.md`` "The UVMS arm", [B section 7]).

    Attributes:
        vehicle: the vehicle's :class:`VehicleParams` (default :func:`ellipsoid_vehicle`).
        n_links: number of revolute links ``n >= 1`` (default 3, one redundant DOF).
        link_mass: dry mass of each link (kg), [src] 3.38.
        link_length: length ``L`` of each link (m), [src] 0.33.
        link_radius: cylinder radius (m), [src] 0.05. Volume ``pi r^2 L`` sets the buoyancy.
        link_added_mass_fraction: added mass about the link centre as fractions of the
            rigid values ``(m, m, m, Ixx, Iyy, Izz)`` in the link frame (x along the link),
            [choice] ``(0.1, 0.5, 0.5, 0, 0.5, 0.5)``: "about 50 % of the rigid inertia"
            [B section 7] across the link, 10 % along it and none about its axis (the
            anisotropic cylinder pattern of Antonelli's data, ``VEHICLES.md``).
        link_damping_linear: linear damping of each link at its centre, link frame
            (N s/m, N m s), [choice].
        link_damping_quadratic: quadratic damping (N s^2/m^2, N m s^2), default
            ``None``: [derived] cross-flow drag ``0.5 rho C_D (2 r) L`` (``C_D = 0.6``,
            ``VEHICLES.md``) in y and z, skin friction ``0.5 rho 0.01 (2 pi r L)`` along x,
            ``0.5 rho C_D (2 r) L^4 / 32`` about y and z (strip theory), 1e-4 about x.
        rho: water density for the links (kg/m^3).
        gravity: gravitational acceleration (m/s^2).
        base_position: arm base in the vehicle frame (m), default the body origin.
    """

    vehicle: VehicleParams = field(default_factory=ellipsoid_vehicle)
    n_links: int = 3
    link_mass: float = 3.38
    link_length: float = 0.33
    link_radius: float = 0.05
    link_added_mass_fraction: tuple[float, ...] = (0.1, 0.5, 0.5, 0.0, 0.5, 0.5)
    link_damping_linear: tuple[float, ...] = (0.5, 2.0, 2.0, 0.01, 0.05, 0.05)
    link_damping_quadratic: tuple[float, ...] | None = None
    rho: float = SEAWATER_DENSITY
    gravity: float = GRAVITY
    base_position: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        owner = "UVMSParams"
        if not isinstance(self.vehicle, VehicleParams):
            raise ValueError(f"{owner}.vehicle: expected a VehicleParams, got {self.vehicle!r}")
        if isinstance(self.n_links, bool) or not isinstance(self.n_links, int | np.integer) or self.n_links < 1:
            raise ValueError(f"{owner}.n_links: expected an integer >= 1, got {self.n_links!r}")
        object.__setattr__(self, "n_links", int(self.n_links))
        for name in ("link_mass", "link_length", "link_radius", "rho", "gravity"):
            try:
                v = float(getattr(self, name))
            except (TypeError, ValueError) as exc:
                raise ValueError(f"{owner}.{name}: expected a real number") from exc
            if not math.isfinite(v) or v <= 0:
                raise ValueError(f"{owner}.{name}: must be finite and positive, got {v}")
            object.__setattr__(self, name, v)
        object.__setattr__(
            self,
            "link_added_mass_fraction",
            _vec(owner, "link_added_mass_fraction", self.link_added_mass_fraction, 6, nonneg=True),
        )
        object.__setattr__(
            self, "link_damping_linear", _vec(owner, "link_damping_linear", self.link_damping_linear, 6, True)
        )
        if self.link_damping_quadratic is None:
            rho, r, length, cd = self.rho, self.link_radius, self.link_length, 0.6
            cross = 0.5 * rho * cd * 2.0 * r * length
            axial = 0.5 * rho * 0.01 * 2.0 * math.pi * r * length
            rot = 0.5 * rho * cd * 2.0 * r * length**4 / 32.0
            object.__setattr__(self, "link_damping_quadratic", (axial, cross, cross, 1e-4, rot, rot))
        else:
            object.__setattr__(
                self,
                "link_damping_quadratic",
                _vec(owner, "link_damping_quadratic", self.link_damping_quadratic, 6, True),
            )
        object.__setattr__(self, "base_position", _vec(owner, "base_position", self.base_position, 3))
        if self.link_radius >= 0.5 * self.link_length:
            raise ValueError(f"{owner}.link_radius: must be below link_length / 2 for a slender link")

    # ------------------------------------------------------------------ derived
    @property
    def n_bodies(self) -> int:
        """``1 + n``: the vehicle and the links."""
        return 1 + self.n_links

    @property
    def n_dof(self) -> int:
        """``6 + n``, the size of ``zeta``."""
        return 6 + self.n_links

    @property
    def state_size(self) -> int:
        """``13 + 2 n``."""
        return state_size(self.n_links)

    @property
    def link_volume(self) -> float:
        """``pi r^2 L`` (m^3)."""
        return math.pi * self.link_radius**2 * self.link_length

    @cached_property
    def link(self) -> VehicleParams:
        """One link as a rigid body in its centre frame (x along the link)."""
        m, r, length = self.link_mass, self.link_radius, self.link_length
        ixx = 0.5 * m * r * r
        it = m * (3.0 * r * r + length * length) / 12.0
        frac = np.asarray(self.link_added_mass_fraction)
        added = np.diag(frac * np.array([m, m, m, ixx, it, it]))
        return VehicleParams(
            name="uvms-link",
            mass=m,
            inertia=np.diag([ixx, it, it]),
            r_g=np.zeros(3),
            r_b=np.zeros(3),
            volume=self.link_volume,
            rho=self.rho,
            added_mass=added,
            damping_linear=np.asarray(self.link_damping_linear),
            damping_quadratic=np.asarray(self.link_damping_quadratic),
            gravity=self.gravity,
            source="VEHICLES.md: UVMS arm link (cylinder), centre frame",
        )

    @property
    def bodies(self) -> tuple[VehicleParams, ...]:
        """``(vehicle, link_0, ..., link_{n-1})``."""
        return (self.vehicle, *([self.link] * self.n_links))

    @cached_property
    def body_mass_matrices(self) -> Array:
        """``(1 + n, 6, 6)``: ``M_RB + M_A`` of each body in its own frame."""
        out = np.stack([np.asarray(b.mass_matrix) for b in self.bodies])
        out.setflags(write=False)
        return out

    def theta(self, structure: str = "full") -> Array:
        """True UVMS parameter vector (:func:`theta_from_params`)."""
        return theta_from_params(self, structure)

    def with_updates(self, **changes: object) -> UVMSParams:
        """A validated copy with some fields replaced."""
        return replace(self, **changes)

    def perturbed(self, rng: np.random.Generator, relative: float) -> UVMSParams:
        """Vehicle parameters and link mass/damping scaled by ``U(1 - relative, 1 + relative)``."""

        def f() -> float:
            return float(rng.uniform(1.0 - relative, 1.0 + relative))

        return replace(
            self,
            vehicle=self.vehicle.perturbed(rng, relative),
            link_mass=self.link_mass * f(),
            link_damping_linear=tuple(x * f() for x in self.link_damping_linear),
            link_damping_quadratic=tuple(x * f() for x in self.link_damping_quadratic),
        )


def theta_size(params: UVMSParams, structure: str = "full") -> int:
    """Length of the UVMS parameter vector: ``(1 + n) * (58 | 20)``."""
    return params.n_bodies * dyn.theta_size(structure)


def theta_from_params(params: UVMSParams, structure: str = "full") -> Array:
    """``[theta_vehicle, theta_link_0, ...]`` in the per-body layout of :mod:`.dynamics`."""
    return np.concatenate([dyn.theta_from_params(b, structure) for b in params.bodies])


def _body_theta_full(theta: Array, n_bodies: int, structure: str) -> Array:
    """``(..., n_bodies * K)`` -> full per-body vectors ``(..., n_bodies, 58)``."""
    k = dyn.theta_size(structure)
    theta = np.asarray(theta, dtype=float)
    if theta.shape[-1] != n_bodies * k:
        raise ValueError(f"theta: expected last axis {n_bodies * k} for {structure!r}, got {theta.shape}")
    per = theta.reshape(*theta.shape[:-1], n_bodies, k)
    p = dyn.structure_map(structure)
    return per if p is None else per @ p.T


# ============================================================================ state helpers


def make_state(
    position: ArrayLike,
    q: ArrayLike,
    quaternion: ArrayLike = (1.0, 0.0, 0.0, 0.0),
    velocity: ArrayLike | None = None,
    q_dot: ArrayLike | None = None,
) -> Array:
    """Assemble a state ``(..., 13 + 2 n)`` from its parts (velocities default to rest)."""
    q = np.asarray(q, dtype=float)
    position = np.asarray(position, dtype=float)
    batch = np.broadcast_shapes(position.shape[:-1], q.shape[:-1], np.shape(quaternion)[:-1])
    n = q.shape[-1]
    velocity = np.zeros(6) if velocity is None else np.asarray(velocity, dtype=float)
    q_dot = np.zeros(n) if q_dot is None else np.asarray(q_dot, dtype=float)
    parts = [position, quat_normalize(np.asarray(quaternion, dtype=float)), velocity, q, q_dot]
    sizes = (3, 4, 6, n, n)
    return np.concatenate([np.broadcast_to(x, (*batch, s)) for x, s in zip(parts, sizes, strict=True)], axis=-1)


def _split(params: UVMSParams, state: Array) -> tuple[Array, Array, Array, Array, Array]:
    state = np.asarray(state, dtype=float)
    n = params.n_links
    if state.shape[-1] != state_size(n):
        raise ValueError(f"state: expected last axis {state_size(n)}, got shape {state.shape}")
    return state[..., 0:3], state[..., 3:7], state[..., 7:13], state[..., 13 : 13 + n], state[..., 13 + n :]


def generalized_velocity(params: UVMSParams, state: Array) -> Array:
    """``zeta = [nu; q_dot]`` ``(..., 6 + n)``."""
    _, _, nu, _, qd = _split(params, state)
    return np.concatenate((nu, qd), axis=-1)


# ============================================================================ arm kinematics


class ArmKinematics(NamedTuple):
    """Planar arm geometry in the vehicle frame (shapes for a batch ``(...)``)."""

    angles: Array  # (..., n) cumulative link angles theta_i (rad)
    axes: Array  # (..., n, 3) u_i
    normals: Array  # (..., n, 3) w_i = du_i/dtheta_i
    joints: Array  # (..., n + 1, 3) joint positions; joints[..., n, :] is the end-effector (m)
    centres: Array  # (..., n, 3) link centres (m)
    rotations: Array  # (..., n, 3, 3) link frame -> vehicle frame, columns [u_i, e_y, w_i]


def arm_kinematics(params: UVMSParams, q: ArrayLike) -> ArmKinematics:
    """Forward kinematics of the planar arm (see the module docstring)."""
    q = np.asarray(q, dtype=float)
    if q.shape[-1] != params.n_links:
        raise ValueError(f"q: expected last axis {params.n_links}, got shape {q.shape}")
    length = params.link_length
    th = np.cumsum(q, axis=-1)
    c, s = np.cos(th), np.sin(th)
    z = np.zeros_like(th)
    u = np.stack((c, z, s), axis=-1)
    w = np.stack((-s, z, c), axis=-1)
    base = np.asarray(params.base_position)
    steps = np.cumsum(length * u, axis=-2)
    joints = np.concatenate((np.broadcast_to(base, (*q.shape[:-1], 1, 3)), base + steps), axis=-2)
    centres = joints[..., :-1, :] + 0.5 * length * u
    ey = np.broadcast_to(np.array([0.0, 1.0, 0.0]), u.shape)
    rot = np.stack((u, ey, w), axis=-1)
    return ArmKinematics(th, u, w, joints, centres, rot)


def end_effector_position(params: UVMSParams, q: ArrayLike) -> Array:
    """End-effector position in the vehicle frame ``(..., 3)`` (m): ``base + L sum_i u_i``."""
    q = np.asarray(q, dtype=float)
    if q.shape[-1] != params.n_links:
        raise ValueError(f"q: expected last axis {params.n_links}, got shape {q.shape}")
    th = np.cumsum(q, axis=-1)
    length = params.link_length
    bx, by, bz = params.base_position
    x = bx + length * np.sum(np.cos(th), axis=-1)
    z = bz + length * np.sum(np.sin(th), axis=-1)
    out = np.empty((*x.shape, 3))
    out[..., 0] = x
    out[..., 1] = by
    out[..., 2] = z
    return out


def end_effector_inertial(params: UVMSParams, state: Array) -> Array:
    """End-effector position in NED ``p_v + R(e) p_ee`` ``(..., 3)`` (m)."""
    p, e, _, q, _ = _split(params, state)
    return p + (quat_to_rot(e) @ end_effector_position(params, q)[..., None])[..., 0]


_TASK_ROWS = {"position": 2, "pose": 3}


def _check_task(task: str) -> int:
    if task not in _TASK_ROWS:
        raise ValueError(f"task: expected one of {tuple(_TASK_ROWS)}, got {task!r}")
    return _TASK_ROWS[task]


def arm_jacobian(params: UVMSParams, q: ArrayLike, task: str = "position") -> Array:
    """``J_M(q)`` ``(..., m, n)`` [B 8]-[B 10] of the task in the vehicle frame.

    ``task="position"``: rows ``(x, z)`` of the end-effector in the vehicle's x-z plane
    (``m = 2``); column ``j`` is ``L sum_{k >= j} w_k`` restricted to (x, z).
    ``task="pose"``: plus the planar orientation ``theta_{n-1}`` (a row of ones, ``m = 3``).
    """
    rows = _check_task(task)
    q = np.asarray(q, dtype=float)
    th = np.cumsum(q, axis=-1)
    n = q.shape[-1]
    # column j = L sum_{k >= j} w_k: reverse cumulative sums as a product with tril(ones)
    jac = (_stack_last((np.sin(th), np.cos(th)), axis=-2) @ _tril(n)) * _sign_l(params.link_length)
    if rows == 3:
        jac = np.concatenate((jac, np.ones_like(jac[..., :1, :])), axis=-2)
    return jac


_TRIL: dict[int, Array] = {}


def _stack_last(parts: tuple[Array, ...], axis: int = -1) -> Array:
    """``np.stack(parts, axis)`` for equal-shaped arrays, preallocated (``np.stack`` is slow on tiny arrays)."""
    shape = list(parts[0].shape)
    ax = axis if axis >= 0 else len(shape) + 1 + axis
    out = np.empty((*shape[:ax], len(parts), *shape[ax:]))
    view = np.moveaxis(out, ax, 0)
    for i, x in enumerate(parts):
        view[i] = x
    return out


def _tril(n: int) -> Array:
    """``tril(ones((n, n)))`` (cached): ``x @ _tril(n)`` gives the reverse cumulative sums ``sum_{k >= j} x_k``."""
    if n not in _TRIL:
        t = np.tril(np.ones((n, n)))
        t.setflags(write=False)
        _TRIL[n] = t
    return _TRIL[n]


def _sign_l(length: float) -> Array:
    """Row factors ``[-L, L]`` of the planar Jacobian (x row from ``-sin``, z row from ``cos``)."""
    return np.array([[-length], [length]])


def arm_jacobian_partials(params: UVMSParams, q: ArrayLike, task: str = "position") -> Array:
    """``dJ_M/dq_k`` stacked ``(..., n, m, n)`` (index ``[k, row, col]``), analytic.

    ``d col_j / dq_k = -L sum_{m >= max(j, k)} [cos theta_m, sin theta_m]`` (orientation row: 0).
    """
    rows = _check_task(task)
    q = np.asarray(q, dtype=float)
    n = q.shape[-1]
    th = np.cumsum(q, axis=-1)
    rcs = (_stack_last((np.cos(th), np.sin(th)), axis=-2) @ _tril(n)) * (-params.link_length)  # (..., 2, n)
    idx = np.maximum.outer(np.arange(n), np.arange(n))  # [k, j] -> max(j, k)
    out = np.moveaxis(rcs[..., idx], -3, -2)  # (..., n_k, 2, n_j)
    if rows == 3:
        out = np.concatenate((out, np.zeros_like(out[..., :1, :])), axis=-2)
    return out


def arm_jacobian_dot(params: UVMSParams, q: ArrayLike, q_dot: ArrayLike, task: str = "position") -> Array:
    """``J_M_dot = sum_k dJ_M/dq_k q_dot_k`` ``(..., m, n)``.

    Column ``j``: ``-L sum_{k >= j} theta_dot_k [cos theta_k, sin theta_k]`` (orientation row 0).
    """
    rows = _check_task(task)
    q = np.asarray(q, dtype=float)
    th = np.cumsum(q, axis=-1)
    td = np.cumsum(np.broadcast_to(np.asarray(q_dot, dtype=float), q.shape), axis=-1)
    jd = (_stack_last((np.cos(th) * td, np.sin(th) * td), axis=-2) @ _tril(q.shape[-1])) * (-params.link_length)
    if rows == 3:
        jd = np.concatenate((jd, np.zeros_like(jd[..., :1, :])), axis=-2)
    return jd


def pseudo_inverse(jac: ArrayLike) -> Array:
    """Right pseudo-inverse ``J^+ = J^T (J J^T)^-1`` [B 12] ``(..., n, m)`` (full row rank needed)."""
    jac = np.asarray(jac, dtype=float)
    jt = np.swapaxes(jac, -1, -2)
    return jt @ np.linalg.inv(jac @ jt)


def null_space_projector(jac: ArrayLike) -> Array:
    """``I - J^+ J`` [B 11] ``(..., n, n)``: symmetric, idempotent, ``J (I - J^+ J) = 0``."""
    jac = np.asarray(jac, dtype=float)
    n = jac.shape[-1]
    return np.eye(n) - pseudo_inverse(jac) @ jac


def manipulability(params: UVMSParams, q: ArrayLike, sqrt: bool = False, task: str = "position") -> Array:
    """``det(J_M J_M^T)`` [B 91], or ``sqrt(det(J J^T))`` [B 86] with ``sqrt=True``; ``(...)``."""
    jac = arm_jacobian(params, q, task)
    det = np.linalg.det(jac @ np.swapaxes(jac, -1, -2))
    return np.sqrt(np.maximum(det, 0.0)) if sqrt else det


def manipulability_gradient(params: UVMSParams, q: ArrayLike, sqrt: bool = False, task: str = "position") -> Array:
    """Analytic ``dH/dq`` ``(..., n)`` of :func:`manipulability`.

    ``d det(A)/dq_k = 2 det(A) tr(A^-1 dJ/dq_k J^T)`` with ``A = J J^T``; the square-root
    form divides by ``2 sqrt(det A)``.
    """
    jac = arm_jacobian(params, q, task)
    dj = arm_jacobian_partials(params, q, task)
    a = jac @ np.swapaxes(jac, -1, -2)
    det = np.linalg.det(a)
    ainv = np.linalg.inv(a)
    # tr(A^-1 dJ_k J^T) = sum_{j, l} dJ_k[j, l] (A^-1 J)[j, l]  (A symmetric)
    tr = np.sum(dj * (ainv @ jac)[..., None, :, :], axis=(-1, -2))
    grad = 2.0 * det[..., None] * tr
    if sqrt:
        grad = grad / (2.0 * np.sqrt(np.maximum(det, 1e-300))[..., None])
    return grad


def _limits(q: Array, q_min: ArrayLike, q_max: ArrayLike, c: ArrayLike) -> tuple[Array, Array, Array]:
    q_min = np.broadcast_to(np.asarray(q_min, dtype=float), q.shape)
    q_max = np.broadcast_to(np.asarray(q_max, dtype=float), q.shape)
    c = np.broadcast_to(np.asarray(c, dtype=float), q.shape)
    if np.any(q_max <= q_min):
        raise ValueError("joint limits: need q_max > q_min")
    if np.any(c <= 0):
        raise ValueError("joint limits: weights C must be positive")
    return q_min, q_max, c


def joint_limit_criterion(q: ArrayLike, q_min: ArrayLike, q_max: ArrayLike, c: ArrayLike = 1.0) -> Array:
    """``H_jl = sum_i (1/4)(q_max,i - q_min,i)^2 / (C_i (q_max,i - q_i)(q_i - q_min,i))`` [B 87].

    Each term equals ``1 / C_i`` at mid-range and tends to infinity at a limit (outside the
    limits the formula is negative: the criterion is only meaningful inside them). To be
    **minimised** (``MATH.md`` section 6).
    """
    q = np.asarray(q, dtype=float)
    q_min, q_max, c = _limits(q, q_min, q_max, c)
    g = (q_max - q) * (q - q_min)
    return np.sum(0.25 * (q_max - q_min) ** 2 / (c * g), axis=-1)


def joint_limit_gradient(q: ArrayLike, q_min: ArrayLike, q_max: ArrayLike, c: ArrayLike = 1.0) -> Array:
    """``dH_jl/dq_i = (1/4)(q_max - q_min)^2 (2 q_i - q_max - q_min) / (C_i g_i^2)``.

    With ``g_i = (q_max - q_i)(q_i - q_min)``.
    """
    q = np.asarray(q, dtype=float)
    q_min, q_max, c = _limits(q, q_min, q_max, c)
    g = (q_max - q) * (q - q_min)
    return 0.25 * (q_max - q_min) ** 2 * (2.0 * q - q_max - q_min) / (c * g * g)


def joint_limit_hessian(q: ArrayLike, q_min: ArrayLike, q_max: ArrayLike, c: ArrayLike = 1.0) -> Array:
    """Diagonal of the Hessian of :func:`joint_limit_criterion` ``(..., n)``: ``k (2/g^2 + 2 g'^2/g^3)``."""
    q = np.asarray(q, dtype=float)
    q_min, q_max, c = _limits(q, q_min, q_max, c)
    g = (q_max - q) * (q - q_min)
    gp = q_max + q_min - 2.0 * q
    return 0.25 * (q_max - q_min) ** 2 / c * (2.0 / g**2 + 2.0 * gp**2 / g**3)


# ============================================================================ body Jacobians


_COEF: dict[int, Array] = {}


def _centre_coefficients(n: int) -> Array:
    """``coef[i, j, k]``: weight of ``L w_k`` in ``d c_i / d q_j`` (1 for ``j <= k < i``, 1/2 for ``k = i >= j``)."""
    if n not in _COEF:
        c = np.zeros((n, n, n))
        for i in range(n):
            for j in range(i + 1):
                c[i, j, j:i] = 1.0
                c[i, j, i] = 0.5
        _COEF[n] = c
    return _COEF[n]


class _JacPlan(NamedTuple):
    """Constant maps of the fused body-Jacobian evaluation of one arm (cached per ``params``).

    Every entry of the link blocks of ``J`` and ``J_dot`` is linear in a per-link feature
    vector (:func:`_link_jacobians`), so both come out of one batched product
    ``features (B, n, 1, F) @ weights (n, F, 2 * 6 * (6 + n))``.
    """

    n: int
    nd: int
    upper: Array  # (n, n): x @ upper = cumulative sums
    centre: Array  # (n, n): L (k < i) + L/2 (k == i), so x @ centre = L (cumsum - x/2)
    weights: Array  # (n, F, 12 (6 + n))
    vehicle: Array  # (6, 6 + n) J of the vehicle, [I6 0]


#: Names of the feature products ``p * t`` (index ``5 p + t``) of :func:`_link_jacobians`.
_FEAT_P = ("1", "px", "pz", "pdx", "pdz")
_FEAT_T = ("c", "s", "cd", "sd", "1")


def _jac_plan(params: UVMSParams) -> _JacPlan:
    """Build (once per ``params``) the weights of :func:`_link_jacobians` from the entry formulas."""
    cache = params.__dict__.setdefault("_terms_cache", {})
    plan = cache.get("jac_plan")
    if plan is not None:
        return plan
    n = params.n_links
    nd = 6 + n
    length = params.link_length
    by = params.base_position[1]
    coef = _centre_coefficients(n)
    lower = np.tril(np.ones((n, n)))
    n_feat = 25 + 6 * n
    w = np.zeros((n, n_feat, 2, 6, nd))

    def pt(p: str, t: str) -> int:
        return 5 * _FEAT_P.index(p) + _FEAT_T.index(t)

    sd_, cd_, sdt, cdt, tsd, tcd = (25 + m * n for m in range(6))
    # J (block 0) and J_dot (block 1) entries that do not depend on the link index:
    # (block, row, col, [(weight, p, t), ...]); c = cos theta_i, cd = theta_dot_i cos theta_i, ...
    entries = [
        *((0, r, col, [(sg, "1", t)]) for r, col, sg, t in _ROT_CELLS),
        *((1, r, col, [(sg, "1", t)]) for r, col, sg, t in _ROT_DOT_CELLS),
        (0, 1, 1, [(1.0, "1", "1")]), (0, 4, 4, [(1.0, "1", "1")]),
        (0, 0, 3, [(by, "1", "s")]), (0, 0, 4, [(1.0, "pz", "c"), (-1.0, "px", "s")]), (0, 0, 5, [(-by, "1", "c")]),
        (0, 1, 3, [(-1.0, "pz", "1")]), (0, 1, 5, [(1.0, "px", "1")]),
        (0, 2, 3, [(by, "1", "c")]), (0, 2, 4, [(-1.0, "pz", "s"), (-1.0, "px", "c")]), (0, 2, 5, [(by, "1", "s")]),
        (1, 0, 3, [(by, "1", "cd")]),
        (1, 0, 4, [(1.0, "pdz", "c"), (-1.0, "pdx", "s"), (-1.0, "pz", "sd"), (-1.0, "px", "cd")]),
        (1, 0, 5, [(by, "1", "sd")]), (1, 1, 3, [(-1.0, "pdz", "1")]), (1, 1, 5, [(1.0, "pdx", "1")]),
        (1, 2, 3, [(-by, "1", "sd")]),
        (1, 2, 4, [(-1.0, "pdz", "s"), (-1.0, "pdx", "c"), (-1.0, "pz", "cd"), (1.0, "px", "sd")]),
        (1, 2, 5, [(by, "1", "cd")]),
    ]  # fmt: skip
    for blk, r, col, terms in entries:
        for weight, p, t in terms:
            w[:, pt(p, t), blk, r, col] += weight
    for i in range(n):
        w[i, pt("1", "1"), 0, 4, 6:] = -lower[i]  # omega_i . e_y = omega_y - theta_dot_i
        for j in range(n):
            for k in range(n):
                lc = length * coef[i, j, k]
                w[i, sd_ + k, 0, 0, 6 + j] += lc  # u_i . dc_i/dq_j = L sum coef sin(th_i - th_k)
                w[i, cd_ + k, 0, 2, 6 + j] += lc  # w_i . dc_i/dq_j = L sum coef cos(th_i - th_k)
                w[i, tcd + k, 1, 0, 6 + j] += lc  # d/dt: th_dot_i (w.dc) - L sum coef th_dot_k cos
                w[i, cdt + k, 1, 0, 6 + j] -= lc
                w[i, sdt + k, 1, 2, 6 + j] += lc  # d/dt: -th_dot_i (u.dc) + L sum coef th_dot_k sin
                w[i, tsd + k, 1, 2, 6 + j] -= lc
    upper = np.triu(np.ones((n, n)))
    centre = length * (np.triu(np.ones((n, n)), 1) + 0.5 * np.eye(n))
    vehicle = np.zeros((6, nd))
    vehicle[:, :6] = np.eye(6)
    plan = _JacPlan(n, nd, upper, centre, w.reshape(n, n_feat, 2 * 6 * nd), vehicle)
    cache["jac_plan"] = plan
    return plan


# Rows of R_i^T are u_i = (c, 0, s), e_y, w_i = (-s, 0, c), in the linear (rows 0-2, cols 0-2)
# and angular (rows 3-5, cols 3-5) blocks; d/dt R_i^T = theta_dot_i [w_i; 0; -u_i].
_ROT_CELLS = tuple(
    (r0 + r, r0 + col, sg, t)
    for r0 in (0, 3)
    for r, col, sg, t in ((0, 0, 1.0, "c"), (0, 2, 1.0, "s"), (2, 0, -1.0, "s"), (2, 2, 1.0, "c"))
)
_ROT_DOT_CELLS = tuple(
    (r0 + r, r0 + col, sg, t)
    for r0 in (0, 3)
    for r, col, sg, t in ((0, 0, -1.0, "sd"), (0, 2, 1.0, "cd"), (2, 0, -1.0, "cd"), (2, 2, -1.0, "sd"))
)


#: ``[cen_c, cen_s, cen_cd, cen_sd] @ _PVEC_MAP = [px - bx, pz - bz, pdx, pdz]`` (pdx = -cen_sd, pdz = cen_cd).
_PVEC_MAP = np.array([[1.0, 0, 0, 0], [0, 1.0, 0, 0], [0, 0, 0, 1.0], [0, 0, -1.0, 0]])


def _link_jacobians(params: UVMSParams, q: Array, qd: Array) -> tuple[Array, Array, Array, Array]:
    """Fused body Jacobians for flat ``q, qd (B, n)``: ``(J, J_dot, cos theta, sin theta)``.

    Link ``i``'s blocks are written out from ``theta_i``, the link centre ``p_i = (px, by, pz)``
    and its rate ``(pdx, 0, pdz)``: rows of ``R_i^T`` are ``u_i, e_y, w_i``, ``-R_i^T S(p_i)``
    has rows ``p_i x u_i, p_i x e_y, p_i x w_i``, ``d u_i/dt = theta_dot_i w_i``,
    ``d w_i/dt = -theta_dot_i u_i``, and ``R_i^T dc_i/dq_j`` has components
    ``L sum_k coef[i, j, k] (sin, 0, cos)(theta_i - theta_k)``. Every entry is linear in the
    features ``[p (x) t (25), sin/cos(theta_i - theta_k), ... times theta_dot (6 n)]``, so the
    blocks are one batched product with the weights of :func:`_jac_plan`: about twenty numpy
    calls however many links (the hot path of every model evaluation).
    """
    plan = _jac_plan(params)
    n, nd = plan.n, plan.nd
    flat = q.shape[0]
    bx, _, bz = params.base_position
    th = q @ plan.upper
    td = qd @ plan.upper  # theta_dot_i
    ct = np.empty((flat, 4, n))  # rows c, s, cd, sd (cd = theta_dot cos theta, ...)
    c, s, cd, sd = ct[:, 0], ct[:, 1], ct[:, 2], ct[:, 3]
    np.cos(th, out=c)
    np.sin(th, out=s)
    np.multiply(c, td, out=cd)
    np.multiply(s, td, out=sd)
    cen = ct @ plan.centre  # L (cumsum - x/2) of c, s, cd, sd
    pvec = np.empty((flat, n, 5))  # 1, px, pz, pdx, pdz
    pvec[..., 0] = 1.0
    pvec[..., 1:] = cen.transpose(0, 2, 1) @ _PVEC_MAP
    pvec[..., 1] += bx
    pvec[..., 2] += bz
    tvec = np.empty((flat, n, 5))  # c, s, cd, sd, 1
    tvec[..., :4] = ct.transpose(0, 2, 1)
    tvec[..., 4] = 1.0
    diff = th[:, :, None] - th[:, None, :]
    sdf, cdf = np.sin(diff), np.cos(diff)  # (B, n_i, n_k)
    tdk = td[:, None, :]
    tdi = td[:, :, None]
    feats = np.concatenate(
        ((pvec[..., :, None] * tvec[..., None, :]).reshape(flat, n, 25), sdf, cdf, sdf * tdk, cdf * tdk,
         sdf * tdi, cdf * tdi),
        axis=-1,
    )  # fmt: skip
    blocks = (feats[:, :, None, :] @ plan.weights).reshape(flat, n, 2, 6, nd)
    jac = np.empty((flat, 1 + n, 6, nd))
    jac[:, 0] = plan.vehicle
    jac[:, 1:] = blocks[:, :, 0]
    jdot = np.zeros((flat, 1 + n, 6, nd))
    jdot[:, 1:] = blocks[:, :, 1]
    return jac, jdot, c, s


def body_jacobians(params: UVMSParams, q: ArrayLike, q_dot: ArrayLike | None = None) -> tuple[Array, Array | None]:
    """Body-frame spatial-velocity Jacobians ``V_b = J_b(q) zeta`` and their derivatives.

    Returns ``J (..., 1 + n, 6, 6 + n)`` (body 0 the vehicle, ``[I6 0]``; body ``1 + i``
    link ``i`` at its centre in its own frame) and ``J_dot = sum_k dJ/dq_k q_dot_k`` (same
    shape, ``None`` without ``q_dot``). For link ``i`` with centre ``c_i`` and
    ``R_i^T`` (rows ``u_i, e_y, w_i``)::

        v_i = R_i^T (v + omega x c_i + dc_i/dq q_dot),   omega_i = R_i^T omega - theta_dot_i e_y.
    """
    q = np.asarray(q, dtype=float)
    n = params.n_links
    if q.shape[-1] != n:
        raise ValueError(f"q: expected last axis {n}, got shape {q.shape}")
    batch = q.shape[:-1]
    flat = int(np.prod(batch, dtype=int))
    qd = np.zeros(q.shape) if q_dot is None else np.broadcast_to(np.asarray(q_dot, dtype=float), q.shape)
    jac, jdot, _, _ = _link_jacobians(params, q.reshape(flat, n), qd.reshape(flat, n))
    shape = (*batch, 1 + n, 6, 6 + n)
    return jac.reshape(shape), None if q_dot is None else jdot.reshape(shape)


# ============================================================================ dynamics


def _terms_true(params: UVMSParams, structure: str = "full") -> dyn.ModelTerms:
    """Per-body :class:`ModelTerms` with parameter axes ``(1 + n, 1)`` (cached on ``params``)."""
    cache = params.__dict__.setdefault("_terms_cache", {})
    if structure not in cache:
        full = _body_theta_full(theta_from_params(params, structure), params.n_bodies, structure)
        cache[structure] = dyn.unpack_theta(full[:, None, :])
    return cache[structure]


def _terms_theta(params: UVMSParams, theta: Array, structure: str) -> dyn.ModelTerms:
    full = _body_theta_full(theta, params.n_bodies, structure)
    if full.ndim != 2:
        raise ValueError("theta: lhs takes one parameter vector (use regressor for batches)")
    return dyn.unpack_theta(full[:, None, :])


_UNIT_TERMS: dict[str, dyn.ModelTerms] = {}


def _terms_unit(structure: str) -> dyn.ModelTerms:
    """Unit parameter vectors of one body, parameter axes ``(1, K)`` (broadcast over bodies)."""
    if structure not in _UNIT_TERMS:
        p = dyn.structure_map(structure)
        eye = np.eye(dyn.THETA_SIZE) if p is None else p.T
        _UNIT_TERMS[structure] = dyn.unpack_theta(eye[None])
    return _UNIT_TERMS[structure]


class _Geometry(NamedTuple):
    """Flattened state pieces and the kinematics shared by one model evaluation."""

    batch: tuple[int, ...]
    e: Array  # (B, 4)
    zeta: Array  # (B, 6 + n)
    cos: Array  # (B, n) cos theta_i
    sin: Array  # (B, n) sin theta_i
    rot: Array  # (3, 3, B) R(e), vehicle -> NED, component-first
    jac: Array  # (B, nb, 6, 6 + n)
    jdot: Array
    vel: Array  # (B, nb, 6) body velocities
    k: Array  # (B, nb, 3) inertial down axis in body frames


def _to_bodies(jac: Array, vec: Array) -> Array:
    """A vehicle-frame vector ``(B, 3)`` in every body frame ``(B, nb, 3)``: ``[vec, R_i^T vec]``.

    ``R_b^T`` is the angular block ``J_b[3:6, 3:6]`` of the body Jacobians (identity for the vehicle).
    """
    return (jac[:, :, 3:6, 3:6] @ vec[:, None, :, None])[..., 0]


#: One-entry cache of the last geometry: ``(params, still, shape, state bytes, geometry)``.
_GEO_CACHE: list = [None]


def _geometry(params: UVMSParams, state: Array, still: bool = False) -> _Geometry:
    """Shared kinematics; ``still=True`` evaluates it with the vehicle velocity ``nu`` set to 0.

    The last result is kept (keyed on ``params`` identity and the exact state bytes), so a
    controller and the plant's first RK4 stage evaluated at the same state share one
    Jacobian computation. Callers must not modify the returned arrays.
    """
    state = np.asarray(state, dtype=float)
    key = state.tobytes()
    hit = _GEO_CACHE[0]
    if hit is not None and hit[0] is params and hit[1] == still and hit[2] == state.shape and hit[3] == key:
        return hit[4]
    n = params.n_links
    if state.shape[-1] != state_size(n):
        raise ValueError(f"state: expected last axis {state_size(n)}, got shape {state.shape}")
    batch = state.shape[:-1]
    flat = int(np.prod(batch, dtype=int))
    xs = state.reshape(flat, -1)
    e, q = xs[:, 3:7], xs[:, 13 : 13 + n]
    zeta = xs[:, 7:]
    zeta = np.concatenate((zeta[:, :6], xs[:, 13 + n :]), axis=-1)
    if still:
        zeta[:, :6] = 0.0
    jac, jdot, c, s = _link_jacobians(params, q, zeta[:, 6:])
    vel = (jac @ zeta[:, None, :, None])[..., 0]
    rot = rot_cf(e.T)  # (3, 3, B)
    k = _to_bodies(jac, rot[2].T)  # R^T e_z in every body frame
    geo = _Geometry(batch, e, zeta, c, s, rot, jac, jdot, vel, k)
    _GEO_CACHE[0] = (params, still, state.shape, key, geo)
    return geo


def _flat_vec(x: ArrayLike, batch: tuple[int, ...], flat: int, size: int) -> Array:
    x = np.asarray(x, dtype=float)
    if x.size == flat * size:
        return x.reshape(flat, size)
    return np.broadcast_to(x, (*batch, size)).reshape(flat, size)


def _cf(x: Array) -> Array:
    """``(B, nb, c)`` batch-last -> component-first ``(c, B, nb, 1)``."""
    return x.transpose(2, 0, 1)[..., None]


def _body_forces(
    params: UVMSParams,
    terms: dyn.ModelTerms,
    geo: _Geometry,
    vv: Array,
    acc: Array,
    current: tuple[ArrayLike, ArrayLike] | None,
    vel: Array | None = None,
    current_bodies: Array | None = None,
) -> Array:
    """Per-body wrenches ``f_b`` component-first ``(6, B, nb, P)`` in the bodies' frames.

    The one place where the UVMS model is written: :func:`shoal.envs.physics.dynamics.lhs_cf`
    per body at the body velocities ``vel`` (default the state's, ``J_b zeta``), the
    velocities ``vv = J_b v`` it multiplies and the accelerations ``acc = J_b a + J_b_dot v``
    (all ``(B, nb, 6)``). ``current_bodies`` (``(nb,)`` of 0/1, default all ones) masks the
    bodies whose hydrodynamic terms see the current.
    """
    flat = geo.zeta.shape[0]
    vel = geo.vel if vel is None else vel
    nu_cf, v_cf, a_cf, k_cf = _cf(vel), _cf(vv), _cf(acc), _cf(geo.k)
    if current is None:
        f = dyn.lhs_cf(terms, k_cf, nu_cf, v_cf, a_cf, nu_cf, v_cf, a_cf)
    else:
        v_c = _flat_vec(current[0], geo.batch, flat, 3)
        v_c_dot = _flat_vec(current[1], geo.batch, flat, 3)
        rt = geo.rot.transpose(2, 1, 0)  # (B, 3, 3) R^T, NED -> vehicle
        cb = _to_bodies(geo.jac, (rt @ v_c[..., None])[..., 0])  # R_wb^T v_c
        cb_dot = _to_bodies(geo.jac, (rt @ v_c_dot[..., None])[..., 0]) - np.cross(vel[..., 3:], cb)
        if current_bodies is not None:
            mask = np.asarray(current_bodies, dtype=float)[None, :, None]
            cb, cb_dot = cb * mask, cb_dot * mask
        zeros = np.zeros_like(cb)
        c6 = np.concatenate((cb, zeros), axis=-1)
        nu_h, v_h = vel - c6, vv - c6
        a_h = acc - np.concatenate((cb_dot, zeros), axis=-1)
        f = dyn.lhs_cf(terms, k_cf, nu_cf, v_cf, a_cf, _cf(nu_h), _cf(v_h), _cf(a_h))
    shape = (6, flat, params.n_bodies, f.shape[-1])
    return f if f.shape == shape else np.broadcast_to(f, shape)


def _body_motion(geo: _Geometry, v: Array, a: Array) -> tuple[Array, Array]:
    """``(J_b v, J_b a + J_b_dot v)`` ``(B, nb, 6)`` for flat ``v, a (B, 6 + n)``."""
    vc = v[:, None, :, None]
    return (geo.jac @ vc)[..., 0], (geo.jac @ a[:, None, :, None] + geo.jdot @ vc)[..., 0]


def _project(geo: _Geometry, f: Array) -> Array:
    """``sum_b J_b^T f_b`` for one parameter column: ``f (6, B, nb, 1)`` -> ``(B, 6 + n)``."""
    flat, nb, _, nd = geo.jac.shape
    fb = f[..., 0].transpose(1, 2, 0).reshape(flat, 1, nb * 6)
    return (fb @ geo.jac.reshape(flat, nb * 6, nd))[:, 0]


def lhs(
    params: UVMSParams,
    state: Array,
    v: Array | None = None,
    a: Array | None = None,
    current: tuple[ArrayLike, ArrayLike] | None = None,
    theta: Array | None = None,
    structure: str = "full",
    _geo: _Geometry | None = None,
) -> Array:
    """Inverse dynamics ``M(q) a + C(q, zeta) v + D v + g`` ``(..., 6 + n)`` (N, N m).

    ``v`` defaults to the state's ``zeta``, ``a`` to zero. ``current = (v_c, v_c_dot)``
    (NED, m/s, m/s^2) puts the hydrodynamic terms on relative velocities [B 95].
    ``theta`` (``theta_size(params, structure)``) replaces the true parameters; the
    result is linear in it: ``lhs(theta) == regressor(...) @ theta``.
    """
    geo = _geometry(params, state) if _geo is None else _geo
    nd = params.n_dof
    flat = geo.zeta.shape[0]
    v = geo.zeta if v is None else _flat_vec(v, geo.batch, flat, nd)
    terms = _terms_true(params, "full") if theta is None else _terms_theta(params, theta, structure)
    if a is None:  # forward dynamics: acc = J_dot v only
        vv = (geo.jac @ v[:, None, :, None])[..., 0]
        acc = (geo.jdot @ v[:, None, :, None])[..., 0]
    else:
        vv, acc = _body_motion(geo, v, _flat_vec(a, geo.batch, flat, nd))
    f = _body_forces(params, terms, geo, vv, acc, current)
    return _project(geo, f).reshape(*geo.batch, nd)


def regressor(
    params: UVMSParams,
    state: Array,
    v: Array,
    a: Array,
    structure: str = "full",
    current: tuple[ArrayLike, ArrayLike] | None = None,
    still: bool = False,
) -> Array:
    """``Y (..., 6 + n, (1 + n) K)`` with ``Y @ theta == lhs(params, state, v, a, theta=theta)``.

    Column ``b K + k`` is body ``b``'s unit parameter vector ``e_k`` pushed through the
    same kernel as :func:`lhs`, projected by ``J_b^T``: the regressor is never derived
    separately. A controller calls it at ``(v, a) = (zeta_r, zeta_r_dot)`` without
    current ([B 29]). ``still=True`` evaluates it as if the vehicle velocity in ``state``
    were zero (used for the paper's block-diagonal arm regressor).
    """
    geo = _geometry(params, state, still)
    nd = params.n_dof
    flat = geo.zeta.shape[0]
    v, a = (_flat_vec(x, geo.batch, flat, nd) for x in (v, a))
    vv, acc = _body_motion(geo, v, a)
    f = _body_forces(params, _terms_unit(structure), geo, vv, acc, current)  # (6, B, nb, K)
    y = np.swapaxes(geo.jac, -1, -2) @ f.transpose(1, 2, 0, 3)  # (B, nb, N, K)
    return y.transpose(0, 2, 1, 3).reshape(*geo.batch, nd, -1)


def regressor_blockdiag(
    params: UVMSParams,
    state: Array,
    v: Array,
    a: Array,
    structure: str = "paper",
    current: tuple[ArrayLike, ArrayLike] | None = None,
) -> Array:
    """The paper's block-diagonal regressor ``blockdiag(Y_v, Y_m)`` [B 89] ``(..., 6 + n, (1 + n) K)``.

    ``Y_v`` (rows 0-5, body-0 columns) is the vehicle alone at the state's ``nu`` and the
    vehicle parts of ``(v, a)``; ``Y_m`` (rows ``6:``, link columns) is the arm's
    joint-torque regressor with the vehicle held still (``nu = 0`` and the vehicle parts of
    ``v, a`` zero), gravity still seen through the vehicle attitude. Equal to assembling
    those blocks from :func:`regressor` (``still=False`` and ``still=True``), but one kernel
    call: every body gets its own inputs in the same batch. ``current = (v_c, v_c_dot)``
    (NED) puts the vehicle block's hydrodynamic terms on relative velocities ([B 95]-[B 96],
    "only the vehicle motion is largely affected"); the arm block never sees it.
    """
    geo = _geometry(params, state)
    nd, n = params.n_dof, params.n_links
    flat = geo.zeta.shape[0]
    v, a = (_flat_vec(x, geo.batch, flat, nd) for x in (v, a))
    jm = geo.jac[:, 1:, :, 6:]  # (B, n, 6, n) joint columns of the link Jacobians
    vm = v[:, None, 6:, None]
    vel = np.concatenate((geo.zeta[:, None, :6], (jm @ geo.zeta[:, None, 6:, None])[..., 0]), axis=1)
    vv = np.concatenate((v[:, None, :6], (jm @ vm)[..., 0]), axis=1)
    acc = np.concatenate((a[:, None, :6], (jm @ a[:, None, 6:, None] + geo.jdot[:, 1:, :, 6:] @ vm)[..., 0]), axis=1)
    mask = None if current is None else np.eye(1 + n)[0]
    f = _body_forces(params, _terms_unit(structure), geo, vv, acc, current, vel=vel, current_bodies=mask)
    kk = f.shape[-1]
    out = np.zeros((flat, nd, 1 + n, kk))
    out[:, :6, 0, :] = f[:, :, 0, :].transpose(1, 0, 2)  # J_vehicle = [I6 0]
    out[:, 6:, 1:, :] = (np.swapaxes(jm, -1, -2) @ f[:, :, 1:, :].transpose(1, 2, 0, 3)).transpose(0, 2, 1, 3)
    return out.reshape(*geo.batch, nd, -1)


def _mass(params: UVMSParams, jac: Array) -> Array:
    """``sum_b J_b^T M_b J_b`` for flat ``jac (B, nb, 6, N)`` -> ``(B, N, N)``."""
    flat, nb, _, nd = jac.shape
    mj = params.body_mass_matrices @ jac
    return np.swapaxes(jac.reshape(flat, nb * 6, nd), -1, -2) @ mj.reshape(flat, nb * 6, nd)


def mass_matrix(params: UVMSParams, q: ArrayLike) -> Array:
    """``M(q) = sum_b J_b^T (M_RB,b + M_A,b) J_b`` ``(..., 6 + n, 6 + n)``, symmetric positive definite."""
    q = np.asarray(q, dtype=float)
    jac, _ = body_jacobians(params, q)
    nd = params.n_dof
    return _mass(params, jac.reshape(-1, params.n_bodies, 6, nd)).reshape(*q.shape[:-1], nd, nd)


def coriolis_matrix(params: UVMSParams, state: Array) -> Array:
    """``C(q, zeta)`` ``(..., 6 + n, 6 + n)``: column ``j`` is ``lhs(v = e_j, a = 0)``.

    Evaluated by the same kernel with the damping and restoring parameters set to zero
    (so only ``C(q, zeta) v`` remains, linear in ``v``); used by the ``M_dot - 2 C`` test.
    """
    state = np.asarray(state, dtype=float)
    nd = params.n_dof
    theta = theta_from_params(params, "full").reshape(params.n_bodies, dyn.THETA_SIZE).copy()
    theta[:, dyn.THETA_LAYOUT["damping_linear"].start :] = 0.0  # damping and restoring off
    theta = theta.reshape(-1)
    cols = [lhs(params, state, v=np.eye(nd)[j], a=np.zeros(nd), theta=theta) for j in range(nd)]
    return np.stack(cols, axis=-1)


def _forward(params: UVMSParams, geo: _Geometry, tau: ArrayLike, current: tuple[ArrayLike, ArrayLike] | None) -> Array:
    """Flat ``zeta_dot (B, 6 + n)`` on a computed geometry."""
    flat, nd = geo.zeta.shape
    h = lhs(params, None, current=current, _geo=geo).reshape(flat, nd)
    rhs = _flat_vec(tau, geo.batch, flat, nd) - h
    m = _mass(params, geo.jac)
    if flat == 1:  # one system: LAPACK gesv directly (the LU solve np.linalg.solve wraps, without its overhead)
        _, _, x, info = _dgesv(m[0], rhs[0])
        if info == 0:
            return x[None]
    return np.linalg.solve(m, rhs[..., None])[..., 0]


def forward_dynamics(
    params: UVMSParams,
    state: Array,
    tau: ArrayLike,
    current: tuple[ArrayLike, ArrayLike] | None = None,
) -> Array:
    """``zeta_dot = M(q)^-1 (tau - lhs(zeta, a=0))`` ``(..., 6 + n)``."""
    geo = _geometry(params, state)
    return _forward(params, geo, tau, current).reshape(*geo.batch, params.n_dof)


def _quat_rate_tensor() -> Array:
    """``T (3, 16)`` with ``(omega @ T).reshape(4, 4) @ e == quat_derivative_cf(e, omega)``.

    Built once from :func:`.rotations.quat_derivative_cf` at unit vectors (bilinear in ``e, omega``),
    so the quaternion kinematics stay written once.
    """
    eye4, eye3 = np.eye(4), np.eye(3)
    t = np.empty((3, 4, 4))
    for k in range(3):
        t[k] = quat_derivative_cf(eye4, np.repeat(eye3[:, k : k + 1], 4, axis=1))  # column j: E(e_j) omega_k
    return t.reshape(3, 16)


_QUAT_RATE = _quat_rate_tensor()


def state_derivative(
    params: UVMSParams,
    state: Array,
    tau: ArrayLike,
    current: tuple[ArrayLike, ArrayLike] | None = None,
) -> Array:
    """``d state/dt``: ``[R(e) v, 1/2 E(e) omega, nu_dot, q_dot, q_ddot]``."""
    geo = _geometry(params, state)
    n = params.n_links
    zd = _forward(params, geo, tau, current)
    flat = zd.shape[0]
    nu = geo.zeta[:, :6]
    p_dot = (geo.rot.transpose(2, 0, 1) @ nu[:, :3, None])[..., 0]  # R(e) v
    e_dot = ((nu[:, 3:] @ _QUAT_RATE).reshape(flat, 4, 4) @ geo.e[..., None])[..., 0]  # 1/2 E(e) omega
    out = np.concatenate((p_dot, e_dot, zd[:, :6], geo.zeta[:, 6:], zd[:, 6:]), axis=-1)
    return out.reshape(*geo.batch, 13 + 2 * n)


def rk4_step(
    params: UVMSParams,
    state: Array,
    tau: ArrayLike,
    dt: float,
    t: float = 0.0,
    current=None,
) -> Array:
    """One RK4 step of length ``dt`` with ``tau`` held; quaternion renormalised.

    ``current`` is ``None`` or a callable ``current(t) -> (v_c, v_c_dot)`` (e.g.
    :class:`~shoal.envs.physics.current.SinusoidalCurrent`), sampled at the RK4 stages.
    """
    state = np.asarray(state, dtype=float)

    def f(x: Array, tt: float) -> Array:
        return state_derivative(params, x, tau, None if current is None else current(tt))

    h = 0.5 * dt
    k1 = f(state, t)
    k2 = f(state + h * k1, t + h)
    k3 = f(state + h * k2, t + h)
    k4 = f(state + dt * k3, t + dt)
    out = state + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
    out[..., 3:7] = quat_normalize(out[..., 3:7])
    return out


def kinetic_energy(params: UVMSParams, state: Array) -> Array:
    """``1/2 zeta^T M(q) zeta`` ``(...)`` (J)."""
    _, _, _, q, _ = _split(params, state)
    z = generalized_velocity(params, state)
    return 0.5 * np.einsum("...i,...ij,...j->...", z, mass_matrix(params, q), z)
