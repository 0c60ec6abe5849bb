"""A boundary's outer/inner pair [A 4]-[A 8] and the per-vehicle edge slots
[A 13]-[A 15], [A 36]: value, gradient and Hessian in the offset ``d`` (m, NED)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from .bands import band_form, band_terms
from .hinges import PotentialTriple, _band_hinge, _region, squared_hinge
from .region_base import Region, _array, _as_tuple, _positive, _real, check_offset
from .round_regions import Ellipsoid, Sphere

# --------------------------------------------------------------------------- boundary


@dataclass(frozen=True)
class Boundary:
    """Thin region boundary: inside ``outer`` and outside ``inner`` [A 4]-[A 8].

    ``f_OUT = outer`` components (``<= 0`` inside the outer region) and
    ``f_IN = inner.value(d)`` (``>= 0`` outside the inner region, where the vehicle
    must be). ``P_o = k_out/2 max(0, f_OUT)^2`` [A 7] (summed over the components of
    a vector-inequality region such as :class:`~.regions.Box`) and
    ``P_s = k_in/2 min(0, f_IN)^2`` [A 8] (the paper prints ``max``; its case split
    is ``min``). ``k_out`` is the paper's ``k_p``, ``k_in`` its ``k_s``. A box as
    ``inner`` uses its scalar aggregate ``max_k f_k``.
    """

    outer: Region
    inner: Region
    k_out: float
    k_in: float

    def __post_init__(self) -> None:
        _region("Boundary", "outer", self.outer)
        _region("Boundary", "inner", self.inner)
        _check_nested(self.outer, self.inner)
        object.__setattr__(self, "k_out", _positive("Boundary", "k_out", self.k_out))
        object.__setattr__(self, "k_in", _positive("Boundary", "k_in", self.k_in))

    @classmethod
    def sphere_shell(
        cls, radius: float, thickness: float, k_out: float, k_in: float, normalized: bool = True
    ) -> Boundary:
        """Spherical shell [A 32]-[A 33]: outer radius ``radius + thickness/2``, inner
        ``radius - thickness/2`` (m); ``0 <= thickness < 2 radius``."""
        r = _positive("Boundary.sphere_shell", "radius", radius)
        t = _thickness("Boundary.sphere_shell", thickness, 2.0 * r)
        return cls(
            Sphere(r + t / 2, normalized=normalized),
            Sphere(r - t / 2, normalized=normalized),
            k_out,
            k_in,
        )

    @classmethod
    def ellipsoid_shell(
        cls,
        semi_axes: Any,
        thickness: float,
        k_out: float,
        k_in: float,
        normalized: bool = True,
    ) -> Boundary:
        """Ellipsoidal shell [A 34]-[A 35]: semi-axes ``semi_axes +- thickness/2`` (m);
        ``0 <= thickness < 2 min(semi_axes)``."""
        a = _array("Boundary.ellipsoid_shell", "semi_axes", semi_axes, (3,))
        if np.any(a <= 0):
            raise ValueError(f"Boundary.ellipsoid_shell.semi_axes must be > 0; got {semi_axes!r}")
        t = _thickness("Boundary.ellipsoid_shell", thickness, 2.0 * float(a.min()))
        return cls(
            Ellipsoid(_as_tuple(a + t / 2), normalized=normalized),
            Ellipsoid(_as_tuple(a - t / 2), normalized=normalized),
            k_out,
            k_in,
        )

    @cached_property
    def _spheres(self) -> tuple[tuple[float, float], tuple[float, float]] | None:
        """``((scale, r^2) outer, (scale, r^2) inner)`` when both regions are spheres."""
        if isinstance(self.outer, Sphere) and isinstance(self.inner, Sphere):
            return tuple((r._scale, r.radius**2) for r in (self.outer, self.inner))
        return None

    @cached_property
    def _scalar_outer(self) -> bool:
        """True when ``outer`` is a scalar region (one inequality component)."""
        return type(self.outer).components is Region.components

    def potential(self, d: np.ndarray, hessian: bool = True) -> PotentialTriple:
        """``P_o + P_s`` with gradient and Hessian (``None`` unless ``hessian``); ``d (..., 3)`` (m)."""
        d = check_offset(d)
        if not hessian and self._spheres is not None:  # spherical shell [A 32]: |d|^2 once
            (s_o, r2_o), (s_i, r2_i) = self._spheres
            q = np.einsum("...i,...i->...", d, d)
            hinge_o = np.maximum(s_o * (q - r2_o), 0.0)
            hinge_i = np.minimum(s_i * (q - r2_i), 0.0)
            p = 0.5 * (self.k_out * hinge_o * hinge_o + self.k_in * hinge_i * hinge_i)
            c = (2.0 * self.k_out * s_o) * hinge_o + (2.0 * self.k_in * s_i) * hinge_i
            return p, c[..., None] * d, None
        if not hessian and self._scalar_outer:  # the RL hot path: same terms, fewer array passes
            f_o, g_o = self.outer.value_and_grad(d)
            f_i, g_i = self.inner.value_and_grad(d)
            hinge_o = np.maximum(f_o, 0.0)
            hinge_i = np.minimum(f_i, 0.0)
            p = 0.5 * (self.k_out * hinge_o * hinge_o + self.k_in * hinge_i * hinge_i)
            g = (self.k_out * hinge_o)[..., None] * g_o
            g += (self.k_in * hinge_i)[..., None] * g_i
            return p, g, None
        p_o, g_o, h_o = squared_hinge(*self.outer.components(d, hessian), self.k_out)
        f_in = self.inner.value(d)[..., None]
        g_in = self.inner.grad(d)[..., None, :]
        h_in = self.inner.hessian(d)[..., None, :, :] if hessian else None
        p_s, g_s, h_s = squared_hinge(f_in, g_in, h_in, self.k_in, lower=True)
        return p_o + p_s, g_o + g_s, (h_o + h_s if hessian else None)

    def contains(self, d: np.ndarray) -> np.ndarray:
        """Boolean ``(...)``: inside the outer region and outside the inner one."""
        f_out = self.outer.components(d)[0]
        return np.all(f_out <= 0.0, axis=-1) & (self.inner.value(d) >= 0.0)


def _check_nested(outer: Region, inner: Region) -> None:
    """An inner sphere or ellipsoid must not stick out of the outer one of the same kind (co-centred; equal
    is a shell of zero thickness, the surface), or the shell is empty and ``P`` never reaches 0; other pairs
    are the caller's."""
    if isinstance(outer, Sphere) and isinstance(inner, Sphere) and not inner.radius <= outer.radius:
        raise ValueError(f"Boundary: the inner sphere (radius {inner.radius}) must not be larger than the outer "
                         f"({outer.radius}); the shell between them is empty")  # fmt: skip
    if isinstance(outer, Ellipsoid) and isinstance(inner, Ellipsoid) and not all(
        a <= b for a, b in zip(inner.semi_axes, outer.semi_axes, strict=True)
    ):
        raise ValueError(f"Boundary: the inner ellipsoid {inner.semi_axes} must lie inside the outer "
                         f"{outer.semi_axes}; the shell between them is empty")  # fmt: skip


