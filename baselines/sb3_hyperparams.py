"""Hyper-parameters of SB3 configs in the RL Zoo's notation: ``lin_<x>`` schedules and action noise.

**Schedules.** A config may give a scheduled hyper-parameter (:data:`SCHEDULED`) as a number
(constant) or as the string ``lin_<x>``: a linear decay from ``x`` at the start of training to 0 at
the config's ``n_timesteps``, i.e. ``x * progress_remaining`` with SB3's
``progress_remaining = 1 - num_timesteps / total_timesteps`` (the RL Zoo's ``lin_`` schedules).
A run stopped early by ``--max-minutes`` ends with the value it had reached; ``--resume`` with a
larger ``--timesteps`` continues the decay towards the new total (SB3 measures progress against
the total of the current ``learn`` call plus the steps already made).

**Action noise** (SAC and TD3, the algorithms that take SB3's ``action_noise``): ``noise_type``
(:data:`NOISE_TYPES`: ``normal``, Gaussian, or ``ornstein-uhlenbeck``, SB3's temporally correlated
noise with its default ``theta = 0.15``, ``dt = 0.01``) and ``noise_std`` (its standard deviation per
action component, in the policy's action units: actions are in ``[-1, 1]``), the RL Zoo's keys.
Without them SB3's TD3 explores only by the random actions of ``learning_starts``; SAC explores by
its own entropy and rarely needs them. shoal builds the noise object (one per run, the action size
of the env) and sets it again on ``--resume`` (SB3 does not keep it in the model file).

:func:`sb3_hyperparams` turns the config's values into what SB3 takes: training builds the model
with them, and :mod:`.sb3_files` passes them as ``custom_objects`` when it loads a model, so the
pickled objects SB3 stores in the zip are never unpickled.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from stable_baselines3.common.noise import ActionNoise
    from stable_baselines3.common.utils import LinearSchedule

#: Hyper-parameters that SB3 accepts as a schedule (a callable of ``progress_remaining``).
SCHEDULED = ("learning_rate", "clip_range", "clip_range_vf")
#: Prefix of a linear schedule in a config value (``lin_0.0003``).
LINEAR_PREFIX = "lin_"
#: Config keys of the action noise (consumed by shoal, not passed to SB3 as such).
NOISE_KEYS = ("noise_type", "noise_std")
#: Values of ``noise_type``.
NOISE_TYPES = ("normal", "ornstein-uhlenbeck")


def parse_schedule(field: str, value: str) -> LinearSchedule:
    """The schedule of a ``lin_<x>`` string (``x`` a positive finite number); ``ValueError``
    naming ``field`` otherwise."""
    if not value.startswith(LINEAR_PREFIX):
        raise ValueError(f"{field}: expected a number or {LINEAR_PREFIX}<number> (a linear decay to 0), got {value!r}")
    try:
        start = float(value[len(LINEAR_PREFIX) :])
    except ValueError:
        raise ValueError(f"{field}: {value!r} is not {LINEAR_PREFIX}<number>") from None
    if not math.isfinite(start) or start <= 0:
        raise ValueError(f"{field}: the start of {value!r} must be a positive finite number")
    from stable_baselines3.common.utils import LinearSchedule  # SB3 is imported only where it is used

    return LinearSchedule(start=start, end=0.0, end_fraction=1.0)


def check_noise(hyper: dict[str, Any], takes_action_noise: bool, section: str = "config.hyperparams") -> None:
    """``ValueError`` naming the field for invalid noise keys (see the module docstring); an
    ``action_noise`` object cannot be written in YAML and is refused in favour of the two keys."""
    if "action_noise" in hyper:
        raise ValueError(f"{section}.action_noise: give noise_type ({' | '.join(NOISE_TYPES)}) and noise_std instead")
    given = [k for k in NOISE_KEYS if k in hyper]
    if not given:
        return
    if not takes_action_noise:
        raise ValueError(f"{section}.{given[0]}: action noise is for sac and td3 (this algorithm takes none)")
    if len(given) != 2:
        raise ValueError(f"{section}: noise_type and noise_std go together (got only {given[0]})")
    if hyper["noise_type"] not in NOISE_TYPES:
        raise ValueError(f"{section}.noise_type: expected one of {NOISE_TYPES}, got {hyper['noise_type']!r}")
    std = hyper["noise_std"]
    if isinstance(std, bool) or not isinstance(std, int | float) or not math.isfinite(std) or std <= 0:
        raise ValueError(f"{section}.noise_std: expected a positive finite number, got {std!r}")


def action_noise(hyper: dict[str, Any], action_dim: int) -> ActionNoise | None:
    """The SB3 noise object of the config's ``noise_type`` and ``noise_std`` (``None`` without them)."""
    if "noise_type" not in hyper:
        return None
    from stable_baselines3.common.noise import NormalActionNoise, OrnsteinUhlenbeckActionNoise

    mean, sigma = np.zeros(action_dim), float(hyper["noise_std"]) * np.ones(action_dim)
    if hyper["noise_type"] == "normal":
        return NormalActionNoise(mean=mean, sigma=sigma)
    return OrnsteinUhlenbeckActionNoise(mean=mean, sigma=sigma)


def sb3_hyperparams(hyper: dict[str, Any], action_dim: int | None = None,
                    section: str = "config.hyperparams") -> dict[str, Any]:  # fmt: skip
    """A copy of ``hyper`` as SB3 takes it: every ``lin_<x>`` string of :data:`SCHEDULED` replaced by its
    schedule, the noise keys replaced by ``action_noise`` (built when ``action_dim`` is given)."""
    out = {k: v for k, v in hyper.items() if k not in NOISE_KEYS}
    for key in SCHEDULED:
        if isinstance(out.get(key), str):
            out[key] = parse_schedule(f"{section}.{key}", out[key])
    if action_dim is not None and "noise_type" in hyper:
        out["action_noise"] = action_noise(hyper, action_dim)
    return out
