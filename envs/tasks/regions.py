"""Region primitives: smooth functions whose sub-level set ``f(d) <= 0`` is a region.

Conventions (``MATH.md`` section 3):

* ``d`` is a position offset of shape ``(..., 3)`` in metres from the region's
  reference point, in the inertial NED frame. The caller subtracts the moving
  reference ``eta_d(t)`` [A 4]; leading batch axes are arbitrary.
* ``value(d) <= 0`` means inside the region [A 4]. ``grad(d)`` ``(..., 3)`` and
  ``hessian(d)`` ``(..., 3, 3)`` are the analytic derivatives with respect to ``d``.
* ``normalized=True`` (default) makes a function distance-like near its surface:
  the value is in metres and the gradient norm is about 1 at the surface, as
  ``MATH.md`` section 7 recommends (the printed gains are unusable with the raw forms).
  ``normalized=False`` gives the paper's raw form (units of m^2 or dimensionless).
* ``components(d)`` returns the region as a vector inequality ``f_c(d) <= 0`` for
  every component ``c``: shapes ``(..., m)``, ``(..., m, 3)``, ``(..., m, 3, 3)``.
  Scalar regions have ``m = 1``; a :class:`Box` has ``m = 3`` (one band per axis).
  Potentials sum ``max(0, f_c)^2`` over the components.

Parameters are validated once, in ``__post_init__``; the per-call methods only
check that the last axis has size 3.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

__all__ = [
    "Box",
    "Complement",
    "Cylinder",
    "Ellipsoid",
    "HalfSpace",
    "PlanarCircle",
    "Region",
    "Slab",
    "Sphere",
    "band_terms",
    "check_offset",
]

_EYE3 = np.eye(3)
# _AXIS_OUTER[k] = e_k e_k^T, the Hessian pattern of a function of d_k alone.
_AXIS_OUTER = np.einsum("ki,kj->kij", _EYE3, _EYE3)


# --------------------------------------------------------------------------- validation


def _real(owner: str, name: str, x: Any) -> float:
    try:
        v = float(x)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{owner}.{name} must be a real number; got {x!r}") from exc
    if not np.isfinite(v):
        raise ValueError(f"{owner}.{name} must be finite; got {x!r}")
    return v


def _positive(owner: str, name: str, x: Any) -> float:
    v = _real(owner, name, x)
    if v <= 0.0:
        raise ValueError(f"{owner}.{name} must be > 0; got {x!r}")
    return v


def _flag(owner: str, name: str, x: Any) -> bool:
    if not isinstance(x, (bool, np.bool_)):
        raise ValueError(f"{owner}.{name} must be a bool; got {x!r}")
    return bool(x)


def _array(owner: str, name: str, x: Any, shape: tuple[int | None, ...]) -> np.ndarray:
    """Finite float array with the given shape (``None`` = any size >= 1)."""
    try:
        a = np.array(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{owner}.{name} must be a numeric array; got {x!r}") from exc
    ok = a.ndim == len(shape) and all((s is None and n >= 1) or n == s for n, s in zip(a.shape, shape, strict=False))
    if not ok:
        want = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
        raise ValueError(f"{owner}.{name} must have shape {want}; got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{owner}.{name} must be finite; got {x!r}")
    return a


def _as_tuple(a: np.ndarray) -> Any:
    """Nested tuples of Python floats (hashable, serialisable dataclass fields)."""
    if a.ndim == 0:
        return float(a)
    return tuple(_as_tuple(row) for row in a)


def _axes_pair(owner: str, name: str, x: Any) -> tuple[int, int]:
    try:
        i, j = (int(v) for v in x)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{owner}.{name} must be two axis indices; got {x!r}") from exc
    if i == j or not {i, j} <= {0, 1, 2}:
        raise ValueError(f"{owner}.{name} must be two distinct axes in {{0, 1, 2}}; got {x!r}")
    return (i, j)


def check_offset(d: Any, name: str = "d") -> np.ndarray:
    """Return ``d`` as a float array, raising ValueError unless its last axis has size 3."""
    d = np.asarray(d, dtype=float)
    if d.ndim < 1 or d.shape[-1] != 3:
        raise ValueError(f"{name} must have shape (..., 3) (an offset in metres); got shape {d.shape}")
    return d


def _const_matrix(m: np.ndarray, batch: tuple[int, ...]) -> np.ndarray:
    return np.broadcast_to(m, (*batch, *m.shape)).copy()


#: Relative smoothing length of the ``"distance"`` band form (``delta = 0.1 h``).
BAND_DISTANCE_SMOOTHING = 0.1


def band_form(owner: str, name: str, x: Any) -> bool | str:
    """Validate a band form: ``True`` (normalized), ``False`` (raw) or ``"distance"``."""
    if x == "distance":
        return "distance"
    return _flag(owner, name, x)


def band_terms(
    x: np.ndarray, half_widths: np.ndarray, normalized: bool | str = True, second: bool = True
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Per-axis band ``|x_k| <= h_k`` as smooth functions, with derivatives.

    ``f_k = (x_k^2 - h_k^2) / (2 h_k)`` when ``normalized`` is True (metres, slope 1 at
    ``|x_k| = h_k``), ``f_k = x_k^2 - h_k^2`` (m^2) when False, and with
    ``normalized="distance"`` the smoothed distance
    ``f_k = sqrt(x_k^2 + delta^2) - sqrt(h_k^2 + delta^2)``, ``delta = 0.1 h_k``
    (``BAND_DISTANCE_SMOOTHING``): the same zero set, slope ~1 everywhere, so that far
    from the band the potential grows like distance squared, not like distance to the
    fourth (which makes the multiplicative union of [A 17] explode, ``MATH.md`` section 7).
    This is the box of the edge slots [A 36] and of the attitude tolerance [A section 4].

    Args:
        x: offsets ``(..., 3)`` (m, or rad for attitude errors).
        half_widths: ``h`` ``(3,)``, > 0 (not checked here).
        normalized: distance-like form (True) or raw form (False).
        second: also return the second derivative (else ``None`` in its place).

    Returns:
        ``(f, df, d2f)``, each ``(..., 3)``: the value and the first and second
        derivatives of ``f_k`` with respect to ``x_k`` (each ``f_k`` depends on
        ``x_k`` only).
    """
    h = half_widths
    if normalized == "distance":
        delta2 = (BAND_DISTANCE_SMOOTHING * h) ** 2
        s = np.sqrt(x * x + delta2)
        return s - np.sqrt(h * h + delta2), x / s, (delta2 / (s * s * s) if second else None)
    if normalized:
        return (x * x - h * h) / (2.0 * h), x / h, np.broadcast_to(1.0 / h, x.shape).copy()
    return x * x - h * h, 2.0 * x, np.full(x.shape, 2.0)


