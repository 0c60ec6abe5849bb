"""What a step of the union-boundary core reports, and the info dicts built from it.

:class:`StepOutput` holds the batched arrays of one :meth:`UnionBoundaryCore.step`;
:meth:`StepOutput.agent_infos` turns them into the per-agent info dicts of the
PettingZoo env and the VecEnv (``info_level="full"``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

Array = NDArray[np.float64]


@dataclass
class StepOutput:
    """What :meth:`UnionBoundaryCore.step` returns, batched over environments."""

    obs: NDArray[np.float32]  # (B, N, obs_dim)
    reward: Array  # (B, N)
    terminated: NDArray[np.bool_]  # (B,)
    truncated: NDArray[np.bool_]  # (B,)
    reward_terms: dict[str, Array]  # name -> (B, N)
    union_potential: Array  # (B, N) raw P_T (true state)
    on_boundary: NDArray[np.bool_]  # (B, N)
    collisions: NDArray[np.int64]  # (B, N)
    clipped_actions: NDArray[np.int64]  # (B, N) action components clipped this step
    termination_reason: list[str] = field(default_factory=list)  # (B,)
    steps: NDArray[np.int64] | None = None  # (B,)

    def agent_infos(self) -> list[list[dict[str, Any]]]:
        """``infos[b][i]``: :meth:`agent_info` of every vehicle (built in bulk)."""
        terms = {k: v.tolist() for k, v in self.reward_terms.items()}
        p_t = self.union_potential.tolist()
        on_b = self.on_boundary.tolist()
        coll = self.collisions.tolist()
        clip = self.clipped_actions.tolist()
        steps = self.steps.tolist() if self.steps is not None else [0] * len(p_t)
        n = len(p_t[0]) if p_t else 0
        return [
            [
                {
                    "reward_terms": {k: v[b][i] for k, v in terms.items()},
                    "union_potential": p_t[b][i],
                    "on_boundary": on_b[b][i],
                    "collisions": coll[b][i],
                    "clipped_actions": clip[b][i],
                    "termination_reason": self.termination_reason[b],
                    "steps": steps[b],
                }
                for i in range(n)
            ]
            for b in range(len(p_t))
        ]

    def agent_info(self, b: int, i: int) -> dict[str, Any]:
        """The info dict of vehicle ``i`` of environment ``b`` (plain Python values)."""
        return {
            "reward_terms": {k: float(v[b, i]) for k, v in self.reward_terms.items()},
            "union_potential": float(self.union_potential[b, i]),
            "on_boundary": bool(self.on_boundary[b, i]),
            "collisions": int(self.collisions[b, i]),
            "clipped_actions": int(self.clipped_actions[b, i]),
            "termination_reason": self.termination_reason[b],
            "steps": int(self.steps[b]) if self.steps is not None else 0,
        }