def _thickness(owner: str, thickness: Any, limit: float) -> float:
    t = _real(owner, "thickness", thickness)  # not a bool (True was a shell 1 m thick) or a string
    if not 0.0 <= t < limit:
        raise ValueError(f"{owner}.thickness must be in [0, {limit:g}); got {thickness!r}")
    return t


# --------------------------------------------------------------------------- edge slots


def _check_vehicles(d: Any, n: int) -> np.ndarray:
    d = check_offset(d)
    if d.ndim < 2 or d.shape[-2] not in (1, n):
        raise ValueError(
            f"d must have shape (..., N, 3) with N = {n} vehicles (the vehicle axis second "
            f"to last); got shape {d.shape}"
        )
    return d


@dataclass(frozen=True)
class EdgeSlots:
    """Per-vehicle slot boxes on a boundary, edge-based segmentation [A 13]-[A 15], [A 36].

    Vehicle ``i`` owns the box of half-widths ``kappa`` (m) around its slot offset
    ``c_i = slots[i]`` (m, relative to the common reference point). Per axis
    ``f_edge,i,k = ((d_k - c_i,k)^2 - kappa_k^2) / (2 kappa_k)`` (normalized, m) or
    ``(d_k - c_i,k)^2 - kappa_k^2`` (raw, m^2; the ``MATH.md`` choice), and
    ``P_d = k_d/2 sum_k max(0, f_edge,k)^2`` [A 14]: zero force inside the box.
    """

    slots: tuple[tuple[float, float, float], ...]
    kappa: tuple[float, float, float]
    k_d: float
    normalized: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "slots", _as_tuple(_array("EdgeSlots", "slots", self.slots, (None, 3))))
        kappa = _array("EdgeSlots", "kappa", self.kappa, (3,))
        if np.any(kappa <= 0):
            raise ValueError(f"EdgeSlots.kappa must all be > 0; got {self.kappa!r}")
        object.__setattr__(self, "kappa", _as_tuple(kappa))
        object.__setattr__(self, "k_d", _positive("EdgeSlots", "k_d", self.k_d))
        object.__setattr__(self, "normalized", band_form("EdgeSlots", "normalized", self.normalized))

    @property
    def n_vehicles(self) -> int:
        """Number of slots ``N``."""
        return len(self.slots)

    @cached_property
    def _c(self) -> np.ndarray:
        return np.asarray(self.slots)

    @cached_property
    def _kappa(self) -> np.ndarray:
        return np.asarray(self.kappa)

    def values(self, d: np.ndarray) -> np.ndarray:
        """``f_edge,i,k`` ``(..., N, 3)``; ``d`` ``(..., N, 3)`` (m)."""
        d = _check_vehicles(d, self.n_vehicles)
        return band_terms(d - self._c, self._kappa, self.normalized)[0]

    def contains(self, d: np.ndarray) -> np.ndarray:
        """Boolean ``(..., N)``: vehicle inside its slot box."""
        return np.all(self.values(d) <= 0.0, axis=-1)

    def potential(self, d: np.ndarray, hessian: bool = True) -> PotentialTriple:
        """``P_d`` ``(..., N)``, gradient ``(..., N, 3)`` = ``k_d e_d`` [A 15], Hessian."""
        d = _check_vehicles(d, self.n_vehicles)
        return _band_hinge(d - self._c, self._kappa, self.k_d, self.normalized, hessian)
