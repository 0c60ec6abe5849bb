"""The episode driver shared by every UVMS policy that acts through the env core (a residual on a law).

A :class:`UVMSResidualAgent` owns a :class:`~shoal.envs.uvms_core.UVMSCore` of one environment per
episode (environment ``b`` seeded with episode ``b``'s seed): the core draws the episodes (current,
nominal model, force limits, measurement noise) exactly as the analytic policies' rollouts draw them
from the same seeds, computes the observation, scales the action by its ``residual_scale`` and steps
its world, which is the one recorded by :func:`~shoal.envs.uvms_sim.simulate_uvms_batch`
(``world=agent.core.world, advance=agent.advance``), so the physics runs once. The core does not end
the episode early (``max_vehicle_distance = 1e9`` m, no ``init_noise``): the rollout runs the
scenario's whole duration. Subclasses say what acts (:meth:`UVMSResidualAgent.act`): a trained SB3
model (:class:`~.uvms_policy.UVMSTrainedPolicy`) or a fixed feedback law
(:class:`~.uvms_feedback.UVMSOffsetFeedback`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from shoal.envs.tasks.uvms_scenarios import UVMSScenario
from shoal.envs.uvms_core import UVMSCore

__all__ = ["DivergedInBatch", "UVMSResidualAgent"]

#: Options of the env core that the evaluation fixes (the episode is the evaluated scenario's).
EVAL_FIXED = {"init_noise": 0.0, "max_vehicle_distance": 1e9}


class DivergedInBatch(RuntimeError):
    """An environment of a batch diverged while the others go on: its core cannot be stepped again
    (:func:`~.uvms_rollout.evaluate_episodes` then runs the batch's episodes one by one)."""


class UVMSResidualAgent:
    """Drives the episodes of one :func:`~shoal.envs.uvms_sim.simulate_uvms_batch` run through an env core.

    Args:
        name: the policy's name in messages and results.
        core_kwargs: :class:`~shoal.envs.uvms_core.UVMSCore` options of the agent's env (reward terms,
            ``residual_scale``, observation features); the scenario, duration and controller overrides
            are the evaluated scenario's.
    """

    def __init__(self, name: str, core_kwargs: dict[str, Any] | None = None) -> None:
        self.name = name
        kwargs = dict(core_kwargs or {})
        for key in ("scenario_options", "duration", "controller_overrides"):  # the evaluated scenario's
            kwargs.pop(key, None)
        self.core_kwargs = kwargs
        self.core: UVMSCore | None = None
        self._obs: np.ndarray | None = None

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Actions ``(B, 6 + n)`` in ``[-1, 1]`` (times the core's ``residual_scale``: N, N m) for the
        core's observations ``(B, obs)``."""
        raise NotImplementedError

    def start(self, scenario: UVMSScenario, seed: int | Sequence[int],
              controller_overrides: dict[str, Any] | None = None) -> None:  # fmt: skip
        """Begin an episode of ``scenario`` seeded ``seed``, or one per seed of a sequence (a batch;
        the rollout's world draws from the same seeds), with the rollout's ``controller_overrides``
        (the law the residual corrects)."""
        seeds = [int(seed)] if isinstance(seed, int | np.integer) else [int(s) for s in seed]
        self.core = UVMSCore(scenario, len(seeds), "residual", duration=scenario.duration,
                             controller_overrides=controller_overrides or None,
                             **{**self.core_kwargs, **EVAL_FIXED})  # fmt: skip
        self._obs = self.core.reset_all([np.random.default_rng(s) for s in seeds])[0]

    def advance(self, world: Any) -> np.ndarray:
        """One step of the episode: the agent acts on its core's observation and the core steps its world
        (the law plus the residual, 0 before the scenario's ``residual_start``; the measurement noise of the
        env); returns the newly diverged mask ``(B,)``. ``world`` must be the core's own
        (:func:`~shoal.envs.uvms_sim.simulate_uvms_batch` records it with ``world=agent.core.world,
        advance=agent.advance``)."""
        core = self.core
        if core is None or self._obs is None:
            raise RuntimeError(f"{self.name}: call start(scenario, seed) first")
        if world is not core.world:
            raise RuntimeError(f"{self.name}: advance() steps the world of its own core, not another")
        if np.any(core.done):  # only a diverged environment ends before the rollout does (EVAL_FIXED)
            raise DivergedInBatch(f"{self.name}: environment(s) {np.flatnonzero(core.done).tolist()} diverged")
        action = np.array(self.act(self._obs), dtype=float).reshape(core.n_envs, -1)
        waiting = core.env_steps * core.scenario.env_dt < core.scenario.residual_start - 1e-9
        action[waiting] = 0.0  # the law alone until the scenario's residual_start (s)
        res = core.step(np.clip(action, -1.0, 1.0))
        self._obs = res["obs"]
        return res["diverged"]
