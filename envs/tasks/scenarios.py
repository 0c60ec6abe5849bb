"""Named, frozen, serialisable scenarios and their registry.

A scenario is data: vehicles, initial conditions, the target (boundaries, slots,
reference trajectory), controller gains, timing and disturbances. Envs and the
evaluation CLI look scenarios up by name and accept overrides of any field::

    get_scenario("ismail2012", model_mismatch=0.3, current="sinusoid")

Gain profiles (``MATH.md`` section 7): ``paper`` is [A section 4] as printed (diverges
with metre-scale region functions, kept for reference); ``gentle`` keeps every force
small and ``V(t)`` strictly decreasing but is slow; ``tuned`` (the default) converges
in well under a minute with no force saturation in the nominal case, chosen for this
implementation (normalised region functions and the smooth radial bound on the
potential part of the reference velocity, which keeps the Lyapunov decrease).
"""

from __future__ import annotations

import dataclasses
from typing import Any

from ..physics.validation import reject_unknown
from .field_types import parse_bool  # noqa: F401 - re-exported
from .obstacles import ObstacleSpec
from .scenario_spec import (  # noqa: F401 - re-exported: the data type callers know from here
    CURRENTS,
    GAIN_PROFILES,
    THRUSTER_FAULTS,
    BoundarySpec,
    Scenario,
    Vec3,
)
from .uvms_registry import UVMS_SCENARIO_TABLE, build_uvms_scenario
from .uvms_scenarios import UVMSScenario

# ---------------------------------------------------------------------------- registry
_SPHERE_RADIUS = 0.5
_ELLIPSOID_AXES = (0.9, 0.9, 1.6)

_ISMAIL2012 = Scenario(
    name="ismail2012",
    description=(
        "Ismail 2012 [A section 4]: four ODIN-surrogate AUVs track the union of a spherical "
        "and an ellipsoidal boundary whose common reference moves on a straight line; the "
        "slots (top and bottom of each boundary) form a vertical line."
    ),
    vehicle="odin",
    # Paper's initial positions (m, NED).
    initial_positions=((1.35, -1.0, -1.0), (1.4, -1.3, 1.0), (1.4, 0.0, 1.5), (1.35, 0.0, -0.5)),
    # Choice: the reference starts at the paper's horizontal basis [1.45, 0] at depth 0 and
    # moves north at 0.05 m/s; sphere radius 0.5 m, ellipsoid semi-axes (0.9, 0.9, 1.6) m,
    # shells 0.05 m thick, co-centred. Slots: in the vehicles' height order, on the
    # vertical line through the centre: ellipsoid top, sphere bottom, ellipsoid bottom,
    # sphere top (gaps 1.1, 1.0, 1.1 m). The ellipsoid's height was chosen so that the
    # uncoordinated transit of vehicle 0 past vehicle 3 keeps more than the 0.6 m hull
    # diameter (the law has no collision term, MATH.md section 7).
    reference_start=(1.45, 0.0, 0.0),
    reference_velocity=(0.05, 0.0, 0.0),
    boundaries=(
        BoundarySpec("sphere", (_SPHERE_RADIUS,), 0.05),
        BoundarySpec("ellipsoid", _ELLIPSOID_AXES, 0.05),
    ),
    slots=(
        (0.0, 0.0, -_ELLIPSOID_AXES[2]),
        (0.0, 0.0, _SPHERE_RADIUS),
        (0.0, 0.0, _ELLIPSOID_AXES[2]),
        (0.0, 0.0, -_SPHERE_RADIUS),
    ),
    slot_tolerance=(0.1, 0.1, 0.1),
    attitude_tolerance=(0.1, 0.1, 0.1),
    duration=60.0,
    tags=("paper", "nominal"),
)

_PIPELINE = Scenario(
    name="pipeline-inspection",
    description=(
        "The paper's motivating task [A 1]: three vehicles hold slots on parallel lines "
        "around a pipeline (a cylinder-like band approximated here by one spherical "
        "boundary that moves along the pipe) while the reference advances along it."
    ),
    vehicle="odin",
    initial_positions=((0.0, -1.5, -1.0), (-0.5, 0.0, -2.0), (0.0, 1.5, -1.0)),
    reference_start=(0.0, 0.0, 0.0),
    reference_velocity=(0.1, 0.0, 0.0),
    boundaries=(BoundarySpec("sphere", (1.0,), 0.05),),
    slots=((0.0, -1.0, 0.0), (0.0, 0.0, -1.0), (0.0, 1.0, 0.0)),
    duration=60.0,
    tags=("application",),
)

