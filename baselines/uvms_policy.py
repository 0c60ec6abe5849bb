"""Trained SB3 policies on the vehicle-manipulator as evaluation policies (``--policy sb3:RUN_DIR``).

A :class:`UVMSTrainedPolicy` is the UVMS counterpart of :class:`~.sb3_policy.SB3Policy`: a
``shoal-train --env uvms`` run folder (or a shipped name of :data:`UVMS_SHIPPED`) whose model
drives episodes recorded by :func:`~shoal.envs.uvms_sim.simulate_uvms_batch`, so it is measured by
exactly the recording and metrics of the analytic UVMS policies. Residual policies only
(``residual: true``): the recording is the analytic law's.

It owns a :class:`~shoal.envs.uvms_core.UVMSCore` of one environment per episode (the env it was
trained on, ``env_kwargs`` of its config, on the evaluated scenario, environment ``b`` seeded with
episode ``b``'s seed): the core draws the episodes (current, nominal model, force limits,
measurement noise) exactly as the analytic policies' rollouts draw them from the same seeds, provides
the observation and the residual scale, and its world is the one recorded
(``world=policy.core.world, advance=policy.advance``), so the physics runs once.
The core does not end the episode early (``max_vehicle_distance = 1e9`` m, no ``init_noise``):
the rollout runs the scenario's whole duration. Nothing in a policy folder is unpickled.
"""

from __future__ import annotations

from collections.abc import Sequence
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from shoal.envs.tasks.uvms_scenarios import UVMSScenario
from shoal.envs.uvms_core import UVMSCore

from .sb3_files import find_normalization, load_model, load_vecnormalize
from .sb3_policy import SHIPPED, model_file, read_policy_config, resolve_policy_dir

__all__ = ["UVMS_SHIPPED", "DivergedInBatch", "UVMSTrainedPolicy", "is_trained_policy", "resolve_trained_policy"]

#: Trained UVMS policies shipped with the package: name -> folder under ``shoal/baselines/models``
#: (listed and accepted once the folder holds a model).
UVMS_SHIPPED = {"uvms-residual-ppo": "uvms_residual_ppo", "uvms-residual-margin-ppo": "uvms_residual_margin_ppo"}
#: Options of the training env that the evaluation replaces (the episode is the evaluated scenario's).
_EVAL_FIXED = {"init_noise": 0.0, "max_vehicle_distance": 1e9}


def shipped_uvms() -> list[str]:
    """The shipped UVMS policy names whose folder holds a model in this install."""
    return [n for n, d in UVMS_SHIPPED.items() if model_file(_shipped_dir(n)) is not None]


def _shipped_dir(name: str) -> Path:
    return Path(str(resources.files("shoal.baselines") / "models" / UVMS_SHIPPED[name]))


def is_trained_policy(name: Any) -> bool:
    """Whether ``name`` names a trained SB3 policy (``sb3:PATH`` or a shipped name; the multi-AUV ones are
    refused by :func:`resolve_trained_policy` with their env named)."""
    return isinstance(name, str) and (name.startswith("sb3:") or name in UVMS_SHIPPED or name in SHIPPED)


def resolve_trained_policy(name: str) -> Path:
    """The folder of a trained UVMS policy; ``ValueError`` naming what is wrong (no folder, no
    model, not a ``--env uvms`` run, a shipped name without its model in this install)."""
    if name in UVMS_SHIPPED:
        folder = _shipped_dir(name)
        if model_file(folder) is None:
            raise ValueError(f"policy {name!r}: not shipped with this install yet (no model in {folder}); "
                             "train one with shoal-train --env uvms --residual and use sb3:RUN_DIR")  # fmt: skip
    else:
        folder = resolve_policy_dir(name)
    config = read_policy_config(folder, name)
    if config.get("env") != "uvms":
        raise ValueError(f"policy {name!r}: {folder} was trained on env {config.get('env', 'union-boundary')!r}, "
                         "not on the UVMS (env: uvms); evaluate it on a multi-AUV scenario")  # fmt: skip
    if not config.get("residual"):
        raise ValueError(f"policy {name!r}: a direct-force UVMS policy (residual: false); the UVMS evaluation "
                         "records the analytic law it corrects, so it evaluates residual policies only")  # fmt: skip
    return folder


