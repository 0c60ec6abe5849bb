"""Band functions of the slot and attitude regions: ``|x| <= h`` written as ``f(x) <= 0``
in one of three forms (``MATH.md`` sections 3 and 7)."""

from __future__ import annotations

from typing import Any

import numpy as np

from .region_base import _flag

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
