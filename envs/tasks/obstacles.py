"""Obstacles in the water: static and moving spheres and vertical cylinders (pure numpy).

An obstacle is scenario data (:class:`ObstacleSpec`): a ``"sphere"`` of ``radius`` (m)
around ``center``, or a ``"cylinder"`` of ``radius`` around the vertical line through
``center`` (a pile, a riser, a pipeline support; infinite in depth), moving at the
constant ``velocity`` (m/s, NED; zeros for a static one)::

    c(t) = center + velocity * t

All coordinates are absolute NED metres (not offsets from the moving reference).
:func:`obstacle_geometry` gives, for every vehicle and obstacle, the distance from the
vehicle centre to the obstacle surface, the outward unit normal at the nearest surface
point, the distance to the centre (point or axis; the radius of curvature of the level
set used by the barrier) and the axes the distance is measured in. A vehicle of hull
radius ``r`` collides with an obstacle when that surface distance is below ``r``
(``r = safety_distance / 2``: the safety distance is a centre-to-centre hull diameter).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numpy.typing import NDArray

from .field_types import check_field_types, tuple_lists

Array = NDArray[np.float64]

Vec3 = tuple[float, float, float]

OBSTACLE_SHAPES = ("sphere", "cylinder")


@dataclass(frozen=True)
class ObstacleSpec:
    """One obstacle (module docstring): ``shape``, ``radius`` (m), ``center`` (m, NED,
    at ``t = 0``; for a cylinder any point of its axis) and ``velocity`` (m/s, NED)."""

    shape: str
    radius: float
    center: Vec3
    velocity: Vec3 = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if self.shape not in OBSTACLE_SHAPES:
            raise ValueError(f"obstacle.shape: expected one of {OBSTACLE_SHAPES}, got {self.shape!r}")
        tuple_lists(self)
        check_field_types(self, owner="obstacle")  # finite real numbers (not booleans or strings), three per vector
        if not self.radius > 0:
            raise ValueError(f"obstacle.radius: must be positive and finite, got {self.radius}")
        if self.shape == "cylinder" and self.velocity[2] != 0:
            raise ValueError("obstacle.velocity: a vertical cylinder moves horizontally (velocity[2] must be 0)")


class ObstacleGeometry(NamedTuple):
    """Vehicle-obstacle geometry, batched ``(B, N, M, ...)``.

    ``distance``: centre-to-surface distance (m, negative inside); ``normal (..., 3)``:
    outward unit normal at the nearest surface point (NED); ``radius_of_curvature``:
    distance from the vehicle to the obstacle's centre point or axis (m);
    ``axes (M, 3)``: 1 for the NED axes the distance is measured in (a cylinder: north,
    east); ``velocity (M, 3)``: the obstacles' velocities (m/s)."""

    distance: Array
    normal: Array
    radius_of_curvature: Array
    axes: Array
    velocity: Array

    @property
    def offset(self) -> Array:
        """Offset from each vehicle centre to the nearest surface point ``(B, N, M, 3)`` (m)."""
        return -self.normal * self.distance[..., None]


class Obstacles:
    """Batched evaluation of a scenario's obstacles (``M`` of them)."""

    def __init__(self, specs: tuple[ObstacleSpec, ...]) -> None:
        self.specs = tuple(specs)
        self.n = len(self.specs)
        self.centers = np.array([s.center for s in self.specs], dtype=float).reshape(self.n, 3)
        self.velocities = np.array([s.velocity for s in self.specs], dtype=float).reshape(self.n, 3)
        self.radii = np.array([s.radius for s in self.specs], dtype=float)
        self.axes = np.array([[1.0, 1.0, 0.0 if s.shape == "cylinder" else 1.0] for s in self.specs]).reshape(
            self.n, 3
        )

    def centres_at(self, t: Array) -> Array:
        """Obstacle centres ``(B, M, 3)`` at times ``t (B,)`` (s)."""
        t = np.asarray(t, dtype=float).reshape(-1)
        return self.centers[None] + self.velocities[None] * t[:, None, None]

    def geometry(self, positions: Array, t: Array) -> ObstacleGeometry:
        """:class:`ObstacleGeometry` of vehicles at ``positions (B, N, 3)`` at ``t (B,)``."""
        centres = self.centres_at(t)  # (B, M, 3)
        rel = (positions[:, :, None, :] - centres[:, None, :, :]) * self.axes  # (B, N, M, 3)
        rho = np.sqrt(np.einsum("...i,...i->...", rel, rel))
        safe = np.maximum(rho, 1e-12)
        normal = rel / safe[..., None]
        normal = np.where((rho > 1e-12)[..., None], normal, np.array([1.0, 0.0, 0.0]))
        return ObstacleGeometry(rho - self.radii, normal, safe, self.axes, self.velocities)


def check_obstacles(
    specs: tuple[ObstacleSpec, ...],
    clearance: float,
    slot_paths: Array,
    times: Array,
    initial_positions: Array,
) -> None:
    """``ValueError`` naming the obstacle when a slot comes within ``clearance`` (m) of
    its surface at one of ``times (T,)`` (``slot_paths (T, N, 3)``: slot positions, m,
    NED), or when a vehicle starts that close."""
    if not specs:
        return
    obs = Obstacles(specs)
    d_slot = obs.geometry(slot_paths, times).distance  # (T, N, M)
    d_init = obs.geometry(initial_positions[None], np.zeros(1)).distance[0]  # (N, M)
    for m in range(obs.n):
        bad = np.argwhere(d_slot[:, :, m] < clearance)
        if bad.size:
            k, j = (int(x) for x in bad[0])
            raise ValueError(
                f"scenario.obstacles[{m}]: slot {j} is inside the obstacle (or within the hull radius "
                f"{clearance:g} m of it) at t = {times[k]:g} s"
            )
        bad_start = np.flatnonzero(d_init[:, m] < clearance)
        if bad_start.size:
            raise ValueError(
                f"scenario.obstacles[{m}]: vehicle {int(bad_start[0])} starts inside the obstacle "
                f"(or within the hull radius {clearance:g} m of it)"
            )


def outline(spec: ObstacleSpec, t: float, axes: tuple[int, int], depth: tuple[float, float]) -> Array:
    """Points ``(K, 2)`` of the obstacle's outline at time ``t`` (s) projected on the NED
    ``axes`` (e.g. ``(0, 1)`` north-east): a circle for a sphere and for a cylinder seen
    from above, a vertical band over ``depth = (z_min, z_max)`` for a cylinder seen from
    the side (for plots and renders)."""
    c = np.asarray(spec.center, dtype=float) + np.asarray(spec.velocity, dtype=float) * t
    i, j = axes
    s = np.linspace(0.0, 2.0 * np.pi, 73)
    if spec.shape == "sphere" or 2 not in axes:
        return np.stack([c[i] + spec.radius * np.cos(s), c[j] + spec.radius * np.sin(s)], axis=1)
    h = i if j == 2 else j  # the horizontal axis of the side view
    lo, hi = depth
    xs = np.array([c[h] - spec.radius, c[h] + spec.radius, c[h] + spec.radius, c[h] - spec.radius, c[h] - spec.radius])
    zs = np.array([lo, lo, hi, hi, lo])
    return np.stack([xs, zs] if j == 2 else [zs, xs], axis=1)
