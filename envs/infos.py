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
    extra: dict[str, Array] = field(default_factory=dict)  # name -> (B, N) float diagnostics

    def agent_infos(self) -> list[list[dict[str, Any]]]:
        """``infos[b][i]``: :meth:`agent_info` of every vehicle (built in bulk)."""
        terms = {k: v.tolist() for k, v in self.reward_terms.items()}
        p_t = self.union_potential.tolist()
        on_b = self.on_boundary.tolist()
        coll = self.collisions.tolist()
        clip = self.clipped_actions.tolist()
        steps = self.steps.tolist() if self.steps is not None else [0] * len(p_t)
        n = len(p_t[0]) if p_t else 0
        extra = {k: v.tolist() for k, v in self.extra.items()}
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
                    **{k: v[b][i] for k, v in extra.items()},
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
            **{k: float(v[b, i]) for k, v in self.extra.items()},
        }


#: Info levels of the PettingZoo and Gymnasium envs: ``"full"`` (the dicts above, with the
#: reason string and the nested reward terms) or ``"numeric"`` (:func:`numeric_keys`).
INFO_LEVELS = ("full", "numeric")

#: ``termination_code`` of ``"numeric"`` infos: index of the reason in this tuple.
TERMINATION_CODES = ("", "non_finite_state", "out_of_bounds", "collision")


def check_info_level(info_level: str, allowed: tuple[str, ...] = INFO_LEVELS) -> str:
    """``info_level`` itself, or a ``ValueError`` naming the allowed levels."""
    if info_level not in allowed:
        raise ValueError(f"info_level: expected one of {allowed}, got {info_level!r}")
    return info_level


def numeric_keys(reward_terms: tuple[str, ...], extra: tuple[str, ...] = ()) -> tuple[str, ...]:
    """Keys of a ``"numeric"`` info, the same at reset and at every step: ``union_potential``
    (raw ``P_T``, float), ``on_boundary`` (0/1), ``collisions`` and ``clipped_actions``
    (counts), ``steps``, ``termination_code`` (:data:`TERMINATION_CODES`), one
    ``reward_<term>`` float per reward term, then ``extra`` (floats)."""
    base = ("union_potential", "on_boundary", "collisions", "clipped_actions", "steps", "termination_code")
    return (*base, *(f"reward_{k}" for k in reward_terms), *extra)


#: Type of each ``"numeric"`` entry (everything not listed is a float).
_INT_KEYS = frozenset(("on_boundary", "collisions", "clipped_actions", "steps", "termination_code"))


def numeric_reset_info(keys: tuple[str, ...], steps: int = 0, numpy: bool = False) -> dict[str, Any]:
    """The ``"numeric"`` info right after a reset: every key, zero (``steps`` given);
    numpy scalars with ``numpy`` (as :func:`numeric_infos` with ``mean``)."""
    ints, floats = (np.float32, np.float32) if numpy else (int, float)
    out: dict[str, Any] = {k: (ints(0) if k in _INT_KEYS else floats(0.0)) for k in keys}
    out["steps"] = ints(steps)
    return out


def numeric_infos(out: StepOutput, keys: tuple[str, ...], mean: bool = False) -> list[list[dict[str, float | int]]]:
    """``infos[b][i]`` at the ``"numeric"`` level, entries in the order of ``keys``
    (:func:`numeric_keys`; ``out.extra`` gives the keys after the reward terms). With
    ``mean``, ``infos[b]`` holds one dict per environment: floats averaged and counts
    summed over the vehicles, as float32 numpy scalars (counts too: the dtype TorchRL's ``default_info_dict_reader``
    infers for every entry)."""
    n_envs, n = out.union_potential.shape
    steps = out.steps if out.steps is not None else np.zeros(n_envs, dtype=np.int64)
    codes = np.array([TERMINATION_CODES.index(r) for r in out.termination_reason], dtype=np.int64)
    cols: dict[str, Any] = {
        "union_potential": out.union_potential,
        "on_boundary": out.on_boundary.astype(np.int64),
        "collisions": out.collisions,
        "clipped_actions": out.clipped_actions,
        "steps": np.repeat(steps[:, None], n, axis=1),
        "termination_code": np.repeat(codes[:, None], n, axis=1),
        **{f"reward_{k}": v for k, v in out.reward_terms.items()},
        **out.extra,
    }
    if mean:
        lists = {}
        for k in keys:
            v = np.asarray(cols[k])
            if k in ("steps", "termination_code"):
                lists[k] = [[np.float32(x)] for x in v[:, 0]]
            elif k in _INT_KEYS:
                lists[k] = [[np.float32(x)] for x in v.sum(axis=-1)]
            else:
                lists[k] = [[np.float32(x)] for x in v.mean(axis=-1)]
        n = 1
    else:
        lists = {k: np.asarray(cols[k]).tolist() for k in keys}
    return [[{k: lists[k][b][i] for k in keys} for i in range(n)] for b in range(n_envs)]
