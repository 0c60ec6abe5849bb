"""Flat-sided region primitives: :class:`Box` (one band per axis), :class:`HalfSpace`
and :class:`Slab` (a depth band)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from .bands import band_terms
from .region_base import (
    _AXIS_OUTER,
    _EYE3,
    Region,
    _array,
    _as_tuple,
    _const_matrix,
    _flag,
    _real,
    check_offset,
)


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
    with np.errstate(over="ignore"):
        norm = float(np.linalg.norm(n))
    if not np.isfinite(norm):  # (1e308, 1e308, 0): the norm overflows, and n / inf would be 0
        n = n / np.max(np.abs(n))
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
        if not np.isfinite(hi - lo):  # the half-width would be inf and every value NaN
            raise ValueError(f"Slab: upper - lower overflows; got lower={lo}, upper={hi}")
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
