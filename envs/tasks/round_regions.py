"""Round region primitives: :class:`Sphere` [A 32], :class:`Ellipsoid` [A 34],
:class:`Cylinder` (a capsule about a path segment, pipeline inspection [A 1]) and
:class:`PlanarCircle` (a disc in a coordinate plane, the end-effector region [B 90])."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from .region_base import (
    _EYE3,
    Region,
    _array,
    _as_tuple,
    _axes_pair,
    _const_matrix,
    _flag,
    _positive,
    check_offset,
)


@dataclass(frozen=True)
class Sphere(Region):
    """Ball of radius ``radius`` (m) about the reference point [A 32].

    raw: ``f = |d|^2 - r^2`` (m^2); normalized: ``f = (|d|^2 - r^2) / (2 r)`` (m),
    which equals the signed distance to the sphere to first order.
    """

    radius: float
    normalized: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius", _positive("Sphere", "radius", self.radius))
        object.__setattr__(self, "normalized", _flag("Sphere", "normalized", self.normalized))

    @cached_property
    def _scale(self) -> float:
        return 1.0 / (2.0 * self.radius) if self.normalized else 1.0

    def value(self, d: np.ndarray) -> np.ndarray:
        d = check_offset(d)
        return self._scale * (np.einsum("...i,...i->...", d, d) - self.radius**2)

    def grad(self, d: np.ndarray) -> np.ndarray:
        return 2.0 * self._scale * check_offset(d)

    def value_and_grad(self, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        d = check_offset(d)
        return self._scale * (np.einsum("...i,...i->...", d, d) - self.radius**2), 2.0 * self._scale * d

    def hessian(self, d: np.ndarray) -> np.ndarray:
        d = check_offset(d)
        return _const_matrix(2.0 * self._scale * _EYE3, d.shape[:-1])

    def quadratic_form(self) -> tuple[np.ndarray, float, float]:
        """``(w, c, s)`` with ``f = s (sum_i w_i d_i^2 - c)``: ``((1, 1, 1), r^2, scale)``."""
        return np.ones(3), self.radius**2, self._scale


@dataclass(frozen=True)
class Ellipsoid(Region):
    """Axis-aligned ellipsoid with semi-axes ``(a, b, c)`` (m) [A 34].

    ``q = sum_k (d_k / a_k)^2``; raw ``f = q - 1`` (dimensionless); normalized
    ``f = (q - 1) * min(a) / 2`` (m; exact signed distance to first order on the
    smallest axis, gradient norm in ``[1, max(a)/min(a)]`` on the surface).
    """

    semi_axes: tuple[float, float, float]
    normalized: bool = True

    def __post_init__(self) -> None:
        a = _array("Ellipsoid", "semi_axes", self.semi_axes, (3,))
        if np.any(a <= 0):
            raise ValueError(f"Ellipsoid.semi_axes must all be > 0; got {self.semi_axes!r}")
        object.__setattr__(self, "semi_axes", _as_tuple(a))
        object.__setattr__(self, "normalized", _flag("Ellipsoid", "normalized", self.normalized))

    @cached_property
    def _inv_a2(self) -> np.ndarray:
        return 1.0 / np.asarray(self.semi_axes) ** 2

    @cached_property
    def _scale(self) -> float:
        return min(self.semi_axes) / 2.0 if self.normalized else 1.0

    def value(self, d: np.ndarray) -> np.ndarray:
        d = check_offset(d)
        return self._scale * (np.einsum("...i,...i->...", d * self._inv_a2, d) - 1.0)

    def grad(self, d: np.ndarray) -> np.ndarray:
        return 2.0 * self._scale * self._inv_a2 * check_offset(d)

    def hessian(self, d: np.ndarray) -> np.ndarray:
        d = check_offset(d)
        return _const_matrix(np.diag(2.0 * self._scale * self._inv_a2), d.shape[:-1])

    def quadratic_form(self) -> tuple[np.ndarray, float, float]:
        """``(w, c, s)`` with ``f = s (sum_i w_i d_i^2 - c)``: ``(1 / a^2, 1, scale)``."""
        return self._inv_a2.copy(), 1.0, self._scale


@dataclass(frozen=True)
class Cylinder(Region):
    """Capsule of radius ``radius`` (m) about the segment ``start -> end``.

    ``start``, ``end`` are offsets (m) from the reference point. With the projection
    parameter ``t = clip((d - start) . u / |u|^2, 0, 1)``, ``u = end - start``, the
    exact distance to the segment is ``dist = |d - start - t u|``. Normalized
    ``f = (dist^2 - r^2) / (2 r)`` (m), raw ``f = dist^2 - r^2`` (m^2): a cylinder about
    a path (pipeline inspection [A 1]) with hemispherical caps.

    The gradient ``2 s (d - p)`` (``s`` the scale, ``p`` the nearest point) is
    continuous. The Hessian is piecewise: ``2 s (I - u u^T / |u|^2)`` where the
    projection falls strictly inside the segment (``0 < t < 1``), ``2 s I`` beyond the
    ends (where ``t`` is clamped); it jumps across the planes ``t = 0`` and ``t = 1``.
    """

    start: tuple[float, float, float]
    end: tuple[float, float, float]
    radius: float
    normalized: bool = True

    def __post_init__(self) -> None:
        a = _array("Cylinder", "start", self.start, (3,))
        b = _array("Cylinder", "end", self.end, (3,))
        if np.linalg.norm(b - a) < 1e-12:
            raise ValueError("Cylinder.end must differ from Cylinder.start")
        object.__setattr__(self, "start", _as_tuple(a))
        object.__setattr__(self, "end", _as_tuple(b))
        object.__setattr__(self, "radius", _positive("Cylinder", "radius", self.radius))
        object.__setattr__(self, "normalized", _flag("Cylinder", "normalized", self.normalized))

    @cached_property
    def _geom(self) -> tuple[np.ndarray, np.ndarray, float]:
        a = np.asarray(self.start)
        u = np.asarray(self.end) - a
        return a, u, float(u @ u)

    @cached_property
    def _scale(self) -> float:
        return 1.0 / (2.0 * self.radius) if self.normalized else 1.0

    def axial_parameter(self, d: np.ndarray) -> np.ndarray:
        """Unclamped projection parameter ``(d - start) . u / |u|^2`` ``(...)``.

        0 at ``start``, 1 at ``end`` (progress along a pipeline).
        """
        a, u, uu = self._geom
        return (check_offset(d) - a) @ u / uu

    def _residual(self, d: np.ndarray) -> np.ndarray:
        a, u, _ = self._geom
        t = np.clip(self.axial_parameter(d), 0.0, 1.0)
        return check_offset(d) - a - t[..., None] * u

    def value(self, d: np.ndarray) -> np.ndarray:
        w = self._residual(d)
        return self._scale * (np.sum(w * w, axis=-1) - self.radius**2)

    def grad(self, d: np.ndarray) -> np.ndarray:
        return 2.0 * self._scale * self._residual(d)

    def hessian(self, d: np.ndarray) -> np.ndarray:
        _, u, uu = self._geom
        t = self.axial_parameter(d)
        interior = ((t > 0.0) & (t < 1.0)).astype(float)
        h = _EYE3 - interior[..., None, None] * (np.outer(u, u) / uu)
        return 2.0 * self._scale * h


@dataclass(frozen=True)
class PlanarCircle(Region):
    """Disc of radius ``radius`` (m) in the plane of two coordinate axes [B 90].

    ``plane_axes = (i, j)``, default ``(0, 2)``: the x-z plane, in which the UVMS arm
    moves. The third coordinate is ignored (the region is an infinite cylinder
    across the plane). Normalized ``f = (d_i^2 + d_j^2 - r^2) / (2 r)`` (m), raw
    ``f = d_i^2 + d_j^2 - r^2`` (m^2).
    """

    radius: float
    plane_axes: tuple[int, int] = (0, 2)
    normalized: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "radius", _positive("PlanarCircle", "radius", self.radius))
        axes = _axes_pair("PlanarCircle", "plane_axes", self.plane_axes)
        object.__setattr__(self, "plane_axes", axes)
        object.__setattr__(self, "normalized", _flag("PlanarCircle", "normalized", self.normalized))

    @cached_property
    def _mask(self) -> np.ndarray:
        m = np.zeros(3)
        m[list(self.plane_axes)] = 1.0
        return m

    @cached_property
    def _scale(self) -> float:
        return 1.0 / (2.0 * self.radius) if self.normalized else 1.0

    def value(self, d: np.ndarray) -> np.ndarray:
        d = check_offset(d)
        return self._scale * (np.sum(d * d * self._mask, axis=-1) - self.radius**2)

    def grad(self, d: np.ndarray) -> np.ndarray:
        return 2.0 * self._scale * self._mask * check_offset(d)

    def hessian(self, d: np.ndarray) -> np.ndarray:
        d = check_offset(d)
        return _const_matrix(np.diag(2.0 * self._scale * self._mask), d.shape[:-1])

    def quadratic_form(self) -> tuple[np.ndarray, float, float]:
        """``(w, c, s)`` with ``f = s (sum_i w_i d_i^2 - c)``: ``(plane mask, r^2, scale)``."""
        return self._mask.copy(), self.radius**2, self._scale
