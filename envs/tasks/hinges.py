"""Building blocks of the potentials: the squared hinge ``k/2 max(0, f)^2`` of a region
function with its gradient and Hessian, and the shared argument checks."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from .bands import band_terms
from .region_base import Region, _array, _as_tuple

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
