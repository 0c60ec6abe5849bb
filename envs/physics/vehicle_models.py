"""The vehicle models of ``VEHICLES.md`` (ODIN surrogate, BlueROV2 Heavy, REMUS 100,
RexROV) as :class:`~.vehicle_params.VehicleParams`, and their registry by name.

Units: SI throughout (kg, m, s, N, N m); body frame x forward, y starboard, z down.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
from numpy.typing import ArrayLike

from .thrusters import ThrusterLayout
from .vehicle_params import GRAVITY, SEAWATER_DENSITY, VehicleParams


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


def lamb_k_factors(a: float, b: float) -> tuple[float, float, float]:
    """Lamb's added-mass k-factors ``(k1, k2, k')`` of a prolate spheroid, semi-axes ``a > b``.

    ``e = sqrt(1 - (b/a)^2)``, ``alpha0 = 2 (1 - e^2)/e^3 (ln((1+e)/(1-e))/2 - e)``,
    ``beta0 = 1/e^2 - (1 - e^2)/(2 e^3) ln((1+e)/(1-e))``, ``k1 = alpha0/(2 - alpha0)``,
    ``k2 = beta0/(2 - beta0)``, ``k' = e^4 (beta0 - alpha0) / ((2 - e^2)(2 e^2 - (2 - e^2)(beta0 - alpha0)))``
    (Fossen, *Handbook of Marine Craft Hydrodynamics*; exact, where ``VEHICLES.md`` prints
    the REMUS 100 factors to five digits). Used by :func:`remus100` and the UVMS ellipsoid vehicle.
    """
    if not (a > b > 0):
        raise ValueError(f"lamb_k_factors: need a > b > 0, got a={a}, b={b}")
    e = math.sqrt(1.0 - (b / a) ** 2)
    log = math.log((1.0 + e) / (1.0 - e))
    alpha0 = 2.0 * (1.0 - e * e) / e**3 * (0.5 * log - e)
    beta0 = 1.0 / e**2 - (1.0 - e * e) / (2.0 * e**3) * log
    k1 = alpha0 / (2.0 - alpha0)
    k2 = beta0 / (2.0 - beta0)
    kp = e**4 * (beta0 - alpha0) / ((2.0 - e * e) * (2.0 * e * e - (2.0 - e * e) * (beta0 - alpha0)))
    return k1, k2, kp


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
    k1, k2, kp = lamb_k_factors(a, b)  # VEHICLES.md prints 0.02704, 0.94870, 0.85065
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
