"""The attitude region: each Euler-angle error within its tolerance [A section 4],
as a band potential on the wrapped angle error (rad)."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from .bands import band_form
from .hinges import PotentialTriple, _band_hinge
from .region_base import _array, _as_tuple, _positive, check_offset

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
