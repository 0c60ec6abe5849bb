"""Combinations of boundaries: the multiplicative union [A 16]-[A 18] with its
product-rule gradient and Hessian, and the additive intersection [B 45]-[B 46]."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from .boundaries import Boundary, EdgeSlots, _check_vehicles
from .hinges import PotentialTriple, _centers, _region, squared_hinge
from .region_base import Region, _positive, check_offset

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

    def largest_value(self, d: np.ndarray) -> np.ndarray:
        """Largest region-function value ``max_j f_j(d - c_j)`` ``(...)``, signed: positive outside the
        intersection, negative inside (about metres from its boundary for normalized regions)."""
        d = check_offset(d)
        vals = [np.max(r.components(d - c)[0], axis=-1) for (_, r), c in zip(self.terms, self._c, strict=True)]
        return np.max(np.stack(vals), axis=0)

    def outside(self, d: np.ndarray) -> np.ndarray:
        """``max(0, largest_value(d))`` ``(...)``: about metres outside the intersection for normalized
        regions, 0 inside."""
        return np.maximum(self.largest_value(d), 0.0)

    def contains(self, d: np.ndarray) -> np.ndarray:
        """Boolean ``(...)``: inside every sub-region."""
        d = check_offset(d)
        inside = [np.all(r.components(d - c)[0] <= 0.0, axis=-1) for (_, r), c in zip(self.terms, self._c, strict=True)]
        return np.logical_and.reduce(inside)