class DivergedInBatch(RuntimeError):
    """An environment of a batch diverged while the others go on: its core cannot be stepped again
    (:func:`~.uvms_rollout.evaluate_episodes` then runs the batch's episodes one by one)."""


class UVMSTrainedPolicy:
    """A trained UVMS policy driving the episodes of one :func:`~shoal.envs.uvms_sim.simulate_uvms_batch` run.

    Args:
        folder: a ``shoal-train --env uvms`` run folder (``config.yaml``, a model, its statistics).
        deterministic: the policy's mean action (default) or samples.
    """

    def __init__(self, folder: str | Path, name: str = "sb3", deterministic: bool = True) -> None:
        self.folder = Path(folder)
        self.name = name
        self.config = read_policy_config(self.folder, name)
        self.deterministic = deterministic
        # the spaces come from the config's env, never from the files
        from shoal.envs.uvms_vec_env import UVMSVecEnv

        venv = UVMSVecEnv(n_envs=1, scenario=self.config["scenario"], action_mode="residual", **self._core_kwargs())
        model = model_file(self.folder)
        if model is None:
            raise ValueError(f"policy {name!r}: no model file in {self.folder}")
        self.model = load_model(self.config["algo"], model, env=venv, config=self.config)
        norm = find_normalization(model)
        self.obs_normalizer = None if norm is None else load_vecnormalize(norm, venv)
        self.core: UVMSCore | None = None

    def _core_kwargs(self) -> dict[str, Any]:
        kwargs = dict(self.config.get("env_kwargs", {}))
        for key in ("scenario_options", "duration", "controller_overrides"):  # the evaluated scenario's
            kwargs.pop(key, None)
        return kwargs

    def start(self, scenario: UVMSScenario, seed: int | Sequence[int],
              controller_overrides: dict[str, Any] | None = None) -> None:  # fmt: skip
        """Begin an episode of ``scenario`` seeded ``seed``, or one per seed of a sequence (a batch;
        the rollout's world draws from the same seeds), with the rollout's ``controller_overrides``
        (the law the residual corrects)."""
        seeds = [int(seed)] if isinstance(seed, int | np.integer) else [int(s) for s in seed]
        self.core = UVMSCore(scenario, len(seeds), "residual", duration=scenario.duration,
                             controller_overrides=controller_overrides or None,
                             **{**self._core_kwargs(), **_EVAL_FIXED})  # fmt: skip
        self._obs = self.core.reset_all([np.random.default_rng(s) for s in seeds])[0]

    def advance(self, world: Any) -> np.ndarray:
        """One step of the episode: the policy acts on its core's observation and the core steps its world
        (the law plus the residual, the measurement noise of the env); returns the newly diverged mask
        ``(B,)``. ``world`` must be the core's own (:func:`~shoal.envs.uvms_sim.simulate_uvms_batch` records
        it with ``world=policy.core.world, advance=policy.advance``)."""
        core = self.core
        if core is None:
            raise RuntimeError(f"{self.name}: call start(scenario, seed) first")
        if world is not core.world:
            raise RuntimeError(f"{self.name}: advance() steps the world of its own core, not another")
        if np.any(core.done):  # only a diverged environment ends before the rollout does (_EVAL_FIXED)
            raise DivergedInBatch(f"{self.name}: environment(s) {np.flatnonzero(core.done).tolist()} diverged")
        obs = self._obs
        if self.obs_normalizer is not None:
            obs = self.obs_normalizer.normalize_obs(obs)
        # One forward pass per environment: torch's product of a batch rounds differently from that of a
        # single row (float32, ~6e-7), and a batch of episodes must give the single-episode numbers exactly.
        action = np.concatenate([self.model.predict(obs[b : b + 1], deterministic=self.deterministic)[0]
                                 for b in range(core.n_envs)])  # fmt: skip
        a = np.clip(np.asarray(action, dtype=float).reshape(core.n_envs, -1), -1.0, 1.0)
        res = core.step(a)
        self._obs = res["obs"]
        return res["diverged"]
