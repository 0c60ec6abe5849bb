"""Trained policies as evaluation policies: the part SB3 and RLlib policies share.

An :class:`EnvBackedPolicy` has the controller interface that :func:`~.rollout.rollout`
drives, so a trained policy is measured with exactly the metrics of the analytic
baselines. It owns a one-environment :class:`~shoal.envs.union_boundary_core.UnionBoundaryCore`
seeded like the rollout's world: both worlds receive the same forces and draw the same
noise, so they stay bit-identical (checked at every step), and the core provides the
observation the policy was trained on (and, for residual policies, the controller force
it corrects). Subclasses only map observations to normalised actions.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from shoal.controllers.base import Controller
from shoal.envs.physics.state import VehicleState
from shoal.envs.tasks.scenarios import Scenario
from shoal.envs.tasks.task import PoseReference
from shoal.envs.union_boundary_core import UnionBoundaryCore, split_kwargs


class EnvBackedPolicy(Controller):
    """A trained policy driving one environment of a rollout through its own env core.

    Args:
        name: the policy's name in results.
        config: the training config (its ``env_kwargs`` and ``residual`` shape the
            observation; its scenario overrides do not apply: the policy runs on the
            rollout's scenario).
    """

    def __init__(self, name: str, config: dict[str, Any]) -> None:
        super().__init__()
        self.name = name
        self.config = config
        self.core: UnionBoundaryCore | None = None
        self._scenario: Scenario | None = None
        self._seeds: list[int | None] | None = None

    def attach(self, scenario: Scenario, seed: int | Sequence[int | None] | None) -> None:
        """Called by the rollout before :meth:`reset`: the episode's scenario and seed (a
        list of seeds for a batch of episodes, :func:`~.rollout.rollouts`)."""
        seeds = list(seed) if isinstance(seed, Sequence) else [seed]
        self._scenario, self._seeds = scenario, seeds

    def reset(self, batch_shape, rng=None, nominal=None) -> None:
        super().reset(batch_shape, rng, nominal)
        if self._scenario is None or self._seeds is None or batch_shape[0] != len(self._seeds):
            raise ValueError(
                f"{type(self).__name__} drives the environments of a rollout: attach(scenario, seeds) with one "
                f"seed per environment first (batch shape {tuple(batch_shape)})"
            )
        env_kwargs, _ = split_kwargs(self.config.get("env_kwargs", {}))
        env_kwargs.pop("info_level", None)  # a VecEnv option, not the core's
        residual = bool(self.config.get("residual"))
        self.core = UnionBoundaryCore(self._scenario, len(self._seeds), residual=residual, **env_kwargs)
        self.core.reset(self._seeds)

    def actions(self, obs: np.ndarray) -> np.ndarray:
        """Normalised actions ``(N, 6)`` in ``[-1, 1]`` for the observations ``obs (N, d)``
        of one environment."""
        raise NotImplementedError

    def batch_actions(self, obs: np.ndarray) -> np.ndarray:
        """Actions ``(B, N, 6)`` for the observations ``obs (B, N, d)`` of ``B``
        environments: :meth:`actions` per environment (a subclass whose policy is the same
        for every row may evaluate them at once)."""
        return np.stack([np.asarray(self.actions(o), dtype=float).reshape(-1, 6) for o in obs])

    def compute(self, state: VehicleState, reference: PoseReference, t: float) -> np.ndarray:
        core = self.core
        if not np.array_equal(core.measured, state.data):
            raise RuntimeError(f"{type(self).__name__}: its environment diverged from the rollout's world")
        obs = core.observation
        a = np.asarray(self.batch_actions(obs), dtype=float).reshape(obs.shape[0], -1, 6)
        a = np.clip(a, -1.0, 1.0)
        tau = core.force_for(a)
        core.step(a)
        return tau
