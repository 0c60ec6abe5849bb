"""Trained Stable-Baselines3 policies as evaluation policies (``--policy sb3:RUN_DIR``).

An :class:`SB3Policy` is an :class:`~.env_policy.EnvBackedPolicy`: it is measured with
exactly the metrics of the analytic baselines, on its own env core kept bit-identical to
the rollout's world.

A policy folder holds ``config.yaml`` (the training config) and a model
(``best_model.zip``, else ``final_model.zip``, else ``model.zip``) with its VecNormalize
statistics (``best_vecnormalize.npz`` / ``final_vecnormalize.npz`` / ``vecnormalize.npz``).
Nothing in it is unpickled (:mod:`.sb3_files`); a folder of an older shoal with pickled
``*.pkl`` statistics needs ``--trust-pickle`` (or a one-time migration). The shipped
``residual-ppo`` policy is such a folder inside the package.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import numpy as np

from .env_policy import EnvBackedPolicy
from .results_io import fingerprint
from .sb3_files import check_model_file, find_normalization, load_model, load_vecnormalize
from .trust import require

#: Policies shipped with the package: name -> folder under ``shoal/baselines/models``.
SHIPPED = {"residual-ppo": "residual_ppo", "residual-ppo-cbf": "residual_ppo_cbf"}
_MODEL_FILES = ("best_model.zip", "final_model.zip", "model.zip")


def shipped_dir(name: str) -> Path:
    return Path(str(resources.files("shoal.baselines") / "models" / SHIPPED[name]))


def resolve_policy_dir(policy: str) -> Path | None:
    """The folder of an ``sb3:PATH`` or shipped policy name, ``None`` for other names.

    Raises ``ValueError`` when the folder or its files are missing, or when its
    statistics are pickled and ``--trust-pickle`` was not given."""
    if policy in SHIPPED:
        path = shipped_dir(policy)
    elif policy.startswith("sb3:"):
        path = Path(policy[4:])
    else:
        return None
    if not (path / "config.yaml").is_file():
        raise ValueError(f"policy {policy!r}: {path} has no config.yaml (not a shoal-train run folder)")
    model = model_file(path)
    if model is None:
        raise ValueError(f"policy {policy!r}: no model file in {path} (looked for {list(_MODEL_FILES)})")
    read_policy_config(path, policy)
    check_model_file(model)  # a corrupt or pickled model fails here, before any episode
    norm = find_normalization(model)
    if norm is not None and norm.suffix == ".pkl":
        require("pickle", f"policy {policy!r}: {norm} (pickled statistics of an older shoal; convert them once "
                          f"with python -m shoal.baselines.sb3_files --trust-pickle {path})")  # fmt: skip
    return path


def read_policy_config(policy_dir: Path, name: str) -> dict:
    """The training config of a policy folder (``yaml.safe_load``), checked for the keys
    evaluation needs; ``ValueError`` naming the file otherwise."""
    import yaml

    path = policy_dir / "config.yaml"
    try:
        config = yaml.safe_load(path.read_text())
    except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
        raise ValueError(f"policy {name!r}: cannot read {path}: {' '.join(str(exc).split())}") from None
    if not isinstance(config, dict) or config.get("algo") not in ("ppo", "sac", "td3") or not isinstance(
        config.get("scenario"), str
    ):
        raise ValueError(f"policy {name!r}: {path} is not a shoal-train SB3 config (needs algo and scenario)")
    return config


def model_file(policy_dir: Path) -> Path | None:
    """The model a policy folder is evaluated with (the first of ``_MODEL_FILES``)."""
    return next((policy_dir / m for m in _MODEL_FILES if (policy_dir / m).is_file()), None)


def policy_fingerprint(policy_dir: Path) -> str:
    """Content hash of what :class:`SB3Policy` reads from ``policy_dir``."""
    model = model_file(policy_dir)
    files = [policy_dir / "config.yaml", model, find_normalization(model)]
    return fingerprint([f for f in files if f is not None])


class SB3Policy(EnvBackedPolicy):
    """A trained SB3 model driving one environment of a rollout."""

    def __init__(
        self, policy_dir: str | Path, name: str = "sb3", deterministic: bool = True, torch_threads: int | None = 1
    ) -> None:
        """``torch_threads``: torch's intra-op threads for this process (``None`` leaves them
        as they are). One by default: the shipped policies are 64 x 64 MLPs, and with two
        threads on the shared 2-core machine a forward pass of 4 rows took 16 ms instead
        of 0.3 ms (as in ``shoal-train --torch-threads``, whose default is 1 as well)."""
        if torch_threads is not None and (isinstance(torch_threads, bool) or not isinstance(torch_threads, int)
                                          or torch_threads < 1):  # fmt: skip
            raise ValueError(f"torch_threads: expected a positive integer or None, got {torch_threads!r}")
        try:
            import stable_baselines3  # noqa: F401
            import torch

            from shoal.envs.vec_env import UnionBoundaryVecEnv
        except ImportError as exc:
            raise ImportError(
                f"policy {name!r} needs the training extra: pip install 'shoal[train]' ({exc})"
            ) from exc

        if torch_threads is not None:
            torch.set_num_threads(torch_threads)
        self.policy_dir = Path(policy_dir)
        config = read_policy_config(self.policy_dir, name)
        super().__init__(name, config)
        self.deterministic = deterministic
        model = model_file(self.policy_dir)
        if model is None:
            raise ValueError(f"policy {name!r}: no model file in {self.policy_dir}")
        # The spaces (and the wrapper of the statistics) come from the config's env, never from the files.
        venv = UnionBoundaryVecEnv(n_envs=1, scenario=config["scenario"], residual=bool(config.get("residual")),
                                   **config.get("env_kwargs", {}))  # fmt: skip
        self.model = load_model(config["algo"], model, env=venv, config=config)
        norm = find_normalization(model)
        self.obs_normalizer = None if norm is None else load_vecnormalize(norm, venv)

    def reset(self, batch_shape, rng=None, nominal=None) -> None:
        super().reset(batch_shape, rng, nominal)
        trained, here = self.model.observation_space.shape[-1], self.core.observation.shape[-1]
        if trained != here:
            raise ValueError(
                f"policy {self.name!r} was trained on observations of {trained} values (scenario "
                f"{self.config['scenario']!r}); scenario {self._scenario.name!r} gives {here} (its obstacle or "
                "link fields differ): evaluate it on scenarios with the observation it was trained on"
            )

    def actions(self, obs: np.ndarray) -> np.ndarray:
        if self.obs_normalizer is not None:
            obs = self.obs_normalizer.normalize_obs(obs)
        action, _ = self.model.predict(obs, deterministic=self.deterministic)
        return action

    def batch_actions(self, obs: np.ndarray) -> np.ndarray:
        """One shared (parameter-sharing) policy: every vehicle of every environment in
        one forward pass, ``obs (B, N, d)`` as ``B N`` rows."""
        b, n, d = obs.shape
        return np.asarray(self.actions(obs.reshape(b * n, d)), dtype=float).reshape(b, n, 6)