# Obstacles on the transit paths of ismail2012 (absolute NED; validated against the slots):
# a pile (vertical cylinder) that vehicles 0 and 1 pass on their way to the slot line, a
# sphere on vehicle 0's path, and a small sphere that crosses the formation between the
# slots at z = -0.5 and z = 0.5 (it is at the reference's north position at t = 20 s).
_ISMAIL2012_OBSTACLES = (
    ObstacleSpec("cylinder", 0.1, (1.45, -0.5, 0.0)),
    ObstacleSpec("sphere", 0.12, (1.5, -0.45, -1.3)),
    ObstacleSpec("sphere", 0.08, (1.45, -2.0, 0.0), (0.05, 0.1, 0.0)),
)
# Pipeline supports: pairs of piles either side of the pipe every 1.5 m along it, 1.6 m
# from its axis (0.6 m outside the lateral slots).
_PIPELINE_SUPPORTS = tuple(
    ObstacleSpec("cylinder", 0.15, (x, side * 1.6, 0.0)) for x in (1.0, 2.5, 4.0, 5.5) for side in (-1.0, 1.0)
)

SCENARIOS: dict[str, Scenario] = {
    "ismail2012": _ISMAIL2012,
    "ismail2012-mismatch": _ISMAIL2012.with_overrides(
        name="ismail2012-mismatch", model_mismatch=0.3, adaptation_gain=0.5,
        tags=("paper", "disturbed"),
    ),
    "ismail2012-current": _ISMAIL2012.with_overrides(
        name="ismail2012-current", current="sinusoid", tags=("paper", "disturbed")
    ),
    "ismail2012-saturation": _ISMAIL2012.with_overrides(
        name="ismail2012-saturation", saturation=True, max_thrust=10.0, tags=("paper", "disturbed")
    ),
    "ismail2012-noise": _ISMAIL2012.with_overrides(
        name="ismail2012-noise", sensor_noise=1.0, tags=("paper", "disturbed")
    ),
    "ismail2012-disturbed": _ISMAIL2012.with_overrides(
        name="ismail2012-disturbed", model_mismatch=0.3, adaptation_gain=0.5,
        current="sinusoid+gauss-markov", saturation=True, max_thrust=25.0, sensor_noise=1.0,
        initial_position_noise=0.1, tags=("paper", "disturbed", "training"),
    ),
    "ismail2012-randomized": _ISMAIL2012.with_overrides(
        name="ismail2012-randomized", model_mismatch=0.3, adaptation_gain=0.5,
        current="sinusoid+gauss-markov", saturation=True, max_thrust=25.0, sensor_noise=1.0,
        initial_position_noise=0.1,
        plant_randomization={"mass": 0.1, "added_mass": 0.2, "damping": 0.3, "buoyancy": 0.01},
        tags=("paper", "disturbed", "domain-randomization"),
    ),
    # [A 30]-[A 31]: the target region (boundaries and slots) grows by 25 % between 10 and
    # 20 s (s = 0.8), holds, and shrinks back between 35 and 45 s, while the reference moves.
    "ismail2012-scaling": _ISMAIL2012.with_overrides(
        name="ismail2012-scaling",
        region_scaling=((10.0, (1.0, 1.0, 1.0)), (20.0, (0.8, 0.8, 0.8)), (35.0, (0.8, 0.8, 0.8)),
                        (45.0, (1.0, 1.0, 1.0))),
        tags=("paper", "scaling"),
    ),
    "pipeline-inspection": _PIPELINE,
    "ismail2012-obstacles": _ISMAIL2012.with_overrides(
        name="ismail2012-obstacles", obstacles=_ISMAIL2012_OBSTACLES, tags=("paper", "obstacles"),
        description="ismail2012 with a pile and a sphere on the transit paths of vehicles 0 and 1 and a "
        "small sphere crossing the formation between the middle slots at t = 20 s (nominal otherwise)",
    ),
    # ismail2012-obstacles is nominal (one distinct episode for any seed). This one varies
    # per episode: the starts (0.1 m jitter, drawn again until no vehicle is within the
    # default safety margin 0.1 m of contact: the filter's guarantee assumes a start inside
    # its safe set), the controller's nominal model (30 % mismatch), sensor noise, with
    # the thrusters saturating at 25 N: ismail2012-disturbed without its current, because
    # under any current the adaptive law itself does not settle within settle_tolerance
    # (success 19/32 with the Gauss-Markov current on tuning episodes of ismail2012, seeds
    # 1,000+, no obstacle and no filter; 0/32 with the sinusoid, with obstacles, with and
    # without the filter).
    "ismail2012-obstacles-disturbed": _ISMAIL2012.with_overrides(
        name="ismail2012-obstacles-disturbed", obstacles=_ISMAIL2012_OBSTACLES,
        model_mismatch=0.3, adaptation_gain=0.5, saturation=True, max_thrust=25.0, sensor_noise=1.0,
        initial_position_noise=0.1, start_clearance=0.1, tags=("paper", "obstacles", "disturbed"),
        description="ismail2012-obstacles with the disturbances of ismail2012-disturbed except the current "
        "(start jitter drawn clear of contact by 0.1 m, model mismatch, sensor noise, saturation)",
    ),
    "pipeline-inspection-supports": _PIPELINE.with_overrides(
        name="pipeline-inspection-supports", obstacles=_PIPELINE_SUPPORTS, tags=("application", "obstacles"),
        description="pipeline-inspection with pairs of piles either side of the pipe every 1.5 m, "
        "0.6 m outside the lateral slots",
    ),
}  # fmt: skip