# --------------------------------------------------------------------------- base class


class Region(ABC):
    """A region ``{d : f(d) <= 0}`` given by a smooth function of the offset ``d``.

    Subclasses implement :meth:`value`, :meth:`grad` and :meth:`hessian`. All methods
    take ``d`` of shape ``(..., 3)`` in metres (NED frame, relative to the region's
    reference point).
    """

    @abstractmethod
    def value(self, d: np.ndarray) -> np.ndarray:
        """Region function ``f(d)`` ``(...)``; ``<= 0`` inside."""

    @abstractmethod
    def grad(self, d: np.ndarray) -> np.ndarray:
        """Gradient ``df/dd`` ``(..., 3)``."""

    @abstractmethod
    def hessian(self, d: np.ndarray) -> np.ndarray:
        """Hessian ``d2f/dd2`` ``(..., 3, 3)``."""

    def value_and_grad(self, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(value(d), grad(d))`` (regions whose two share work override this)."""
        return self.value(d), self.grad(d)

    def components(self, d: np.ndarray, hessian: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """Vector-inequality form ``(f (..., m), grad (..., m, 3), hess (..., m, 3, 3))``.

        Inside iff every component is ``<= 0``. Scalar regions return ``m = 1``. With
        ``hessian=False`` the Hessian is not computed (``None``).
        """
        f, g = self.value(d), self.grad(d)
        h = self.hessian(d)[..., None, :, :] if hessian else None
        return f[..., None], g[..., None, :], h

    def contains(self, d: np.ndarray) -> np.ndarray:
        """Boolean ``(...)``: ``value(d) <= 0``."""
        return self.value(d) <= 0.0


# --------------------------------------------------------------------------- primitives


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


@dataclass(frozen=True)
class Box(Region):
    """Axis-aligned box ``|d_k| <= h_k`` as a vector inequality (``MATH.md`` section 3).

    Per axis ``f_k = (d_k^2 - h_k^2) / (2 h_k)`` (normalized, m) or ``d_k^2 - h_k^2``
    (raw, m^2), see :func:`band_terms`. Use :meth:`values`, :meth:`grads`,
    :meth:`hessians` (or :meth:`components`, which potentials use) for the smooth
    per-axis form: potentials sum ``max(0, f_k)^2`` over ``k``.

    :meth:`value` is the aggregate ``max_k f_k`` (exact inside test); :meth:`grad`
    and :meth:`hessian` are those of the maximising axis (the first on ties), so
    they jump where two axes tie. Avoid the aggregate inside potentials.
    """

    half_widths: tuple[float, float, float]
    normalized: bool = True

    def __post_init__(self) -> None:
        h = _array("Box", "half_widths", self.half_widths, (3,))
        if np.any(h <= 0):
            raise ValueError(f"Box.half_widths must all be > 0; got {self.half_widths!r}")
        object.__setattr__(self, "half_widths", _as_tuple(h))
        object.__setattr__(self, "normalized", _flag("Box", "normalized", self.normalized))

    @cached_property
    def _h(self) -> np.ndarray:
        return np.asarray(self.half_widths)

    def values(self, d: np.ndarray) -> np.ndarray:
        """Per-axis ``f_k`` ``(..., 3)``."""
        return band_terms(check_offset(d), self._h, self.normalized)[0]

    def grads(self, d: np.ndarray) -> np.ndarray:
        """``(..., 3, 3)``; row ``k`` is ``grad f_k`` (diagonal matrix)."""
        df = band_terms(check_offset(d), self._h, self.normalized)[1]
        return df[..., :, None] * _EYE3

    def hessians(self, d: np.ndarray) -> np.ndarray:
        """``(..., 3, 3, 3)``; entry ``k`` is the Hessian of ``f_k`` (``d2f_k e_k e_k^T``)."""
        d2f = band_terms(check_offset(d), self._h, self.normalized)[2]
        return d2f[..., :, None, None] * _AXIS_OUTER

    def components(self, d: np.ndarray, hessian: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        f, df, d2f = band_terms(check_offset(d), self._h, self.normalized)
        return f, df[..., :, None] * _EYE3, (d2f[..., :, None, None] * _AXIS_OUTER if hessian else None)

    def _argmax(self, d: np.ndarray) -> np.ndarray:
        return np.argmax(self.values(d), axis=-1)[..., None]

    def value(self, d: np.ndarray) -> np.ndarray:
        return np.max(self.values(d), axis=-1)

    def grad(self, d: np.ndarray) -> np.ndarray:
        k = self._argmax(d)
        return np.take_along_axis(self.grads(d), k[..., None], axis=-2)[..., 0, :]

    def hessian(self, d: np.ndarray) -> np.ndarray:
        k = self._argmax(d)
        return np.take_along_axis(self.hessians(d), k[..., None, None], axis=-3)[..., 0, :, :]


def _unit(owner: str, name: str, x: Any) -> np.ndarray:
    n = _array(owner, name, x, (3,))
    norm = float(np.linalg.norm(n))
    if norm < 1e-12:
        raise ValueError(f"{owner}.{name} must be a non-zero vector; got {x!r}")
    return n / norm


@dataclass(frozen=True)
class HalfSpace(Region):
    """Half-space ``n . d <= offset``: ``f = n . d - offset`` (m; ``MATH.md`` section 3).

    ``normal`` (unit vector after ``__post_init__``) points out of the region;
    ``offset`` (m) is the signed distance of the plane from the reference point
    along ``normal``. Example, deeper than 1 m in NED (z down): ``normal=(0, 0, -1)``,
    ``offset=-1``. The function is already a signed distance, so ``normalized`` has
    no effect (kept for a uniform interface).
    """

    normal: tuple[float, float, float]
    offset: float = 0.0
    normalized: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "normal", _as_tuple(_unit("HalfSpace", "normal", self.normal)))
        object.__setattr__(self, "offset", _real("HalfSpace", "offset", self.offset))
        object.__setattr__(self, "normalized", _flag("HalfSpace", "normalized", self.normalized))

    @cached_property
    def _n(self) -> np.ndarray:
        return np.asarray(self.normal)

    def value(self, d: np.ndarray) -> np.ndarray:
        return check_offset(d) @ self._n - self.offset

    def grad(self, d: np.ndarray) -> np.ndarray:
        d = check_offset(d)
        return np.broadcast_to(self._n, d.shape).copy()

    def hessian(self, d: np.ndarray) -> np.ndarray:
        d = check_offset(d)
        return np.zeros((*d.shape, 3))


@dataclass(frozen=True)
class Slab(Region):
    """Thickened plane ``lower <= n . d <= upper`` (m), e.g. a depth band (``MATH.md`` s. 3).

    With ``s = n . d``, ``mid = (lower + upper) / 2``, ``half = (upper - lower) / 2``:
    normalized ``f = ((s - mid)^2 - half^2) / (2 half)`` (m), raw
    ``f = (s - mid)^2 - half^2`` (m^2). ``normal`` is normalised in ``__post_init__``.
    """

    normal: tuple[float, float, float]
    lower: float
    upper: float
    normalized: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "normal", _as_tuple(_unit("Slab", "normal", self.normal)))
        lo = _real("Slab", "lower", self.lower)
        hi = _real("Slab", "upper", self.upper)
        if not hi > lo:
            raise ValueError(f"Slab.upper must be > Slab.lower; got lower={lo}, upper={hi}")
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)
        object.__setattr__(self, "normalized", _flag("Slab", "normalized", self.normalized))

    @cached_property
    def _n(self) -> np.ndarray:
        return np.asarray(self.normal)

    @cached_property
    def _mid_half(self) -> tuple[float, float]:
        return 0.5 * (self.lower + self.upper), 0.5 * (self.upper - self.lower)

    @cached_property
    def _scale(self) -> float:
        return 1.0 / (2.0 * self._mid_half[1]) if self.normalized else 1.0

    def _s(self, d: np.ndarray) -> np.ndarray:
        return check_offset(d) @ self._n - self._mid_half[0]

    def value(self, d: np.ndarray) -> np.ndarray:
        s = self._s(d)
        return self._scale * (s * s - self._mid_half[1] ** 2)

    def grad(self, d: np.ndarray) -> np.ndarray:
        return (2.0 * self._scale * self._s(d))[..., None] * self._n

    def hessian(self, d: np.ndarray) -> np.ndarray:
        d = check_offset(d)
        return _const_matrix(2.0 * self._scale * np.outer(self._n, self._n), d.shape[:-1])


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


@dataclass(frozen=True)
class Complement(Region):
    """Closure of the outside of ``region``: ``f = -region.value(d)``.

    Inside the complement iff ``region.value(d) >= 0``: the inner sub-region
    ``f_IN >= 0`` of [A 5] is ``Complement(inner ball)``, so a thin shell is "inside
    the outer ball AND inside the complement of the inner ball". For a :class:`Box`
    the complement is scalar (``-max_k f_k``), not per-axis.
    """

    region: Region

    def __post_init__(self) -> None:
        if not isinstance(self.region, Region):
            raise ValueError(f"Complement.region must be a Region; got {self.region!r}")

    @property
    def normalized(self) -> bool:
        """Inherited from the wrapped region."""
        return bool(getattr(self.region, "normalized", True))

    def value(self, d: np.ndarray) -> np.ndarray:
        return -self.region.value(d)

    def grad(self, d: np.ndarray) -> np.ndarray:
        return -self.region.grad(d)

    def hessian(self, d: np.ndarray) -> np.ndarray:
        return -self.region.hessian(d)
