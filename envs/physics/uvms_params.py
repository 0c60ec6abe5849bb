"""UVMS parameters and the named state view (``MATH.md`` section 6, ``VEHICLES.md`` "The UVMS arm").

The system of [B section 7]: a 6-DOF ellipsoid-shaped vehicle carrying an ``n``-link planar
arm (default 3 links) whose revolute joints all turn about the vehicle's body y-axis, so the
arm moves in the vehicle's x-z plane (geometry: :mod:`.arm`; dynamics: :mod:`.uvms_dynamics`).

State
-----
Batched state ``(..., 13 + 2 n)`` (:data:`STATE_LAYOUT`), read and written only through
:class:`UVMSState`::

    [p_v (3, NED, m), e (4, unit quaternion, scalar first), nu = [v; omega] (6, vehicle body
     frame, m/s, rad/s), q (n, rad), q_dot (n, rad/s)]

Generalised velocity ``zeta = [nu; q_dot]`` (``6 + n``).

Parameters
----------
Per body the parameter vector is the vehicle layout of :mod:`.dynamics` ("full": 58
entries; "paper": 20 entries, diagonal inertia, damping, ``W - B``, ``z_g W - z_b B``,
exact for every body here: diagonal mass matrices about centres of gravity, centres of
buoyancy on the body z-axis). The UVMS vector stacks the bodies
``theta = [theta_vehicle, theta_link_0, ..., theta_link_{n-1}]`` (``(1 + n) * 58`` or
``(1 + n) * 20`` entries; :func:`theta_size`). The "paper" layout is 80 parameters for 3
links, not the paper's minimal 29 (``Y_v 6x19``, ``Y_m 3x10`` [B 89]): link parameters the
planar motion never excites (sway, roll, yaw of the links) are kept, which the adaptive
law tolerates.

Units: SI (m, kg, s, N, N m, rad).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import dynamics as dyn
from .params import GRAVITY, SEAWATER_DENSITY, VehicleParams
from .uvms_state import STATE_LAYOUT, UVMSState, generalized_velocity, make_state, state_size
from .vehicle_models import lamb_k_factors

Array = NDArray[np.float64]

__all__ = [
    "STATE_LAYOUT",
    "UVMSParams",
    "UVMSState",
    "ellipsoid_vehicle",
    "generalized_velocity",
    "lamb_k_factors",
    "make_state",
    "state_size",
    "theta_from_params",
    "theta_size",
]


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
    """``[theta_vehicle, theta_link_0, ...]`` in the per-body layout of :mod:`.dynamics` (a fresh copy
    of a value computed once per parameter set: the evaluation asks for it every step)."""
    cache = params.__dict__.setdefault("_theta_cache", {})
    if structure not in cache:
        cache[structure] = np.concatenate([dyn.theta_from_params(b, structure) for b in params.bodies])
    return cache[structure].copy()


def _body_theta_full(theta: Array, n_bodies: int, structure: str) -> Array:
    """``(..., n_bodies * K)`` -> full per-body vectors ``(..., n_bodies, 58)``."""
    k = dyn.theta_size(structure)
    theta = np.asarray(theta, dtype=float)
    if theta.shape[-1] != n_bodies * k:
        raise ValueError(f"theta: expected last axis {n_bodies * k} for {structure!r}, got {theta.shape}")
    per = theta.reshape(*theta.shape[:-1], n_bodies, k)
    p = dyn.structure_map(structure)
    return per if p is None else per @ p.T
