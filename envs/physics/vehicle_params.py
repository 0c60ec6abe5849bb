"""Vehicle parameters: the frozen, validated :class:`VehicleParams` dataclass.

Units: SI throughout (kg, m, s, N, N m). Body frame: x forward, y starboard, z down,
origin at the vehicle's reference point (the centre of gravity need not coincide).

The parameter vector ``theta`` in which the dynamics are linear ([A 3], [B 15]) is
laid out in :mod:`shoal.envs.physics.dynamics` (``THETA_LAYOUT``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .rotations import skew
from .thrusters import ThrusterLayout
from .validation import finite_array, positive_numbers

Array = NDArray[np.float64]

#: Standard gravity (m/s^2).
GRAVITY = 9.81
#: Default sea-water density (kg/m^3).
SEAWATER_DENSITY = 1025.0


def _field_array(value: ArrayLike, name: str, shape: tuple[int, ...]) -> Array:
    return finite_array("VehicleParams", name, value, shape, readonly=True)


def _positive_definite(a: Array) -> bool:
    try:
        np.linalg.cholesky(a)
    except np.linalg.LinAlgError:
        return False
    return True


@dataclass(frozen=True)
class VehicleParams:
    """Rigid-body, hydrodynamic and actuator parameters of one 6-DOF vehicle.

    Attributes:
        name: model name.
        mass: dry mass ``m`` (kg).
        inertia: ``(3, 3)`` inertia tensor about the centre of gravity (kg m^2).
        r_g: centre of gravity in the body frame (m).
        r_b: centre of buoyancy in the body frame (m).
        volume: displaced volume (m^3); buoyancy ``B = rho g V``.
        rho: water density (kg/m^3).
        added_mass: ``(6, 6)`` added-mass matrix ``M_A`` (symmetric, positive semi-definite).
        damping_linear: ``(6,)`` linear damping coefficients (N s/m, N m s).
        damping_quadratic: ``(6,)`` quadratic damping coefficients (N s^2/m^2, N m s^2).
        thrusters: thruster layout (allocation and limits), or ``None`` for unbounded
            generalised-force actuation.
        gravity: gravitational acceleration (m/s^2).
    """

    name: str
    mass: float
    inertia: Array
    r_g: Array
    r_b: Array
    volume: float
    rho: float
    added_mass: Array
    damping_linear: Array
    damping_quadratic: Array
    thrusters: ThrusterLayout | None = None
    gravity: float = GRAVITY
    source: str = field(default="", compare=False)

    def __post_init__(self) -> None:
        scalars = positive_numbers("VehicleParams", {k: getattr(self, k) for k in ("mass", "volume", "rho", "gravity")})
        for scalar, v in scalars.items():
            object.__setattr__(self, scalar, v)
        inertia = _field_array(self.inertia, "inertia", (3, 3))
        if not np.allclose(inertia, inertia.T) or not _positive_definite(inertia):
            raise ValueError("VehicleParams.inertia: must be symmetric positive definite")
        object.__setattr__(self, "inertia", inertia)
        object.__setattr__(self, "r_g", _field_array(self.r_g, "r_g", (3,)))
        object.__setattr__(self, "r_b", _field_array(self.r_b, "r_b", (3,)))
        added = _field_array(self.added_mass, "added_mass", (6, 6))
        if not np.allclose(added, added.T):
            raise ValueError("VehicleParams.added_mass: must be symmetric")
        if np.min(np.linalg.eigvalsh(added)) < -1e-9 * max(1.0, np.abs(added).max()):
            raise ValueError("VehicleParams.added_mass: must be positive semi-definite")
        object.__setattr__(self, "added_mass", added)
        for name in ("damping_linear", "damping_quadratic"):
            d = _field_array(getattr(self, name), name, (6,))
            if np.any(d < 0):
                raise ValueError(f"VehicleParams.{name}: coefficients must be non-negative")
            object.__setattr__(self, name, d)
        if self.thrusters is not None and not isinstance(self.thrusters, ThrusterLayout):
            raise ValueError("VehicleParams.thrusters: expected a ThrusterLayout or None")
        if not _positive_definite(self.mass_matrix):
            raise ValueError("VehicleParams: total mass matrix M_RB + M_A is not positive definite")

    # ------------------------------------------------------------------ derived
    @property
    def weight(self) -> float:
        """``W = m g`` (N)."""
        return self.mass * self.gravity

    @property
    def buoyancy(self) -> float:
        """``B = rho g V`` (N)."""
        return self.rho * self.gravity * self.volume

    @cached_property
    def rigid_body_mass(self) -> Array:
        """``M_RB = [[m I, -m S(r_g)], [m S(r_g), I_g - m S(r_g)^2]]`` (Fossen), about the body origin."""
        m = self.mass
        s = skew(self.r_g)
        out = np.zeros((6, 6))
        out[:3, :3] = m * np.eye(3)
        out[:3, 3:] = -m * s
        out[3:, :3] = m * s
        out[3:, 3:] = self.inertia - m * s @ s
        out.setflags(write=False)
        return out

    @cached_property
    def mass_matrix(self) -> Array:
        """Total mass matrix ``M = M_RB + M_A`` [A Property 1]."""
        out = self.rigid_body_mass + self.added_mass
        out.setflags(write=False)
        return out

    @cached_property
    def mass_matrix_inverse(self) -> Array:
        """``M^-1``, computed once (the integrator never solves a linear system per step)."""
        out = np.linalg.inv(self.mass_matrix)
        out.setflags(write=False)
        return out

    @cached_property
    def terms(self):
        """The model's :class:`~shoal.envs.physics.dynamics.ModelTerms` (true parameters)."""
        from .dynamics import model_terms

        return model_terms(self)

    @cached_property
    def kernel(self):
        """The plant's :class:`~shoal.envs.physics.plant.PlantKernel` (built once per model)."""
        from .plant import PlantKernel

        return PlantKernel(self.terms, self.mass_matrix_inverse)

    @property
    def is_paper_structure(self) -> bool:
        """True when the paper's parameter structure of [B 89] (``dynamics.PAPER_THETA_SIZE``) is exact for this model.

        That needs a diagonal ``M`` (so ``r_g = 0`` and a diagonal ``M_A``) and the centre
        of buoyancy on the body z-axis.
        """
        m = self.mass_matrix
        return bool(
            np.allclose(m, np.diag(np.diag(m)))
            and np.allclose(self.r_g, 0.0)
            and np.allclose(self.r_b[:2], 0.0)
        )

    def theta(self, structure: str = "full") -> Array:
        """The true parameter vector in the layout of ``structure`` (see ``dynamics``)."""
        from .dynamics import theta_from_params

        return theta_from_params(self, structure)

    def with_updates(self, **changes: object) -> VehicleParams:
        """A validated copy with some fields replaced."""
        return replace(self, **changes)

    def randomized(
        self,
        rng: np.random.Generator,
        mass: float = 0.0,
        added_mass: float = 0.0,
        damping: float = 0.0,
        buoyancy: float = 0.0,
    ) -> VehicleParams:
        """A copy of this (true) model with its physical parameters drawn around their
        values: each factor ``U[1 - w, 1 + w]`` for the relative half-width ``w`` of its group.

        * ``mass``: one factor on mass, rigid-body inertia and displaced volume (a heavier
          hull of the same density: the trim ``W - B`` stays in proportion);
        * ``added_mass``: one factor per DOF, applied as ``sqrt(f_i f_j)`` to entry
          ``(i, j)`` (stays symmetric positive semi-definite);
        * ``damping``: one factor per DOF for the linear and one for the quadratic terms;
        * ``buoyancy``: one more factor on the displaced volume only, so the net buoyancy
          ``B - W`` changes (``buoyancy = 0.01`` on a neutral 116 kg ODIN: up to 11 N).

        Draws are made only for the groups with ``w > 0``, in the order above, from
        ``rng``; all zero returns ``self``.
        """
        widths = {"mass": mass, "added_mass": added_mass, "damping": damping, "buoyancy": buoyancy}
        for name, w in widths.items():
            if not (math.isfinite(w) and 0.0 <= w < 1.0):
                raise ValueError(f"randomized: {name} must be in [0, 1), got {w}")
        if not any(widths.values()):
            return self

        def factor(w: float, shape: tuple[int, ...] = ()) -> Array:
            return rng.uniform(1.0 - w, 1.0 + w, size=shape)

        changes: dict[str, object] = {}
        if mass > 0:
            f = float(factor(mass))
            changes.update(mass=self.mass * f, inertia=self.inertia * f, volume=self.volume * f)
        if added_mass > 0:
            g = np.sqrt(factor(added_mass, (6,)))
            changes["added_mass"] = g[:, None] * self.added_mass * g[None, :]
        if damping > 0:
            changes["damping_linear"] = self.damping_linear * factor(damping, (6,))
            changes["damping_quadratic"] = self.damping_quadratic * factor(damping, (6,))
        if buoyancy > 0:
            changes["volume"] = float(changes.get("volume", self.volume)) * float(factor(buoyancy))
        return replace(self, **changes)

    def perturbed(self, rng: np.random.Generator, relative: float) -> VehicleParams:
        """A copy with mass, inertia, added mass and damping each scaled by a factor drawn
        uniformly from ``[1 - relative, 1 + relative]`` (a model-mismatch nominal model).

        Buoyancy volume is scaled with the mass so that the trim stays plausible.
        """
        if not 0 <= relative < 1:
            raise ValueError(f"perturbed: relative must be in [0, 1), got {relative}")

        def factor(shape: tuple[int, ...] = ()) -> Array:
            return rng.uniform(1.0 - relative, 1.0 + relative, size=shape)

        f_mass = float(factor())
        f_added = factor((6,))
        added = np.sqrt(f_added)[:, None] * self.added_mass * np.sqrt(f_added)[None, :]
        return replace(
            self,
            mass=self.mass * f_mass,
            volume=self.volume * f_mass,
            inertia=self.inertia * float(factor()),
            added_mass=added,
            damping_linear=self.damping_linear * factor((6,)),
            damping_quadratic=self.damping_quadratic * factor((6,)),
        )
