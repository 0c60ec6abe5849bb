"""Trained Stable-Baselines3 policies as evaluation policies (``--policy sb3:RUN_DIR``).

An :class:`SB3Policy` is an :class:`~.env_policy.EnvBackedPolicy`: it is measured with
exactly the metrics of the analytic baselines, on its own env core kept bit-identical to
the rollout's world.

A policy folder holds ``config.yaml`` (the training config) and a model
(``best_model.zip``, else ``final_model.zip``, else ``model.zip``) with its VecNormalize
statistics (``best_vecnormalize.pkl`` / ``final_vecnormalize.pkl`` / ``vecnormalize.pkl``).
The shipped ``residual-ppo`` policy is such a folder inside the package.
"""

from __future__ import annotations

import pickle
from importlib import resources
from pathlib import Path

import numpy as np

from .env_policy import EnvBackedPolicy

#: Policies shipped with the package: name -> folder under ``shoal/baselines/models``.
SHIPPED = {"residual-ppo": "residual_ppo"}
_MODEL_FILES = (("best_model.zip", "best_vecnormalize.pkl"), ("final_model.zip", "final_vecnormalize.pkl"),
                ("model.zip", "vecnormalize.pkl"))  # fmt: skip


def shipped_dir(name: str) -> Path:
    return Path(str(resources.files("shoal.baselines") / "models" / SHIPPED[name]))


def resolve_policy_dir(policy: str) -> Path | None:
    """The folder of an ``sb3:PATH`` or shipped policy name, ``None`` for other names.

    Raises ``ValueError`` when the folder or its files are missing."""
    if policy in SHIPPED:
        path = shipped_dir(policy)
    elif policy.startswith("sb3:"):
        path = Path(policy[4:])
    else:
        return None
    if not (path / "config.yaml").is_file():
        raise ValueError(f"policy {policy!r}: {path} has no config.yaml (not a shoal-train run folder)")
    if not any((path / m).is_file() for m, _ in _MODEL_FILES):
        raise ValueError(f"policy {policy!r}: no model file in {path} (looked for {[m for m, _ in _MODEL_FILES]})")
    return path


class SB3Policy(EnvBackedPolicy):
    """A trained SB3 model driving one environment of a rollout."""

    def __init__(self, policy_dir: str | Path, name: str = "sb3", deterministic: bool = True) -> None:
        try:
            import yaml
            from stable_baselines3 import PPO, SAC, TD3
        except ImportError as exc:
            raise ImportError(
                f"policy {name!r} needs the training extra: pip install 'shoal[train]' ({exc})"
            ) from exc

        self.policy_dir = Path(policy_dir)
        with open(self.policy_dir / "config.yaml") as fh:
            super().__init__(name, yaml.safe_load(fh))
        self.deterministic = deterministic
        model_file, norm_file = next((m, n) for m, n in _MODEL_FILES if (self.policy_dir / m).is_file())
        cls = {"ppo": PPO, "sac": SAC, "td3": TD3}[self.config["algo"]]
        try:
            self.model = cls.load(self.policy_dir / model_file, device="cpu")
        except Exception as exc:
            raise ValueError(f"policy {self.policy_dir / model_file}: cannot load model: {exc}") from exc
        self.obs_normalizer = None
        if (self.policy_dir / norm_file).is_file():
            with open(self.policy_dir / norm_file, "rb") as fh:
                self.obs_normalizer = pickle.load(fh)

    def actions(self, obs: np.ndarray) -> np.ndarray:
        if self.obs_normalizer is not None:
            obs = self.obs_normalizer.normalize_obs(obs)
        action, _ = self.model.predict(obs, deterministic=self.deterministic)
        return action