#: The systems of the registry: the multi-AUV team (:data:`SCENARIOS`, :class:`Scenario`) and the
#: vehicle-manipulator (:data:`~.uvms_registry.UVMS_SCENARIO_TABLE`, :class:`~.uvms_scenarios.UVMSScenario`).
SYSTEMS: tuple[str, ...] = ("multi-auv", "uvms")


def list_scenarios(system: str | None = None) -> list[str]:
    """Names of the registered scenarios, sorted: of every system, or of ``system`` (:data:`SYSTEMS`)."""
    if system is not None and system not in SYSTEMS:
        raise ValueError(f"list_scenarios: unknown system {system!r}; expected one of {list(SYSTEMS)}")
    names = [] if system == "uvms" else list(SCENARIOS)
    if system != "multi-auv":
        names += list(UVMS_SCENARIO_TABLE)
    return sorted(names)


def scenario_system(scenario: str | Scenario | UVMSScenario) -> str:
    """The system (:data:`SYSTEMS`) of a scenario or a registered name; ``ValueError`` listing the
    known names for anything else."""
    if isinstance(scenario, Scenario) or (isinstance(scenario, str) and scenario in SCENARIOS):
        return "multi-auv"
    if isinstance(scenario, UVMSScenario) or (isinstance(scenario, str) and scenario in UVMS_SCENARIO_TABLE):
        return "uvms"
    raise ValueError(f"unknown scenario {scenario!r}; known scenarios: {list_scenarios()}")


def get_scenario(name: str | Scenario | UVMSScenario, /, **overrides: Any) -> Scenario | UVMSScenario:
    """A registered scenario of any system by name, with optional overrides: a multi-AUV
    :class:`Scenario` (overrides of its fields) or a :class:`~.uvms_scenarios.UVMSScenario` (the keys of
    :mod:`.uvms_registry`). A built scenario is returned as it is, or, with overrides, as a copy
    with those fields replaced.

    Raises ``ValueError`` listing the known names for an unknown name, and
    :class:`~shoal.envs.physics.validation.UnknownKeywordError` (a ``TypeError`` that is
    also a ``ValueError``) listing the valid fields or keys for an unknown override.
    """
    if isinstance(name, Scenario):
        return name.with_overrides(**overrides) if overrides else name
    if isinstance(name, UVMSScenario):
        if not overrides:
            return name
        valid = [f.name for f in dataclasses.fields(UVMSScenario)]
        reject_unknown(f"get_scenario({name.name!r})", overrides, valid, what="fields")
        return dataclasses.replace(name, **overrides)
    system = scenario_system(name)
    if system == "uvms":
        return build_uvms_scenario(name, overrides)
    return SCENARIOS[name].with_overrides(**overrides) if overrides else SCENARIOS[name]


#: Per system: its scenario type, what it is called, and the entry points that take its scenarios.
_CONSUMERS: dict[str, tuple[type, str, str]] = {
    "multi-auv": (Scenario, "multi-AUV", "shoal/UnionBoundary-v0 or MultiAUVWorld"),
    "uvms": (UVMSScenario, "vehicle-manipulator (uvms)", "shoal/UVMSSubRegion-v0, UVMSWorld or shoal-eval"),
}


def _scenario_for(system: str, name: Any, overrides: dict[str, Any]) -> Any:
    """:func:`get_scenario` for the consumers of ``system``: ``ValueError`` naming the right entry
    point for a scenario of the other system."""
    sc = get_scenario(name, **overrides)
    kind, what, _ = _CONSUMERS[system]
    if not isinstance(sc, kind):
        other = scenario_system(sc)
        raise ValueError(
            f"scenario {sc.name!r} is a {_CONSUMERS[other][1]} scenario, not a {what} one: use "
            f"{_CONSUMERS[other][2]}; {what} scenarios: {list_scenarios(system)}"
        )
    return sc


def auv_scenario(name: str | Scenario, /, **overrides: Any) -> Scenario:
    """:func:`get_scenario` for the multi-AUV consumers (world, envs, rollouts)."""
    return _scenario_for("multi-auv", name, overrides)


def uvms_scenario(name: str | UVMSScenario, /, **overrides: Any) -> UVMSScenario:
    """:func:`get_scenario` for the vehicle-manipulator consumers (``UVMSWorld``, the UVMS envs,
    ``simulate_uvms``)."""
    return _scenario_for("uvms", name, overrides)
