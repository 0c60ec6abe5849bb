"""Trained Stable-Baselines3 policies as evaluation policies (``--policy sb3:RUN_DIR``).

An :class:`SB3Policy` has the controller interface that :func:`~.rollout.rollout` drives,
so a trained policy is measured with exactly the metrics of the analytic baselines.
It owns a one-environment :class:`~shoal.envs.union_boundary_core.UnionBoundaryCore`
seeded like the rollout's world: both worlds receive the same forces and draw the same
noise, so they stay bit-identical (checked at every step), and the core provides the
observation the policy was trained on (and, for residual policies, the controller force
it corrects).

A policy folder holds ``config.yaml`` (the training config) and a model
(``best_model.zip``, else ``final_model.zip``, else ``model.zip``) with its VecNormalize
statistics (``best_vecnormalize.pkl`` / ``final_vecnormalize.pkl`` / ``vecnormalize.pkl``).
The shipped ``residual-ppo`` policy is such a folder inside the package.
"""

from __future__ import annotations

import pickle
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from shoal.controllers.base import Controller
from shoal.envs.physics.state import VehicleState
from shoal.envs.tasks.scenarios import Scenario
from shoal.envs.tasks.task import PoseReference
from shoal.envs.union_boundary_core import UnionBoundaryCore, split_kwargs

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


class SB3Policy(Controller):
    """A trained SB3 model driving one environment of a rollout."""

    def __init__(self, policy_dir: str | Path, name: str = "sb3", deterministic: bool = True) -> None:
        super().__init__()
        try:
            import yaml
            from stable_baselines3 import PPO, SAC, TD3
        except ImportError as exc:
            raise ImportError(
                f"policy {name!r} needs the training extra: pip install 'shoal[train]' ({exc})"
            ) from exc

        self.policy_dir = Path(policy_dir)
        self.name = name
        self.deterministic = deterministic
        with open(self.policy_dir / "config.yaml") as fh:
            self.config: dict[str, Any] = yaml.safe_load(fh)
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
        self.core: UnionBoundaryCore | None = None
        self._scenario: Scenario | None = None
        self._seed: int | None = None

    def attach(self, scenario: Scenario, seed: int | None) -> None:
        """Called by the rollout before :meth:`reset`: the episode's scenario and seed."""
        self._scenario, self._seed = scenario, seed

    def reset(self, batch_shape, rng=None, nominal=None) -> None:
        super().reset(batch_shape, rng, nominal)
        if batch_shape[0] != 1 or self._scenario is None:
            raise ValueError("SB3Policy drives one environment of a rollout (attach(scenario, seed) first)")
        # The env's own options of the training config; its scenario overrides do not apply:
        # the policy runs on the rollout's scenario.
        env_kwargs, _ = split_kwargs(self.config.get("env_kwargs", {}))
        env_kwargs.pop("info_level", None)
        self.core = UnionBoundaryCore(self._scenario, 1, residual=bool(self.config.get("residual")), **env_kwargs)
        self.core.reset([self._seed])

    def compute(self, state: VehicleState, reference: PoseReference, t: float) -> np.ndarray:
        core = self.core
        if not np.array_equal(core.measured, state.data):
            raise RuntimeError("SB3Policy: its environment diverged from the rollout's world")
        obs = core.observation[0]
        if self.obs_normalizer is not None:
            obs = self.obs_normalizer.normalize_obs(obs)
        action, _ = self.model.predict(obs, deterministic=self.deterministic)
        a = np.clip(np.asarray(action, dtype=float).reshape(1, -1, 6), -1.0, 1.0)
        tau = core.force_for(a)
        core.step(a)
        return tau
