"""The scenario data type: :class:`Scenario` (frozen, validated, serialisable), its
:class:`BoundarySpec` entries, the gain profiles and the parsing of ``--set`` values.

The named scenarios and the registry (``get_scenario``, ``list_scenarios``) are in
:mod:`.scenarios`, which re-exports everything here.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from ..physics.validation import reject_unknown
from .bands import band_form
from .field_types import check_episode_steps, check_field_types, check_whole_steps, parse_bool, tuple_lists, tupled
from .obstacles import ObstacleSpec
from .potentials import AttitudeRegion, Boundary, EdgeSlots, UnionPotential
from .randomization import PlantRandomization
from .safety_fields import check_safety_fields
from .scaling import ScaleSchedule
from .task import UnionBoundaryTask
from .trajectories import Line

Vec3 = tuple[float, float, float]

#: Gain profiles: region gains ``k_out`` (k_p of [A 7]), ``k_in`` (k_s), ``k_d`` (edge),
#: ``k_att`` (attitude band), ``alpha`` [A 19], ``k_v`` (diagonal of K_v [A 24]),
#: ``adaptation_gain`` (L_d = gain * I [A 25]) and ``max_reference_speed`` (m/s and
#: rad/s, bound on the potential part of the reference velocity; ``inf`` = none) and
#: ``potential_scale`` (``P_0`` of the normalisation ``psi`` in :mod:`.task`; ``inf`` = none).
GAIN_PROFILES: dict[str, dict[str, Any]] = {
    "paper": {
        "k_out": 218.0, "k_in": 15.4, "k_d": 15.4, "k_att": 15.4, "alpha": 1.0,
        "k_v": (2.08, 2.08, 2.08, 1.1, 1.1, 1.1), "adaptation_gain": 0.0,
        "max_reference_speed": math.inf, "potential_scale": math.inf,
    },
    "gentle": {
        "k_out": 0.5, "k_in": 0.5, "k_d": 0.5, "k_att": 0.5, "alpha": 0.2,
        "k_v": (2.08, 2.08, 2.08, 1.1, 1.1, 1.1), "adaptation_gain": 0.0,
        "max_reference_speed": math.inf, "potential_scale": math.inf,
    },
    "tuned": {
        "k_out": 2.0, "k_in": 2.0, "k_d": 2.0, "k_att": 20.0, "alpha": 0.5,
        "k_v": (100.0, 100.0, 100.0, 10.0, 10.0, 10.0), "adaptation_gain": 0.5,
        "max_reference_speed": 0.3, "potential_scale": 1.0,
    },
}  # fmt: skip


@dataclass(frozen=True)
class BoundarySpec:
    """One boundary of the union: ``shape`` ``"sphere"`` (``size = (radius,)``) or
    ``"ellipsoid"`` (``size = semi-axes``), shell ``thickness`` (m) and ``center`` offset
    from the common reference (m)."""

    shape: str
    size: tuple[float, ...]
    thickness: float
    center: Vec3 = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        """Checked when the scenario is built (types, the size's length for the shape, and the
        shell's own checks: positive size, ``0 <= thickness < 2 min(size)``), not first by
        :meth:`Scenario.build_task`."""
        if self.shape not in _SIZE_LENGTHS:
            raise ValueError(f"boundary.shape: expected one of {tuple(_SIZE_LENGTHS)}, got {self.shape!r}")
        tuple_lists(self)
        check_field_types(self, owner="boundary")
        if len(self.size) != _SIZE_LENGTHS[self.shape]:
            what = "a sphere takes one radius" if self.shape == "sphere" else "an ellipsoid takes three semi-axes"
            raise ValueError(f"boundary.size: {what} (m), got {self.size!r}")
        self.build(1.0, 1.0)

    def build(self, k_out: float, k_in: float) -> Boundary:
        if self.shape == "sphere":
            return Boundary.sphere_shell(self.size[0], self.thickness, k_out, k_in)
        return Boundary.ellipsoid_shell(tuple(self.size), self.thickness, k_out, k_in)


#: Numbers in ``BoundarySpec.size`` per shape.
_SIZE_LENGTHS = {"sphere": 1, "ellipsoid": 3}


CURRENTS = ("none", "constant", "sinusoid", "gauss-markov", "sinusoid+gauss-markov")
THRUSTER_FAULTS = ("none", "weakened", "stuck")


@dataclass(frozen=True)
class Scenario:
    """A complete, serialisable configuration of the multi-AUV task.

    Geometry is in NED metres; the target's common reference point ``eta_d(t)`` moves
    on a straight line from ``reference_start`` at ``reference_velocity``; slots and
    boundary centres are offsets from it. Disturbances (all off in the nominal case):
    ``model_mismatch`` (each nominal-model parameter scaled by ``U[1 - m, 1 + m]``, seeded
    per episode), ``current`` (one of ``CURRENTS``; the sinusoid is [B 98]),
    ``saturation`` (forces pass through the thruster allocation and per-thruster limits;
    ``max_thrust`` (N) replaces the vehicle's per-thruster limit when given),
    ``sensor_noise`` (multiplies the standard deviations ``0.02 m``, ``0.01 rad``,
    ``0.02 m/s``, ``0.01 rad/s`` of the measurement the controller sees) and
    ``thruster_fault``; ``plant_randomization`` (:class:`~.randomization.PlantRandomization`
    or ``{"mass": 0.1, ...}``: the *true* plant drawn per environment and episode; ``None``:
    the catalogue vehicle); ``region_scaling`` (knots ``((t, (s_x, s_y, s_z)), ...)`` of a
    :class:`~.scaling.ScaleSchedule`: region and slots scaled by ``S(t)^-1``, [A 30]).
    ``band_form`` is the form of the slot and attitude band
    functions (:func:`~shoal.envs.tasks.regions.band_terms`; ``"distance"`` by default,
    ``True`` for ``MATH.md``'s normalised quadratic, ``False`` for the raw one).

    Safety fields (filter, obstacles, slot assignment, acoustic links; all off by
    default) are described and validated in :mod:`.safety_fields`.
    """

    name: str
    description: str
    vehicle: str = "odin"
    initial_positions: tuple[Vec3, ...] = ()
    initial_euler: tuple[Vec3, ...] | None = None
    reference_start: Vec3 = (0.0, 0.0, 0.0)
    reference_velocity: Vec3 = (0.0, 0.0, 0.0)
    boundaries: tuple[BoundarySpec, ...] = ()
    slots: tuple[Vec3, ...] = ()
    slot_tolerance: Vec3 = (0.1, 0.1, 0.1)
    attitude_tolerance: Vec3 = (0.1, 0.1, 0.1)
    band_form: bool | str = "distance"
    potential_scale: float | None = None
    gains: str = "tuned"
    k_out: float | None = None
    k_in: float | None = None
    k_d: float | None = None
    k_att: float | None = None
    alpha: float | None = None
    k_v: tuple[float, ...] | None = None
    adaptation_gain: float | None = None
    max_reference_speed: float | None = None
    dt: float = 0.05
    n_substeps: int = 1
    duration: float = 60.0
    model_mismatch: float = 0.0
    current: str = "none"
    current_velocity: Vec3 = (0.3, 0.0, 0.0)
    saturation: bool = False
    max_thrust: float | None = None
    sensor_noise: float = 0.0
    thruster_fault: str = "none"
    initial_position_noise: float = 0.0
    start_clearance: float | None = None
    plant_randomization: PlantRandomization | None = None
    region_scaling: tuple[tuple[float, Vec3], ...] | None = None
    settle_tolerance: float = 1e-3
    safety_distance: float = 0.6
    safety_filter: str = "none"
    safety_margin: float = 0.1
    cbf_k1: float = 1.0
    cbf_k2: float = 1.0
    cbf_solver: str = "projection"
    obstacles: tuple[ObstacleSpec, ...] = ()
    slot_assignment: str = "fixed"
    link_rate: float | None = None
    link_latency: float = 0.0
    link_drop: float = 0.0
    link_range: float | None = None
    link_accel_bound: float | None = 0.1
    tags: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        object.__setattr__(self, "plant_randomization", PlantRandomization.coerce(self.plant_randomization))
        check_field_types(self, infinite_ok=("potential_scale", "max_reference_speed", "max_thrust"))
        if self.region_scaling is not None:
            ScaleSchedule(self.region_scaling)  # validates the knots
        n = len(self.initial_positions)
        if n == 0:
            raise ValueError(f"scenario {self.name!r}: initial_positions is empty")
        if len(self.slots) != n:
            raise ValueError(f"scenario {self.name!r}: {len(self.slots)} slots for {n} vehicles")
        if len(set(self.slots)) != n:  # MATH.md section 3: each vehicle has a slot of its own
            raise ValueError(f"scenario.slots: two vehicles share a slot, got {self.slots}")
        if self.initial_euler is not None and len(self.initial_euler) != n:
            raise ValueError(f"scenario {self.name!r}: initial_euler needs one entry per vehicle")
        if not self.boundaries:
            raise ValueError(f"scenario {self.name!r}: at least one boundary is needed")
        if self.gains not in GAIN_PROFILES:
            raise ValueError(
                f"scenario.gains: unknown profile {self.gains!r}; known: {sorted(GAIN_PROFILES)}"
            )
        for name in ("dt", "duration", "settle_tolerance", "safety_distance"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"scenario.{name}: must be positive and finite, got {v}")
        if self.duration < self.dt:
            raise ValueError(f"scenario.duration: must be at least one step dt = {self.dt} s, got {self.duration}")
        check_whole_steps("scenario", self.duration, self.dt, "dt")
        if self.n_substeps < 1:
            raise ValueError(f"scenario.n_substeps: must be >= 1, got {self.n_substeps}")
        check_episode_steps("scenario", self.duration / self.dt * self.n_substeps, "duration / dt * n_substeps")
        if not 0 <= self.model_mismatch < 1:
            raise ValueError(
                f"scenario.model_mismatch: must be in [0, 1), got {self.model_mismatch}"
            )
        if self.current not in CURRENTS:
            raise ValueError(f"scenario.current: unknown {self.current!r}; known: {CURRENTS}")
        if self.thruster_fault not in THRUSTER_FAULTS:
            raise ValueError(
                f"scenario.thruster_fault: unknown {self.thruster_fault!r}; known: {THRUSTER_FAULTS}"
            )
        if self.max_thrust is not None and not (math.isfinite(self.max_thrust) and self.max_thrust > 0):
            raise ValueError(f"scenario.max_thrust: must be positive and finite, got {self.max_thrust}")
        if self.sensor_noise < 0 or self.initial_position_noise < 0:
            raise ValueError("scenario: sensor_noise and initial_position_noise must be >= 0")
        band_form("scenario", "band_form", self.band_form)  # checked here, not first when the world is built
        for name in ("slot_tolerance", "attitude_tolerance"):
            if len(getattr(self, name)) != 3 or not all(math.isfinite(h) and h > 0 for h in getattr(self, name)):
                raise ValueError(f"scenario.{name}: expected three positive half-widths, got {getattr(self, name)}")
        if self.potential_scale is not None and not self.potential_scale > 0:  # also NaN
            raise ValueError(f"scenario.potential_scale: must be > 0 (or null), got {self.potential_scale}")
        g = self.resolved_gains()
        for key in ("k_out", "k_in", "k_d", "k_att", "alpha"):
            if not (math.isfinite(g[key]) and g[key] > 0):
                raise ValueError(f"scenario.{key}: must be positive and finite, got {g[key]}")
        if len(g["k_v"]) != 6 or min(g["k_v"]) <= 0:
            raise ValueError(f"scenario.k_v: expected six positive gains, got {g['k_v']}")
        if g["adaptation_gain"] < 0 or not g["max_reference_speed"] > 0:
            raise ValueError("scenario: adaptation_gain >= 0 and max_reference_speed > 0 needed")
        check_safety_fields(self)

    # ------------------------------------------------------------------ derived
    @property
    def n_vehicles(self) -> int:
        return len(self.initial_positions)

    @property
    def max_steps(self) -> int:
        """Control steps per episode, ``round(duration / dt)``."""
        return round(self.duration / self.dt)

    def resolved_gains(self) -> dict[str, Any]:
        """The gain profile with the scenario's explicit gain fields applied on top."""
        out = dict(GAIN_PROFILES[self.gains])
        for key in out:
            value = getattr(self, key)
            if value is not None:
                out[key] = tuple(value) if key == "k_v" else float(value)
        return out

    def build_task(self) -> UnionBoundaryTask:
        """The union potential with slots and the attitude region of this scenario."""
        g = self.resolved_gains()
        union = UnionPotential(
            boundaries=tuple(b.build(g["k_out"], g["k_in"]) for b in self.boundaries),
            slots=EdgeSlots(
                np.array(self.slots), np.array(self.slot_tolerance), g["k_d"], self.band_form
            ),
            boundary_centers=tuple(tuple(b.center) for b in self.boundaries),
        )
        attitude = AttitudeRegion(g["k_att"], tuple(self.attitude_tolerance), self.band_form)
        scale = None if self.region_scaling is None else ScaleSchedule(self.region_scaling)
        return UnionBoundaryTask(union, attitude, self.resolved_gains()["potential_scale"], scale)

    def build_reference(self) -> Line:
        """The common reference point's straight line ``eta_d1(t)``."""
        return Line(np.array(self.reference_start), np.array(self.reference_velocity))

    # ------------------------------------------------------------------ (de)serialise
    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def to_json(self) -> str:
        return json.dumps(self.to_dict(), sort_keys=True)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> Scenario:
        data = dict(data)
        reject_unknown("Scenario.from_dict()", data, (f.name for f in fields(cls)), what="fields")
        for key, spec in (("boundaries", BoundarySpec), ("obstacles", ObstacleSpec)):
            if key in data:
                if not isinstance(data[key], list | tuple):
                    raise ValueError(f"scenario.{key}: expected a list, got {type(data[key]).__name__}")
                data[key] = tuple(_spec(spec, key, k, b) for k, b in enumerate(data[key]))
        return cls(**{k: (v if k in ("boundaries", "obstacles") else tupled(v)) for k, v in data.items()})

    def with_overrides(self, **overrides: Any) -> Scenario:
        """A validated copy with fields replaced; string values (``--set key=value``) are
        parsed as JSON where that gives the field's type. Unknown keys raise
        :class:`~shoal.envs.physics.validation.UnknownKeywordError` (a ``TypeError`` and a
        ``ValueError``) listing the valid ones."""
        reject_unknown(f"scenario {self.name!r}", overrides, (f.name for f in fields(self)), what="fields")
        parsed = {k: _parse_value(k, v, getattr(self, k)) for k, v in overrides.items()}
        data = self.to_dict()
        data.update(parsed)
        return Scenario.from_dict(data)


def _spec(cls: type, key: str, k: int, value: Any) -> Any:
    """``value`` as a ``cls`` (a dict of its fields, or one already); ``ValueError`` naming
    ``scenario.key[k]`` otherwise."""
    if isinstance(value, cls):
        return value
    if not isinstance(value, dict):
        raise ValueError(f"scenario.{key}[{k}]: expected a mapping of {cls.__name__} fields, got {value!r}")
    try:
        return cls(**tupled(value))
    except (TypeError, ValueError) as exc:
        raise ValueError(f"scenario.{key}[{k}]: {exc}") from None


def _parse_value(key: str, value: Any, current: Any) -> Any:
    if not isinstance(value, str) or isinstance(current, str):
        return value
    if isinstance(current, bool):
        return parse_bool(value, f"scenario.{key}")
    try:
        return json.loads(value)
    except json.JSONDecodeError:
        if current is None or key in (
            "gains", "current", "thruster_fault", "vehicle", "name", "safety_filter", "cbf_solver", "slot_assignment"
        ):  # fmt: skip
            return value
        raise ValueError(f"scenario.{key}: cannot parse {value!r}") from None
