"""Potentials on regions: boundaries, edge slots, union, intersection, attitude, scaling.

Every ``potential(d)`` returns ``(P, grad, hess)``: the potential ``(...)``, its
gradient ``dP/dd`` ``(..., 3)`` and Hessian ``(..., 3, 3)`` with respect to the offset
``d`` (m, NED frame, ``d = eta1 - eta_d1(t)`` [A 4]); the union and the slots take
``d`` of shape ``(..., N, 3)`` with the vehicle axis second to last. Potentials have
units of gain times (region-function units)^2; with normalized regions that is
gain times m^2. The Hessian is what ``Delta_xi_dot`` [A 23] needs:
``d/dt grad = hess (eta1_dot - eta_d1_dot)`` (plus the explicit time term of a
scaled potential, :class:`ScaledPotential`).

The squared hinge ``k/2 max(0, f)^2`` is ``C^1``: its Hessian
``k [1_{f > 0} grad f grad f^T + max(0, f) hess f]`` jumps where ``f = 0``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cached_property
from typing import Any, NamedTuple

import numpy as np

from .bands import band_form, band_terms
from .region_base import Region, _array, _as_tuple, _positive, check_offset
from .round_regions import Ellipsoid, Sphere
from .trajectories import _ramp

__all__ = [
    "AttitudeRegion",
    "Boundary",
    "ConstantScale",
    "EdgeSlots",
    "IntersectionPotential",
    "ScaledEvaluation",
    "ScaledPotential",
    "SmoothScale",
    "UnionPotential",
    "scaled",
    "squared_hinge",
    "wrap_angle",
]

PotentialTriple = tuple[np.ndarray, np.ndarray, np.ndarray]
PotentialFn = Callable[[np.ndarray], PotentialTriple]
ScaleFn = Callable[[float], tuple[np.ndarray, np.ndarray]]

_EYE3 = np.eye(3)


def squared_hinge(
    f: np.ndarray, g: np.ndarray, h: np.ndarray | None, gain: float, lower: bool = False
) -> PotentialTriple:
    """Summed squared hinge over vector-inequality components [A 7], [A 8], [A 14].

    ``P = gain/2 sum_c max(0, f_c)^2`` (or ``min(0, f_c)^2`` when ``lower``, the
    inner sub-region form of [A 8]), with gradient ``gain sum_c max(0, f_c) g_c`` (the
    region error of [A 11]-[A 12] times the gain) and Hessian
    ``gain sum_c [1_{f_c > 0} g_c g_c^T + max(0, f_c) h_c]``.

    Args:
        f: component values ``(..., m)``.
        g: their gradients ``(..., m, 3)``.
        h: their Hessians ``(..., m, 3, 3)``, or ``None`` to skip the Hessian (returned
            as ``None``; the RL observations and rewards need no second derivatives).
        gain: ``k`` (not validated here).
        lower: penalise ``f < 0`` instead of ``f > 0``.
    """
    hinge = np.minimum(f, 0.0) if lower else np.maximum(f, 0.0)
    if f.shape[-1] == 1:  # scalar region: no sums over a length-1 axis (hot path of the union)
        p = 0.5 * gain * np.square(hinge[..., 0])
        grad = gain * hinge * g[..., 0, :]
    else:
        p = 0.5 * gain * np.einsum("...c,...c->...", hinge, hinge)
        grad = gain * np.einsum("...c,...ci->...i", hinge, g)
    if h is None:
        return p, grad, None
    active = (f < 0.0 if lower else f > 0.0).astype(float)
    hess = gain * (np.einsum("...c,...ci,...cj->...ij", active, g, g) + np.sum(hinge[..., None, None] * h, axis=-3))
    return p, grad, hess


def _diag(v: np.ndarray) -> np.ndarray:
    """``(..., 3)`` -> diagonal matrices ``(..., 3, 3)``."""
    return v[..., :, None] * _EYE3


def _band_hinge(
    x: np.ndarray, half: np.ndarray, gain: float, normalized: bool | str, hessian: bool = True
) -> PotentialTriple:
    """``gain/2 sum_k max(0, f_k)^2`` for the per-axis band of :func:`band_terms`."""
    f, df, d2f = band_terms(x, half, normalized, second=hessian)
    hinge = np.maximum(f, 0.0)
    p = 0.5 * gain * np.einsum("...k,...k->...", hinge, hinge)
    if not hessian:
        return p, gain * hinge * df, None
    active = (f > 0.0).astype(float)
    return p, gain * hinge * df, _diag(gain * (active * df * df + hinge * d2f))


def _region(owner: str, name: str, r: Any) -> Region:
    if not isinstance(r, Region):
        raise ValueError(f"{owner}.{name} must be a Region; got {r!r}")
    return r


def _centers(owner: str, name: str, c: Any, count: int) -> Any:
    if c is None:
        return _as_tuple(np.zeros((count, 3)))
    a = _array(owner, name, c, (count, 3))
    return _as_tuple(a)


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


def _thickness(owner: str, thickness: Any, limit: float) -> float:
    try:
        t = float(thickness)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{owner}.thickness must be a real number; got {thickness!r}") from exc
    if not (np.isfinite(t) and 0.0 <= t < limit):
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


# --------------------------------------------------------------------------- union


def _leave_one_out_products(p: np.ndarray) -> np.ndarray:
    """``prod_{j != l} p_j`` for every ``l`` over the last axis, without dividing by a ``p_l``
    that may be zero (exclusive prefix times exclusive suffix products)."""
    n = p.shape[-1]
    if n == 1:
        return np.ones_like(p)
    if n == 2:
        return p[..., ::-1].copy()
    out = np.ones_like(p)
    out[..., 1:] = np.cumprod(p[..., :-1], axis=-1)
    out[..., :-1] *= np.cumprod(p[..., :0:-1], axis=-1)[..., ::-1]
    return out


@dataclass(frozen=True)
class UnionPotential:
    """Union of boundaries by multiplication [A 16]-[A 18].

    Per boundary ``l``: ``P_l = P_o,l(d - b_l) + P_s,l(d - b_l) + P_d(d)`` [A 16] where
    ``b_l = boundary_centers[l]`` (m, offset of boundary ``l`` from the common
    reference, default zeros) and ``P_d`` is the vehicle's edge-slot potential
    (choice: one slot term, evaluated at the common-reference offset ``d``, enters
    every ``P_l``; no slot term when ``slots`` is None). ``P_T = prod_l P_l`` [A 17] is
    zero exactly when the vehicle satisfies one boundary (its shell and its slot).
    Gradient ``sum_l g_l prod_{j != l} P_j`` [A 18]; Hessian
    ``sum_l H_l prod_{j != l} P_j + sum_{l != m} g_l g_m^T prod_{j != l, m} P_j``.
    Leave-one-out and leave-two-out products are formed explicitly (no division by a
    ``P_l`` that may be zero).
    """

    boundaries: tuple[Boundary, ...]
    slots: EdgeSlots | None = None
    boundary_centers: tuple[tuple[float, float, float], ...] | None = None

    def __post_init__(self) -> None:
        try:
            bounds = tuple(self.boundaries)
        except TypeError as exc:
            raise ValueError("UnionPotential.boundaries must be a sequence of Boundary") from exc
        if not bounds or not all(isinstance(b, Boundary) for b in bounds):
            raise ValueError(
                f"UnionPotential.boundaries must be a non-empty sequence of Boundary; got {self.boundaries!r}"
            )
        object.__setattr__(self, "boundaries", bounds)
        if self.slots is not None and not isinstance(self.slots, EdgeSlots):
            raise ValueError(f"UnionPotential.slots must be EdgeSlots or None; got {self.slots!r}")
        centers = _centers("UnionPotential", "boundary_centers", self.boundary_centers, len(bounds))
        object.__setattr__(self, "boundary_centers", centers)

    @cached_property
    def _b(self) -> np.ndarray:
        return np.asarray(self.boundary_centers)

    @cached_property
    def _masks(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        n = len(self.boundaries)
        eye = np.eye(n, dtype=bool)
        two = eye[:, None, :] | eye[None, :, :]  # [l, m, j]: j in {l, m}
        return eye, two, ~eye

    def _check(self, d: Any) -> np.ndarray:
        if self.slots is None:
            return check_offset(d)
        return _check_vehicles(d, self.slots.n_vehicles)

    def _terms(self, d: np.ndarray, hessian: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        n = len(self.boundaries)
        p = np.empty((*d.shape[:-1], n))
        g = np.empty((*d.shape[:-1], n, 3))
        h = np.empty((*d.shape[:-1], n, 3, 3)) if hessian else None
        for l, (b, c) in enumerate(zip(self.boundaries, self._b, strict=True)):
            p[..., l], g[..., l, :], h_l = b.potential(d - c, hessian)
            if hessian:
                h[..., l, :, :] = h_l
        if self.slots is not None:
            p_d, g_d, h_d = self.slots.potential(d, hessian)
            p += p_d[..., None]
            g += g_d[..., None, :]
            if hessian:
                h += h_d[..., None, :, :]
        return p, g, h

    def per_boundary(self, d: np.ndarray) -> np.ndarray:
        """The factors ``P_l`` stacked ``(..., N, L)`` (diagnostics, observations)."""
        return self._terms(self._check(d), hessian=False)[0]

    def evaluate(
        self, d: np.ndarray, hessian: bool = True
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray | None, np.ndarray]:
        """``(P_T, Delta_xi, Hessian or None, P_l)`` in one pass (see :meth:`potential`)."""
        p, g, h = self._terms(self._check(d), hessian)
        loo = _leave_one_out_products(p)  # (..., L)
        p_t = np.prod(p, axis=-1)
        grad = np.einsum("...l,...li->...i", loo, g)
        if not hessian:
            return p_t, grad, None, p
        _, two, off = self._masks
        lto = np.prod(np.where(two, 1.0, p[..., None, None, :]), axis=-1)  # (..., L, L)
        hess = np.sum(loo[..., None, None] * h, axis=-3) + np.einsum(
            "...lm,...li,...mj->...ij", np.where(off, lto, 0.0), g, g
        )
        return p_t, grad, hess, p

    def potential(self, d: np.ndarray, hessian: bool = True) -> PotentialTriple:
        """``P_T`` ``(..., N)``, ``Delta_xi`` ``(..., N, 3)`` [A 18], Hessian ``(..., N, 3, 3)``
        (``None`` when ``hessian`` is False)."""
        return self.evaluate(d, hessian)[:3]


# --------------------------------------------------------------------------- intersection


@dataclass(frozen=True)
class IntersectionPotential:
    """Weighted intersection of sub-regions, additive [B 45]-[B 48].

    ``terms = ((b_1, region_1), ...)`` with weights ``b_j > 0`` (the paper's
    ``b_vj``, ``b_mj``); region ``j`` is evaluated at ``d - centers[j]`` (m, default
    zeros). ``P = sum_j b_j/2 sum_c max(0, f_j,c)^2`` and the error vector
    ``e = sum_j b_j max(0, f_j) grad f_j`` (= ``grad P``) that the UVMS law uses;
    [B 47] divides by the law's gain ``k_v1`` (``k_m1``): fold that into ``b_j``.
    Sign: [B 16] writes ``dp = p_d - p`` while ``d = p - p_d`` here; for regions
    symmetric about their centre ``f(dp) = f(d)`` and the paper's error is ``-e``.
    """

    terms: tuple[tuple[float, Region], ...]
    centers: tuple[tuple[float, float, float], ...] | None = None

    def __post_init__(self) -> None:
        try:
            items = tuple((w, r) for w, r in self.terms)
        except (TypeError, ValueError) as exc:
            raise ValueError("IntersectionPotential.terms must be a sequence of (weight, Region) pairs") from exc
        if not items:
            raise ValueError("IntersectionPotential.terms must not be empty")
        checked = tuple(
            (
                _positive("IntersectionPotential", f"terms[{j}] weight", w),
                _region("IntersectionPotential", f"terms[{j}] region", r),
            )
            for j, (w, r) in enumerate(items)
        )
        object.__setattr__(self, "terms", checked)
        centers = _centers("IntersectionPotential", "centers", self.centers, len(checked))
        object.__setattr__(self, "centers", centers)

    @cached_property
    def _c(self) -> np.ndarray:
        return np.asarray(self.centers)

    def potential(self, d: np.ndarray) -> PotentialTriple:
        """``P`` ``(...)``, gradient (= :meth:`error`) ``(..., 3)``, Hessian; ``d`` (m)."""
        d = check_offset(d)
        parts = [
            squared_hinge(*region.components(d - c), w) for (w, region), c in zip(self.terms, self._c, strict=True)
        ]
        p, g, h = parts[0]
        for q in parts[1:]:
            p, g, h = p + q[0], g + q[1], h + q[2]
        return p, g, h

    def error(self, d: np.ndarray) -> np.ndarray:
        """Error vector ``e = sum_j b_j max(0, f_j) grad f_j`` ``(..., 3)`` [B 47]."""
        return self.potential(d)[1]

    def contains(self, d: np.ndarray) -> np.ndarray:
        """Boolean ``(...)``: inside every sub-region."""
        d = check_offset(d)
        inside = [np.all(r.components(d - c)[0] <= 0.0, axis=-1) for (_, r), c in zip(self.terms, self._c, strict=True)]
        return np.logical_and.reduce(inside)


# --------------------------------------------------------------------------- attitude


def wrap_angle(a: Any) -> np.ndarray:
    """Wrap angles (rad) to ``(-pi, pi]``, elementwise, any shape."""
    a = np.asarray(a, dtype=float)
    w = np.pi - np.mod(np.pi - a, 2.0 * np.pi)
    return np.where(w <= -np.pi, w + 2.0 * np.pi, w)


@dataclass(frozen=True)
class AttitudeRegion:
    """Orientation tolerance box on the Euler-angle error [A section 4].

    ``d = eta2 - eta_d2`` (rad, roll/pitch/yaw), which the caller wraps with
    :func:`wrap_angle`. Per axis ``f_k = (d_k^2 - kappa_k^2) / (2 kappa_k)``
    (normalized, rad) or ``d_k^2 - kappa_k^2`` (raw), ``P = k/2 sum_k max(0, f_k)^2``.
    ``kappa`` defaults to the paper's 0.1 rad on every axis; ``k`` (gain) has no
    printed value and must be given.
    """

    k: float
    kappa: tuple[float, float, float] = (0.1, 0.1, 0.1)
    normalized: bool = True

    def __post_init__(self) -> None:
        object.__setattr__(self, "k", _positive("AttitudeRegion", "k", self.k))
        kappa = _array("AttitudeRegion", "kappa", self.kappa, (3,))
        if np.any(kappa <= 0):
            raise ValueError(f"AttitudeRegion.kappa must all be > 0; got {self.kappa!r}")
        object.__setattr__(self, "kappa", _as_tuple(kappa))
        object.__setattr__(self, "normalized", band_form("AttitudeRegion", "normalized", self.normalized))

    @cached_property
    def _kappa(self) -> np.ndarray:
        return np.asarray(self.kappa)

    def potential(self, d: np.ndarray) -> PotentialTriple:
        """``P`` ``(...)``, gradient ``(..., 3)`` (per rad), Hessian ``(..., 3, 3)``."""
        d = check_offset(d, "d (Euler-angle error)")
        return _band_hinge(d, self._kappa, self.k, self.normalized)

    def contains(self, d: np.ndarray) -> np.ndarray:
        """Boolean ``(...)``: every angle error within ``kappa``."""
        d = check_offset(d, "d (Euler-angle error)")
        return np.all(np.abs(d) <= self._kappa, axis=-1)


# --------------------------------------------------------------------------- scaling


@dataclass(frozen=True)
class ConstantScale:
    """Time-invariant scaling ``s`` (3,), every entry non-zero: ``(s, 0)`` for any ``t``."""

    s: tuple[float, float, float]

    def __post_init__(self) -> None:
        s = _array("ConstantScale", "s", self.s, (3,))
        if np.any(s == 0):
            raise ValueError(f"ConstantScale.s must be non-zero (S nonsingular); got {self.s!r}")
        object.__setattr__(self, "s", _as_tuple(s))

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        return np.asarray(self.s), np.zeros(3)


@dataclass(frozen=True)
class SmoothScale:
    """Scaling that moves from ``start`` to ``end`` (3,) over ``t_f`` s [A 30].

    ``s(t) = start + (end - start) * ramp(t)`` with the smooth ramp of
    :func:`~.trajectories.smooth_ramp` (held outside ``[0, t_f]``). ``start`` and ``end``
    must be non-zero with the same sign per axis, so ``S(t)`` stays nonsingular.
    ``s > 1`` shrinks the region along that axis (the region is ``f(S d) <= 0``).
    """

    start: tuple[float, float, float]
    end: tuple[float, float, float]
    t_f: float

    def __post_init__(self) -> None:
        a = _array("SmoothScale", "start", self.start, (3,))
        b = _array("SmoothScale", "end", self.end, (3,))
        if np.any(a * b <= 0):
            raise ValueError(
                "SmoothScale.start and SmoothScale.end must be non-zero with the same sign "
                f"on every axis; got start={self.start!r}, end={self.end!r}"
            )
        object.__setattr__(self, "start", _as_tuple(a))
        object.__setattr__(self, "end", _as_tuple(b))
        object.__setattr__(self, "t_f", _positive("SmoothScale", "t_f", self.t_f))

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        r, r_dot, _ = _ramp(np.asarray(t, dtype=float), self.t_f)
        a, b = np.asarray(self.start), np.asarray(self.end)
        return a + (b - a) * r[..., None], (b - a) * r_dot[..., None]


class ScaledEvaluation(NamedTuple):
    """Scaled potential and its partial time derivatives at fixed ``d``."""

    P: np.ndarray
    grad: np.ndarray
    hess: np.ndarray
    P_t: np.ndarray
    grad_t: np.ndarray


@dataclass(frozen=True)
class ScaledPotential:
    """Potential of a scaled offset ``d_S = S(t) d``, ``S = diag(s(t))`` [A 30]-[A 31].

    ``base`` maps an offset ``(..., 3)`` (or ``(..., N, 3)``) to ``(P, grad, hess)``
    (e.g. ``UnionPotential(...).potential``); ``scale(t) -> (s, s_dot)`` gives the
    diagonal of ``S`` (3,) and its time derivative (1/s), nonsingular (every ``s_k``
    non-zero; the caller's responsibility, :class:`SmoothScale` guarantees it). With
    ``(P0, g0, H0) = base(S d)``:

    * ``P = P0``, ``grad = S^T g0`` [A 31], ``hess = S^T H0 S``;
    * at fixed ``d``: ``dP/dt = g0 . (S_dot d)`` and
      ``d/dt grad = S_dot^T g0 + S^T H0 S_dot d``, the explicit term that
      ``Delta_xi_dot`` [A 23] needs on top of ``hess (eta1_dot - eta_d1_dot)``.

    ``t`` is one time (s) for the whole batch.
    """

    base: PotentialFn
    scale: ScaleFn

    def __post_init__(self) -> None:
        if not callable(self.base):
            raise ValueError(f"ScaledPotential.base must be callable; got {self.base!r}")
        if not callable(self.scale):
            raise ValueError(f"ScaledPotential.scale must be callable; got {self.scale!r}")

    def evaluate(self, d: np.ndarray, t: float) -> ScaledEvaluation:
        """All of ``P, grad, hess, P_t, grad_t`` from one ``base`` call."""
        d = check_offset(d)
        s, s_dot = (np.asarray(x, dtype=float) for x in self.scale(t))
        if s.shape[-1:] != (3,) or s_dot.shape[-1:] != (3,):
            raise ValueError(
                f"ScaledPotential.scale(t) must return (s, s_dot) of shape (3,); got {s.shape} and {s_dot.shape}"
            )
        p0, g0, h0 = self.base(s * d)
        rate = s_dot * d
        grad = s * g0
        hess = s[..., :, None] * h0 * s[..., None, :]
        p_t = np.sum(g0 * rate, axis=-1)
        grad_t = s_dot * g0 + s * np.einsum("...ij,...j->...i", h0, rate)
        return ScaledEvaluation(p0, grad, hess, p_t, grad_t)

    def potential(self, d: np.ndarray, t: float) -> PotentialTriple:
        """``(P, grad, hess)`` with respect to ``d`` at time ``t``."""
        e = self.evaluate(d, t)
        return e.P, e.grad, e.hess

    def time_derivatives(self, d: np.ndarray, t: float) -> tuple[np.ndarray, np.ndarray]:
        """``(dP/dt, d grad/dt)`` at fixed ``d``."""
        e = self.evaluate(d, t)
        return e.P_t, e.grad_t


def scaled(base: Any, scale: ScaleFn) -> ScaledPotential:
    """Wrap ``base`` (a callable, or an object with a ``potential(d)`` method) in a
    :class:`ScaledPotential` with ``scale(t) -> (s, s_dot)``."""
    fn = base.potential if hasattr(base, "potential") else base
    return ScaledPotential(fn, scale)
