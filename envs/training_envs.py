"""The batched SB3 ``VecEnv`` of each ``env`` of a training config: one small table.

:data:`TRAINING_ENVS` maps the ``env`` key of a ``shoal-train`` config (and of a trained
policy's ``config.yaml``) to how its VecEnv is built, which scenario names it takes, how many
policy slots one environment has and what the evaluation env changes. The trainer
(:mod:`shoal.train.sb3_trainer`), the config checks (:mod:`shoal.train.config`) and the
evaluation of trained policies (:mod:`shoal.baselines.sb3_policy`) all read it, so a new
system is one row.

* ``union-boundary``: :class:`~.vec_env.UnionBoundaryVecEnv` (one slot per vehicle, parameter
  sharing), scenarios of :mod:`.tasks.scenarios`; ``residual`` is its ``residual`` flag; the
  evaluation uses ``reward="dense"`` (model selection on the integrated region error).
* ``uvms``: :class:`~.uvms_vec_env.UVMSVecEnv` (one slot per environment), the scenarios of
  registry's ``list_scenarios("uvms")`` (``uvms-robust-disturbed`` for residual RL);
  ``residual`` selects ``action_mode="residual"`` (the analytic law plus the policy's
  correction), else ``"force"``; the evaluation env is the training one.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

__all__ = ["TRAINING_ENVS", "TrainingEnv", "training_env"]


def _auv_vec_env(n_envs: int, scenario: str, residual: bool, env_kwargs: dict[str, Any]):
    from .vec_env import UnionBoundaryVecEnv

    return UnionBoundaryVecEnv(n_envs=n_envs, scenario=scenario, residual=residual, **env_kwargs)


def _auv_check(scenario: str) -> None:
    from .tasks.scenarios import auv_scenario

    auv_scenario(scenario)


def _auv_slots(scenario: str) -> int:
    from .tasks.scenarios import auv_scenario

    return auv_scenario(scenario).n_vehicles


def _uvms_vec_env(n_envs: int, scenario: str, residual: bool, env_kwargs: dict[str, Any]):
    from .uvms_vec_env import UVMSVecEnv

    if "action_mode" in env_kwargs:
        raise ValueError("env_kwargs.action_mode: set by the config's residual flag (residual: true -> 'residual')")
    return UVMSVecEnv(n_envs=n_envs, scenario=scenario, action_mode="residual" if residual else "force", **env_kwargs)


def _uvms_check(scenario: str) -> None:
    from .tasks.scenarios import list_scenarios

    if scenario not in list_scenarios("uvms"):
        raise ValueError(f"unknown UVMS training scenario {scenario!r}; known: {list_scenarios('uvms')}")


@dataclass(frozen=True)
class TrainingEnv:
    """One ``env`` of a training config.

    Attributes:
        make: ``(n_envs, scenario, residual, env_kwargs) -> VecEnv`` (``env_kwargs`` validated by the env).
        check_scenario: ``ValueError`` for a scenario name the env does not take.
        slots: policy slots (agents) per environment of a scenario.
        eval_env_kwargs: what the evaluation env sets on top of the config's ``env_kwargs``.
        default_scenario: the scenario of a config that names none.
    """

    make: Callable[[int, str, bool, dict[str, Any]], Any]
    check_scenario: Callable[[str], None]
    slots: Callable[[str], int]
    eval_env_kwargs: dict[str, Any] = field(default_factory=dict)
    default_scenario: str = ""


#: ``env`` of a training config -> its VecEnv (see the module docstring).
TRAINING_ENVS: dict[str, TrainingEnv] = {
    "union-boundary": TrainingEnv(_auv_vec_env, _auv_check, _auv_slots, {"reward": "dense"}, "ismail2012-disturbed"),
    "uvms": TrainingEnv(_uvms_vec_env, _uvms_check, lambda scenario: 1, {}, "uvms-robust-disturbed"),
}


def training_env(name: Any) -> TrainingEnv:
    """The row of :data:`TRAINING_ENVS` (``None`` means ``union-boundary``, the configs of older runs);
    ``ValueError`` listing the valid names otherwise."""
    name = "union-boundary" if name is None else name
    if not isinstance(name, str) or name not in TRAINING_ENVS:
        raise ValueError(f"config.env: expected one of {tuple(TRAINING_ENVS)}, got {name!r}")
    return TRAINING_ENVS[name]
