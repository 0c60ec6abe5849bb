"""Input validation shared by every layer: one error for unknown keywords, one set of
number and array checks (pure Python and numpy; no gymnasium).

Errors name the owner and the field (``"VehicleParams.mass: must be finite and > 0, got
-1.0"``) and are raised before any work is done.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray


class UnknownKeywordError(TypeError, ValueError):
    """An unknown keyword argument (scenario field, env option, ``gym.make`` kwarg).

    A ``TypeError``, as Python raises for a function's unknown keyword (clients such as
    TorchRL's ``GymEnv`` probe optional keywords like ``frameskip`` and catch exactly
    that), and a ``ValueError`` for callers written against shoal's earlier error.
    The message contains Python's own phrase ``unexpected keyword argument 'NAME'``.
    """


def reject_unknown(
    owner: str, given: Iterable[str], valid: Iterable[str], hint: str = "", what: str = "keywords"
) -> None:
    """Raise :class:`UnknownKeywordError` if ``given`` holds names not in ``valid``.

    Args:
        owner: what was called (``"get_scenario('ismail2012')"``, ``"UnionBoundaryEnv()"``).
        given: the keyword names passed.
        valid: the accepted names (listed in the message).
        hint: appended to the message (e.g. the other kind of accepted names).
        what: what the valid names are called in the message (``"fields"``, ``"keys"``).
    """
    valid = set(valid)
    unknown = sorted(set(given) - valid)
    if unknown:
        phrases = ", ".join(f"unexpected keyword argument {k!r}" for k in unknown)
        extra = f"; {hint}" if hint else ""
        raise UnknownKeywordError(f"{owner} got an {phrases} (unknown {what}); valid {what}: {sorted(valid)}{extra}")


def _label(owner: str, name: str) -> str:
    return f"{owner}.{name}" if owner else name


def real_number(owner: str, name: str, value: Any) -> float:
    """``value`` as a finite float; ``ValueError`` naming ``owner.name`` otherwise
    (``owner=""``: the name alone)."""
    if isinstance(value, bool | np.bool_ | str | bytes):  # float("1") would parse a string
        raise ValueError(f"{_label(owner, name)}: must be a real number, got {value!r}")
    try:
        v = float(value)
    except OverflowError:  # an int beyond the float range, e.g. 10**400
        raise ValueError(f"{_label(owner, name)}: must be finite, got an integer of {len(str(value))} digits") from None
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{_label(owner, name)}: must be a real number, got {value!r}") from exc
    if not math.isfinite(v):
        raise ValueError(f"{_label(owner, name)}: must be finite, got {value!r}")
    return v


def integer_at_least(owner: str, name: str, value: Any, low: int) -> int:
    """``value`` as an int ``>= low``: a Python or numpy integer, not a bool, float or string;
    ``ValueError`` naming ``owner.name`` otherwise."""
    if isinstance(value, bool | np.bool_) or not isinstance(value, int | np.integer) or value < low:
        raise ValueError(f"{_label(owner, name)}: expected an integer >= {low}, got {value!r}")
    return int(value)


def positive_number(owner: str, name: str, value: Any) -> float:
    """``value`` as a finite float ``> 0``; ``ValueError`` naming ``owner.name`` otherwise."""
    v = real_number(owner, name, value)
    if v <= 0.0:
        raise ValueError(f"{_label(owner, name)}: must be finite and > 0, got {value!r}")
    return v


def non_negative_number(owner: str, name: str, value: Any) -> float:
    """``value`` as a finite float ``>= 0``; ``ValueError`` naming ``owner.name`` otherwise."""
    v = real_number(owner, name, value)
    if v < 0.0:
        raise ValueError(f"{_label(owner, name)}: must be finite and >= 0, got {value!r}")
    return v


def positive_numbers(owner: str, values: Mapping[str, Any]) -> dict[str, float]:
    """:func:`positive_number` for every ``name -> value``; returns the floats."""
    return {name: positive_number(owner, name, v) for name, v in values.items()}


def non_negative_numbers(owner: str, values: Mapping[str, Any]) -> dict[str, float]:
    """:func:`non_negative_number` for every ``name -> value``; returns the floats."""
    return {name: non_negative_number(owner, name, v) for name, v in values.items()}


def holds_bool(value: Any) -> bool:
    """Whether a (nested) list or tuple holds a boolean, which numpy would turn into 0 or 1 beside numbers."""
    if isinstance(value, list | tuple):
        return any(isinstance(v, bool | np.bool_) or holds_bool(v) for v in value)
    return False


def _kind(value: Any) -> str:
    """numpy's dtype kind of ``value`` as it is (``"O"`` when numpy cannot make one array of it)."""
    try:
        return np.asarray(value).dtype.kind
    except (TypeError, ValueError):
        return "O"


def finite_array(
    owner: str, name: str, value: Any, shape: tuple[int | None, ...], readonly: bool = False
) -> NDArray[np.float64]:
    """``value`` as a new finite float array of ``shape`` (``None``: any size >= 1 on that
    axis), read-only if asked; ``ValueError`` naming ``owner.name`` otherwise."""
    label = _label(owner, name)
    kind = _kind(value)
    if kind == "c":
        raise ValueError(f"{label}: expected real numbers, got complex numbers: {value!r}")
    if isinstance(value, str | bytes) or kind in "USb" or holds_bool(value):  # float("1") and True would pass
        raise ValueError(f"{label}: must be a numeric array, got {value!r}")
    try:
        a = np.array(value, dtype=float)
    except OverflowError:
        raise ValueError(f"{label}: contains non-finite values (an integer beyond the float range)") from None
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{label}: must be a numeric array, got {value!r}") from exc
    fits = a.ndim == len(shape) and all(
        (s is None and n >= 1) or n == s for n, s in zip(a.shape, shape, strict=False)
    )
    if not fits:
        want = "(" + ", ".join("N" if s is None else str(s) for s in shape) + ")"
        raise ValueError(f"{label}: expected shape {want}, got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{label}: contains non-finite values")
    if readonly:
        a.setflags(write=False)
    return a


def real_array(value: Any, name: str) -> NDArray[np.float64]:
    """``value`` as a float64 array; ``ValueError`` naming ``name`` for anything that is not
    real numbers (strings, ``None``, objects, and complex values, whose imaginary part a
    plain float conversion would drop silently). Shape and finiteness are the caller's."""
    try:
        raw = np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name}: not a numeric array ({exc})") from None
    if raw.dtype.kind not in "biuf":
        what = "complex numbers" if raw.dtype.kind == "c" else f"dtype {raw.dtype}"
        shown = repr(value) if raw.size <= 8 else f"an array of shape {raw.shape}"
        raise ValueError(f"{name}: expected real numbers, got {what}: {shown}")
    return raw.astype(np.float64, copy=False)
