"""Trained SB3 policies on the vehicle-manipulator as evaluation policies (``--policy sb3:RUN_DIR``).

A :class:`UVMSTrainedPolicy` is the UVMS counterpart of :class:`~.sb3_policy.SB3Policy`: a
``shoal-train --env uvms`` run folder (or a shipped name of :data:`UVMS_SHIPPED`) whose model
drives episodes recorded by :func:`~shoal.envs.uvms_sim.simulate_uvms_batch`, so it is measured by
exactly the recording and metrics of the analytic UVMS policies. Residual policies only
(``residual: true``): the recording is the analytic law's.

It drives its episodes through an env core (:class:`~.uvms_agent.UVMSResidualAgent`): the env it
was trained on (``env_kwargs`` of its config) on the evaluated scenario, environment ``b`` seeded with
episode ``b``'s seed, so it meets the analytic policies' episodes. Nothing in a policy folder is
unpickled.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from .sb3_files import find_normalization, load_model, load_vecnormalize
from .sb3_policy import SHIPPED, model_file, policy_fingerprint, read_policy_config, resolve_policy_dir
from .uvms_agent import DivergedInBatch, UVMSResidualAgent

__all__ = ["UVMS_SHIPPED", "UVMS_SHIPPED_ABOUT", "DivergedInBatch", "UVMSTrainedPolicy", "is_trained_policy",
           "resolve_trained_policy"]  # fmt: skip

#: Trained UVMS policies shipped with the package: name -> folder under ``shoal/baselines/models``
#: (listed and accepted once the folder holds a model). ``uvms-residual-ppo`` is the affine policy of
#: ``ppo_uvms-residual-linear-euler`` (30 minutes); the two others are earlier MLP recipes (60 and 72
#: minutes), kept so that the README's earlier rows stay reproducible; each folder's RESULTS.md says more.
UVMS_SHIPPED = {
    "uvms-residual-ppo": "uvms_residual_ppo",
    "uvms-residual-mlp-ppo": "uvms_residual_mlp_ppo",
    "uvms-residual-margin-ppo": "uvms_residual_margin_ppo",
}
#: One line per shipped policy for ``shoal-eval --list``.
UVMS_SHIPPED_ABOUT = {
    "uvms-residual-ppo": "shipped residual PPO on the adaptive-robust law (affine policy, 30 min of training)",
    "uvms-residual-mlp-ppo": "shipped residual PPO on the adaptive-robust law (MLP 64-64, 60 min; "
                             "uvms-residual-ppo before session 17)",
    "uvms-residual-margin-ppo": "shipped residual PPO on the adaptive-robust law (MLP 64-64, margin reward, 72 min)",
}  # fmt: skip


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


def trained_policy_fingerprint(name: Any) -> str | None:
    """SHA-256 of the files a trained UVMS policy is loaded from (``None`` for the analytic ones): the
    content key of cached results, so a retrained ``sb3:`` folder is evaluated again."""
    return policy_fingerprint(resolve_trained_policy(name)) if is_trained_policy(name) else None


class UVMSTrainedPolicy(UVMSResidualAgent):
    """A trained UVMS policy driving the episodes of one :func:`~shoal.envs.uvms_sim.simulate_uvms_batch` run.

    Args:
        folder: a ``shoal-train --env uvms`` run folder (``config.yaml``, a model, its statistics).
        deterministic: the policy's mean action (default) or samples.
    """

    def __init__(self, folder: str | Path, name: str = "sb3", deterministic: bool = True) -> None:
        self.folder = Path(folder)
        self.config = read_policy_config(self.folder, name)
        super().__init__(name, self.config.get("env_kwargs", {}))
        self.deterministic = deterministic
        # the spaces come from the config's env, never from the files
        from shoal.envs.uvms_vec_env import UVMSVecEnv

        venv = UVMSVecEnv(n_envs=1, scenario=self.config["scenario"], action_mode="residual", **self.core_kwargs)
        model = model_file(self.folder)
        if model is None:
            raise ValueError(f"policy {name!r}: no model file in {self.folder}")
        self.model = load_model(self.config["algo"], model, env=venv, config=self.config)
        norm = find_normalization(model)
        self.obs_normalizer = None if norm is None else load_vecnormalize(norm, venv)

    def act(self, obs: np.ndarray) -> np.ndarray:
        """The model's actions for the core's observations (normalised with the run's statistics)."""
        if self.obs_normalizer is not None:
            obs = self.obs_normalizer.normalize_obs(obs)
        # One forward pass per environment: torch's product of a batch rounds differently from that of a
        # single row (float32, ~6e-7), and a batch of episodes must give the single-episode numbers exactly.
        return np.concatenate([self.model.predict(obs[b : b + 1], deterministic=self.deterministic)[0]
                               for b in range(obs.shape[0])])  # fmt: skip
