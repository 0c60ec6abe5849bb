"""Type checks of dataclass fields, and the one true/false parser of ``--set`` values.

:func:`check_field_types` checks every field of a scenario dataclass against its type
annotation before the scenario's own range checks run: numbers real (not booleans) and
finite, vectors of the right length, booleans booleans. So ``duration=true``,
``k_v=NaN``, ``sensor_noise=inf`` or ``initial_position_noise=NaN`` fail when the scenario
is built, naming the field, and not when a controller first runs.
"""

from __future__ import annotations

import functools
import math
import types
import typing
from dataclasses import fields
from typing import Any

import numpy as np

#: The most integration steps (multi-AUV: ``duration / dt * n_substeps``) or control periods (UVMS:
#: ``duration / control_dt``) one episode may take: a bound against values such as ``dt=1e-300``
#: that would make a run spin for ever (the paper scenarios take 1,200 and 120,000).
MAX_EPISODE_STEPS = 10_000_000


def check_episode_steps(owner: str, steps: float, what: str) -> None:
    """``ValueError`` naming ``owner`` when ``steps`` exceeds :data:`MAX_EPISODE_STEPS`."""
    if not steps <= MAX_EPISODE_STEPS:
        raise ValueError(f"{owner}: {what} = {steps:.3g} steps per episode, more than {MAX_EPISODE_STEPS:,}; "
                         "choose a longer step or a shorter duration")  # fmt: skip


def check_whole_steps(owner: str, duration: float, step: float, step_name: str) -> None:
    """``ValueError`` naming ``owner.duration`` unless it is a whole number of steps ``step`` (s): an
    episode of 0.07 s at 0.05 s steps would silently last 0.05 s (relative tolerance 1e-9)."""
    ratio = duration / step
    if abs(ratio - round(ratio)) > 1e-9 * max(1.0, ratio):
        raise ValueError(f"{owner}.duration: must be a whole number of steps {step_name} = {step:g} s, "
                         f"got {duration:g} s ({ratio:.6g} steps)")  # fmt: skip


def parse_bool(value: Any, field: str) -> bool:
    """``True``/``False`` from a boolean or the strings ``1/true/yes/on`` and
    ``0/false/no/off`` (any case); ``ValueError`` naming ``field`` otherwise. The one
    true/false parser of ``--set`` values."""
    if isinstance(value, bool):
        return value
    low = str(value).strip().lower()
    if low in ("1", "true", "yes", "on"):
        return True
    if low in ("0", "false", "no", "off"):
        return False
    raise ValueError(f"{field}: expected true/false (or yes/no, on/off, 1/0), got {value!r}")


def _conforms(value: Any, hint: Any, finite: bool) -> bool:
    """Whether ``value`` has the type ``hint`` of a scenario field (numbers real, not
    booleans, and finite unless ``finite`` is false)."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if hint is Any:
        return True
    if origin in (typing.Union, types.UnionType):
        return any(_conforms(value, a, finite) for a in args)
    if hint is type(None):
        return value is None
    if hint is bool:
        return isinstance(value, bool | np.bool_)
    if hint is int:
        return isinstance(value, int | np.integer) and not isinstance(value, bool)
    if hint is float:
        ok = isinstance(value, int | float | np.integer | np.floating) and not isinstance(value, bool | np.bool_)
        return ok and (not finite or _finite(value))
    if hint is str:
        return isinstance(value, str)
    if origin is tuple:
        if not isinstance(value, tuple):
            return False
        if len(args) == 2 and args[1] is Ellipsis:
            return all(_conforms(v, args[0], finite) for v in value)
        return len(value) == len(args) and all(_conforms(v, a, finite) for v, a in zip(value, args, strict=True))
    if isinstance(hint, type):
        return isinstance(value, hint)
    return True


def _finite(value: Any) -> bool:
    """``math.isfinite`` that calls an int beyond the float range (``10**400``) not finite."""
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


def tuple_lists(spec: Any) -> None:
    """Replace the list and array values of a frozen dataclass's fields by tuples, nested
    (``ObstacleSpec("sphere", 1.0, [0, 0, 5])``), so :func:`check_field_types` sees vectors."""
    for f in fields(spec):
        value = getattr(spec, f.name)
        if isinstance(value, list | np.ndarray):
            object.__setattr__(spec, f.name, tupled(value))


def tupled(value: Any) -> Any:
    """``value`` with every list, tuple and array (nested, also inside dicts) as a tuple: the form of a
    frozen dataclass's vector fields, from JSON lists or numpy arrays."""
    if isinstance(value, dict):
        return {k: tupled(x) for k, x in value.items()}
    if isinstance(value, list | tuple | np.ndarray):
        return tuple(tupled(v) for v in value)
    return value


def check_field_types(scenario: Any, infinite_ok: tuple[str, ...] = (), owner: str = "scenario") -> None:
    """``ValueError`` naming the first field (as ``owner.field``) of a scenario dataclass whose
    value does not have the field's type (``duration=true``, ``k_v=NaN``, ``sensor_noise=inf``,
    ``initial_position_noise=NaN``): numbers must be real and finite (``inf`` only for
    the fields named in ``infinite_ok``), booleans booleans, vectors of the right length."""
    hints = _type_hints(type(scenario))
    for f in fields(scenario):
        value = getattr(scenario, f.name)
        if not _conforms(value, hints[f.name], finite=f.name not in infinite_ok):
            raise ValueError(f"{owner}.{f.name}: expected {_describe(hints[f.name])}"
                             f"{'' if f.name in infinite_ok else ' (finite)'}, got {value!r}")  # fmt: skip


@functools.cache
def _type_hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _describe(hint: Any) -> str:
    return str(hint).replace("typing.", "").replace("<class '", "").replace("'>", "")
