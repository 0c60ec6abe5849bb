"""Hyper-parameter schedules of SB3 configs in the RL Zoo's notation.

A config may give a scheduled hyper-parameter (:data:`SCHEDULED`) as a number (constant) or
as the string ``lin_<x>``: a linear decay from ``x`` at the start of training to 0 at the
config's ``n_timesteps``, i.e. ``x * progress_remaining`` with SB3's
``progress_remaining = 1 - num_timesteps / total_timesteps`` (the RL Zoo's ``lin_`` schedules).
A run stopped early by ``--max-minutes`` ends with the value it had reached; ``--resume`` with a
larger ``--timesteps`` continues the decay towards the new total (SB3 measures progress against
the total of the current ``learn`` call plus the steps already made).

:func:`sb3_hyperparams` turns the config's values into what SB3 takes: training builds the model
with them, and :mod:`.sb3_files` passes them as ``custom_objects`` when it loads a model, so the
pickled schedule SB3 stores in the zip is never unpickled.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from stable_baselines3.common.utils import LinearSchedule

#: Hyper-parameters that SB3 accepts as a schedule (a callable of ``progress_remaining``).
SCHEDULED = ("learning_rate", "clip_range", "clip_range_vf")
#: Prefix of a linear schedule in a config value (``lin_0.0003``).
LINEAR_PREFIX = "lin_"


def parse_schedule(field: str, value: str) -> LinearSchedule:
    """The schedule of a ``lin_<x>`` string (``x`` a positive finite number); ``ValueError``
    naming ``field`` otherwise."""
    if not value.startswith(LINEAR_PREFIX):
        raise ValueError(f"{field}: expected a number or {LINEAR_PREFIX}<number> (a linear decay to 0), got {value!r}")
    try:
        start = float(value[len(LINEAR_PREFIX):])
    except ValueError:
        raise ValueError(f"{field}: {value!r} is not {LINEAR_PREFIX}<number>") from None
    if not math.isfinite(start) or start <= 0:
        raise ValueError(f"{field}: the start of {value!r} must be a positive finite number")
    from stable_baselines3.common.utils import LinearSchedule  # SB3 is imported only where it is used

    return LinearSchedule(start=start, end=0.0, end_fraction=1.0)


def sb3_hyperparams(hyper: dict[str, Any], section: str = "config.hyperparams") -> dict[str, Any]:
    """A copy of ``hyper`` with every ``lin_<x>`` string of :data:`SCHEDULED` replaced by its schedule."""
    out = dict(hyper)
    for key in SCHEDULED:
        if isinstance(out.get(key), str):
            out[key] = parse_schedule(f"{section}.{key}", out[key])
    return out
