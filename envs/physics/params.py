"""Vehicle parameters: a frozen, validated dataclass and the models of ``VEHICLES.md``.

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

Array = NDArray[np.float64]

#: Standard gravity (m/s^2).
GRAVITY = 9.81
#: Default sea-water density (kg/m^3).
SEAWATER_DENSITY = 1025.0


def _field_array(value: ArrayLike, name: str, shape: tuple[int, ...]) -> Array:
    arr = np.array(value, dtype=float)
    if arr.shape != shape:
        raise ValueError(f"VehicleParams.{name}: expected shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"VehicleParams.{name}: contains non-finite values")
    arr.setflags(write=False)
    return arr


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
        for scalar in ("mass", "volume", "rho", "gravity"):
            v = float(getattr(self, scalar))
            if not math.isfinite(v) or v <= 0:
                raise ValueError(f"VehicleParams.{scalar}: must be finite and positive, got {v}")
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


# ---------------------------------------------------------------------------- models
def _vectored_eight(
    horizontal_xy: float, vertical_xy: tuple[float, float], max_thrust: float
) -> ThrusterLayout:
    """Eight thrusters: four horizontal vectored at ±45 deg at ``(±h, ±h, 0)`` (surge, sway,
    yaw) and four vertical at ``(±x_v, ±y_v, 0)`` (heave, roll, pitch)."""
    h = horizontal_xy
    xv, yv = vertical_xy
    s = 1.0 / math.sqrt(2.0)
    positions = [
        (h, h, 0.0), (h, -h, 0.0), (-h, h, 0.0), (-h, -h, 0.0),
        (xv, yv, 0.0), (xv, -yv, 0.0), (-xv, yv, 0.0), (-xv, -yv, 0.0),
    ]  # fmt: skip
    directions = [
        (s, -s, 0.0), (s, s, 0.0), (s, s, 0.0), (s, -s, 0.0),
        (0.0, 0.0, 1.0), (0.0, 0.0, 1.0), (0.0, 0.0, 1.0), (0.0, 0.0, 1.0),
    ]  # fmt: skip
    names = ("h_fr", "h_fl", "h_rr", "h_rl", "v_fr", "v_fl", "v_rr", "v_rl")
    return ThrusterLayout.from_geometry(positions, directions, max_thrust, names)


def odin(
    diameter: float = 0.6,
    rho: float = SEAWATER_DENSITY,
    buoyancy_margin: float = 0.0,
    cb_above_cg: float = 0.05,
    drag_coefficient: float = 0.5,
    linear_damping_translation: float = 20.0,
    rotational_damping_linear: float = 5.0,
    rotational_damping_quadratic: float = 2.0,
    max_thrust: float = 75.0,
) -> VehicleParams:
    """Sphere-hull surrogate of ODIN (Choi, Yuh, Keevil 1993), ``VEHICLES.md`` row "ODIN".

    No public table of ODIN's model exists, so every number is a documented choice:

    * hull: sphere of ``diameter`` (0.6 m); mass equals the displaced mass times
      ``1 / (1 + buoyancy_margin)`` (default neutral, ≈ 116 kg at 1025 kg/m^3);
    * inertia of a solid sphere ``2/5 m r^2`` [derived];
    * centre of gravity at the body origin, centre of buoyancy ``cb_above_cg`` above it
      (gives righting moments, keeps ``M`` diagonal so the paper's parameter structure
      is exact);
    * added mass from potential flow, ``0.5 rho V`` per translation, none in rotation
      [derived, standard];
    * damping: linear ``linear_damping_translation`` N s/m per translation, quadratic
      ``0.5 rho C_d A`` with ``C_d = drag_coefficient``, ``A = pi r^2``; explicit rotational
      damping (a sphere has none from potential flow) [choice];
    * eight thrusters, four horizontal vectored at ±45 deg, four vertical, each limited
      to ``max_thrust`` N [choice] (about 212 N in surge and sway, 300 N in heave).
    """
    r = 0.5 * diameter
    volume = 4.0 / 3.0 * math.pi * r**3
    mass = rho * volume / (1.0 + buoyancy_margin)
    inertia = 0.4 * mass * r**2 * np.eye(3)
    ma = 0.5 * rho * volume
    quad = 0.5 * rho * drag_coefficient * math.pi * r**2
    return VehicleParams(
        name="odin",
        mass=mass,
        inertia=inertia,
        r_g=np.zeros(3),
        r_b=np.array([0.0, 0.0, -cb_above_cg]),
        volume=volume,
        rho=rho,
        added_mass=np.diag([ma, ma, ma, 0.0, 0.0, 0.0]),
        damping_linear=np.array([linear_damping_translation] * 3 + [rotational_damping_linear] * 3),
        damping_quadratic=np.array([quad] * 3 + [rotational_damping_quadratic] * 3),
        thrusters=_vectored_eight(0.7 * r, (0.7 * r, 0.7 * r), max_thrust),
        source="VEHICLES.md: ODIN surrogate [choice]",
    )


def bluerov2_heavy(max_thrust: float = 40.0) -> VehicleParams:
    """BlueROV2 Heavy, von Benzon et al. 2022 Table A1 (``VEHICLES.md`` row "BlueROV2 Heavy").

    Thruster geometry (vectored-eight, horizontal at ``(±0.156, ±0.111)`` approximated as
    ``±0.14`` m, vertical at ``(±0.12, ±0.218)`` m) and the ``max_thrust`` of 40 N per T200
    thruster (its reverse thrust) are [choice].
    """
    return VehicleParams(
        name="bluerov2_heavy",
        mass=13.5,
        inertia=np.diag([0.26, 0.23, 0.37]),
        r_g=np.zeros(3),
        r_b=np.array([0.0, 0.0, -0.01]),
        volume=0.0134,
        rho=1000.0,
        added_mass=np.diag([6.3567, 7.1206, 18.6863, 0.1858, 0.1348, 0.2215]),
        damping_linear=np.array([13.7, 0.0, 33.0, 0.0, 0.8, 0.0]),
        damping_quadratic=np.array([141.0, 217.0, 190.0, 1.192, 0.470, 1.500]),
        thrusters=_vectored_eight(0.14, (0.12, 0.218), max_thrust),
        source="VEHICLES.md: von Benzon et al. 2022, Table A1 [src]",
    )


def remus100(
    cross_flow_drag: float = 1.1, tau_max: ArrayLike = (50.0, 50.0, 50.0, 10.0, 20.0, 20.0)
) -> VehicleParams:
    """REMUS 100 after Fossen's MSS ``remus100`` (``VEHICLES.md`` row "REMUS 100").

    Spheroid rigid body (``L = 1.6``, ``D = 0.19`` m, ``rho = 1026``), ``W = B``,
    ``r_g = [0, 0, 0.02]``; added mass from Lamb's k-factors; linear damping from the
    time constants ``T_surge = T_sway = T_heave = 20 s``, ``T_yaw = 1 s`` and the damping
    ratios ``zeta_roll = 0.3``, ``zeta_pitch = 0.8`` [derived]; quadratic surge drag
    ``0.5 rho C_d pi b^2`` with ``C_d = 0.42`` and cross-flow drag ``0.5 rho C_c D L``
    (``C_c = cross_flow_drag``) [choice].

    REMUS is under-actuated (propeller and fins). Here it is driven by a generalised
    force with per-axis limits ``tau_max`` [choice], as if fully actuated.
    """
    rho, length, diam = 1026.0, 1.6, 0.19
    a, b = 0.5 * length, 0.5 * diam
    mass = 4.0 / 3.0 * math.pi * rho * a * b**2
    ix = 0.4 * mass * b**2
    iy = 0.2 * mass * (a**2 + b**2)
    k1, k2, kp = 0.02704, 0.94870, 0.85065
    added = np.diag([mass * k1, mass * k2, mass * k2, 0.3 * ix, kp * iy, kp * iy])
    r_g = np.array([0.0, 0.0, 0.02])
    params_mass = VehicleParams(
        name="remus100",
        mass=mass,
        inertia=np.diag([ix, iy, iy]),
        r_g=r_g,
        r_b=np.zeros(3),
        volume=mass / rho,
        rho=rho,
        added_mass=added,
        damping_linear=np.zeros(6),
        damping_quadratic=np.zeros(6),
    )
    m_total = np.diag(params_mass.mass_matrix)
    weight = mass * GRAVITY
    w_roll = math.sqrt(weight * r_g[2] / m_total[3])
    w_pitch = math.sqrt(weight * r_g[2] / m_total[4])
    d_lin = np.array(
        [
            m_total[0] / 20.0,
            m_total[1] / 20.0,
            m_total[2] / 20.0,
            m_total[3] * 2.0 * 0.3 * w_roll,
            m_total[4] * 2.0 * 0.8 * w_pitch,
            m_total[5] / 1.0,
        ]
    )
    cross = 0.5 * rho * cross_flow_drag * diam * length
    d_quad = np.array([0.5 * rho * 0.42 * math.pi * b**2, cross, cross, 0.0, 0.0, 0.0])
    return replace(
        params_mass,
        damping_linear=d_lin,
        damping_quadratic=d_quad,
        thrusters=ThrusterLayout.generalized(tau_max),
        source="VEHICLES.md: Fossen MSS remus100 [src/derived]",
    )


def rexrov(max_thrust: float = 2000.0) -> VehicleParams:
    """RexROV work-class ROV (uuv_simulator ``rexrov``, ``VEHICLES.md`` row "RexROV").

    Uses the published diagonal of the added-mass matrix only (the off-diagonal terms are
    not reproduced in ``VEHICLES.md``) and the vectored-eight layout scaled to the hull
    [choice], 2000 N per thruster [src].
    """
    return VehicleParams(
        name="rexrov",
        mass=1862.87,
        inertia=np.diag([525.39, 794.2, 691.23]),
        r_g=np.zeros(3),
        r_b=np.array([0.0, 0.0, -0.3]),
        volume=1.83826,
        rho=1028.0,
        added_mass=np.diag([779.79, 1222.0, 3659.9, 534.9, 842.69, 224.32]),
        damping_linear=np.array([74.82, 69.48, 728.4, 268.8, 309.77, 105.0]),
        damping_quadratic=np.array([748.22, 992.53, 1821.01, 672.0, 774.44, 523.27]),
        thrusters=_vectored_eight(1.0, (0.9, 0.9), max_thrust),
        source="VEHICLES.md: uuv_simulator rexrov [src]; CB sign: 0.3 m above CG",
    )


VEHICLE_MODELS = {
    "odin": odin,
    "bluerov2_heavy": bluerov2_heavy,
    "remus100": remus100,
    "rexrov": rexrov,
}


def get_vehicle(name: str) -> VehicleParams:
    """A vehicle model by name; unknown names raise ``ValueError`` listing the known ones."""
    try:
        return VEHICLE_MODELS[name]()
    except KeyError:
        raise ValueError(
            f"unknown vehicle {name!r}; known vehicles: {sorted(VEHICLE_MODELS)}"
        ) from None
