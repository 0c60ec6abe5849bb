"""Trained RLlib policies as evaluation policies (``--policy rllib:CHECKPOINT``).

``CHECKPOINT`` is an RLlib run folder of ``shoal-train --backend rllib`` (its
``best/`` checkpoint, else ``final/``, else the last one in ``checkpoints/``) or one of
those algorithm checkpoints itself (a folder with ``rllib_checkpoint.json`` and the
``shoal_config.yaml`` the trainer puts next to it). Only the RL modules are loaded
(``RLModule.from_checkpoint`` of ``learner_group/learner/rl_module/<module>``): no Ray
cluster is started for evaluation.

Like :class:`~.sb3_policy.SB3Policy`, an :class:`RLlibPolicy` is an
:class:`~.env_policy.EnvBackedPolicy`: its own env core, checked bit-identical to the
rollout's world at every step, provides each agent's observation, the one the PettingZoo
env gave it during training. The action is the mean of the policy's
Gaussian (deterministic), clipped to ``[-1, 1]``.

RLlib reads its checkpoints with pickle (``class_and_ctor_args.pkl``, module states), so
a checkpoint can run code: it is loaded only under ``--trust-checkpoint``
(:func:`~.trust.trusting` ``("checkpoint")`` in Python); without it the policy is refused
before anything is read. With ``policies: shared`` every AUV
uses the module ``shared``; with ``per-agent`` AUV ``auv_i`` uses the module ``auv_i``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from .env_policy import EnvBackedPolicy
from .results_io import fingerprint
from .trust import require

#: Module id of the policy every agent shares (``policies: shared``).
SHARED_MODULE = "shared"
#: Policy layouts of an RLlib config.
POLICY_LAYOUTS = ("shared", "per-agent")
#: The shoal config stored inside every algorithm checkpoint the trainer writes.
CONFIG_FILE = "shoal_config.yaml"


def agent_ids(n_agents: int) -> list[str]:
    return [f"auv_{i}" for i in range(n_agents)]


def module_for(layout: str, agent: str) -> str:
    """The module id that drives ``agent`` under ``layout`` (``shared`` / ``per-agent``)."""
    if layout not in POLICY_LAYOUTS:
        raise ValueError(f"policies: expected one of {POLICY_LAYOUTS}, got {layout!r}")
    return SHARED_MODULE if layout == "shared" else agent


def _is_checkpoint(path: Path) -> bool:
    return (path / "rllib_checkpoint.json").is_file() and (path / CONFIG_FILE).is_file()


def latest_checkpoint(run_dir: Path) -> Path | None:
    """The last periodic checkpoint of a run folder (``checkpoints/state.json``), if any."""
    try:
        state = json.loads((Path(run_dir) / "checkpoints" / "state.json").read_text())
    except (OSError, ValueError):
        return None
    path = Path(run_dir) / "checkpoints" / str(state.get("checkpoint", ""))
    return path if state.get("checkpoint") and _is_checkpoint(path) else None


def resolve_checkpoint(policy: str) -> Path:
    """The algorithm checkpoint folder of ``rllib:PATH`` (see the module docstring).

    Raises ``ValueError`` naming what is missing."""
    if not policy.startswith("rllib:") or not policy[len("rllib:") :]:
        raise ValueError(f"policy {policy!r}: expected rllib:CHECKPOINT (a run folder or checkpoint)")
    path = Path(policy[len("rllib:") :])
    if not path.is_dir():
        raise ValueError(f"policy {policy!r}: checkpoint folder {path} does not exist")
    found = path if _is_checkpoint(path) else next((path / s for s in ("best", "final") if _is_checkpoint(path / s)),
                                                   None) or latest_checkpoint(path)  # fmt: skip
    if found is not None:
        require("checkpoint", f"policy {policy!r}: the RLlib checkpoint {found}")
        return found
    raise ValueError(
        f"policy {policy!r}: {path} is neither an RLlib checkpoint of shoal-train (rllib_checkpoint.json and "
        f"{CONFIG_FILE}) nor a run folder with best/, final/ or checkpoints/state.json"
    )


def checkpoint_fingerprint(policy: str) -> str:
    """Content hash of the checkpoint folder ``rllib:PATH`` resolves to."""
    return fingerprint([resolve_checkpoint(policy)])


def load_modules(checkpoint: Path, module_ids: list[str]) -> dict[str, Any]:
    """The RL modules ``module_ids`` of an algorithm checkpoint (for inference)."""
    from ray.rllib.core.rl_module.rl_module import RLModule

    require("checkpoint", f"the RLlib checkpoint {checkpoint}")
    modules = {}
    for mid in module_ids:
        path = Path(checkpoint) / "learner_group" / "learner" / "rl_module" / mid
        if not path.is_dir():
            raise ValueError(f"checkpoint {checkpoint}: no RL module {mid!r} (looked in {path})")
        try:
            modules[mid] = RLModule.from_checkpoint(path)
        except Exception as exc:
            raise ValueError(f"checkpoint {checkpoint}: cannot load RL module {mid!r}: {exc}") from exc
        modules[mid].eval()
    return modules


def module_actions(modules: dict[str, Any], layout: str, obs: np.ndarray) -> np.ndarray:
    """Deterministic actions ``(N, 6)`` in ``[-1, 1]`` of agents ``auv_0 ..`` for
    observations ``obs (N, d)``: the mean of each agent's module's Gaussian."""
    import torch
    from ray.rllib.core.columns import Columns

    obs = np.asarray(obs, dtype=np.float32)
    actions = np.zeros((obs.shape[0], 6))
    groups: dict[str, list[int]] = {}
    for i, agent in enumerate(agent_ids(obs.shape[0])):
        groups.setdefault(module_for(layout, agent), []).append(i)
    with torch.no_grad():
        for mid, rows in groups.items():
            out = modules[mid].forward_inference({Columns.OBS: torch.from_numpy(obs[rows])})
            dist = out[Columns.ACTION_DIST_INPUTS].numpy()
            actions[rows] = dist[:, : dist.shape[1] // 2]  # [mean, log_std] of a diagonal Gaussian
    return np.clip(actions, -1.0, 1.0)


class RLlibPolicy(EnvBackedPolicy):
    """A trained RLlib multi-agent policy driving one environment of a rollout."""

    def __init__(self, checkpoint: str | Path, name: str = "rllib") -> None:
        try:
            import ray.rllib  # noqa: F401
            import torch  # noqa: F401
            import yaml
        except ImportError as exc:
            raise ImportError(
                f"policy {name!r} needs the ray extra: pip install -c constraints.txt -e '.[ray]' ({exc})"
            ) from exc
        self.checkpoint = resolve_checkpoint(f"rllib:{checkpoint}")
        with open(self.checkpoint / CONFIG_FILE) as fh:
            super().__init__(name, yaml.safe_load(fh))
        self.layout = str(self.config.get("policies", "shared"))
        self._modules: dict[str, Any] | None = None

    def reset(self, batch_shape, rng=None, nominal=None) -> None:
        super().reset(batch_shape, rng, nominal)
        if self._modules is None:
            ids = sorted({module_for(self.layout, a) for a in agent_ids(self.core.n_vehicles)})
            self._modules = load_modules(self.checkpoint, ids)

    def actions(self, obs: np.ndarray) -> np.ndarray:
        return module_actions(self._modules, self.layout, obs)
