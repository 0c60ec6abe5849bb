"""Reward terms of the union-boundary RL environments (pure numpy).

Reward of vehicle ``i`` with ``Phi(s) = -psi(P_T)``, ``psi(P) = log(1 + P / p0)``
(evaluated on the true state)::

    shaped:  gamma * Phi(s') - Phi(s)  + bonus - effort - collision
    dense:   Phi(s')                   + bonus - effort - collision

``bonus = on_boundary_bonus`` when ``P_T <= scenario.settle_tolerance``;
``effort = effort_weight * |a|^2 / 6`` (clipped action); ``collision =
collision_penalty`` for every other vehicle closer than ``scenario.safety_distance``.
With ``team_reward`` every vehicle gets the mean over the vehicles of its environment
(each term is averaged, so the terms still add up to the reward). The terms are returned
by name (``shaping`` or ``potential``, ``on_boundary``, ``effort``, ``collision``),
signed so that they sum to the reward.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .physics.validation import non_negative_numbers, positive_number, real_number
from .tasks.field_types import parse_bool

Array = NDArray[np.float64]

REWARDS = ("shaped", "dense")


@dataclass(frozen=True)
class RewardTerms:
    """The reward of the module docstring; validated on construction (``ValueError``)."""

    kind: str = "shaped"
    team: bool = False
    gamma: float = 0.99
    p0: float = 1.0
    on_boundary_bonus: float = 0.1
    effort_weight: float = 0.01
    collision_penalty: float = 1.0

    def __post_init__(self) -> None:
        if self.kind not in REWARDS:
            raise ValueError(f"reward: expected one of {REWARDS}, got {self.kind!r}")
        object.__setattr__(self, "team", parse_bool(self.team, "team_reward"))  # not bool(): "False" is true
        for name in ("gamma", "p0", "on_boundary_bonus", "effort_weight", "collision_penalty"):
            object.__setattr__(self, name, real_number("", name, getattr(self, name)))
        terms = ("on_boundary_bonus", "effort_weight", "collision_penalty")
        non_negative_numbers("", {k: getattr(self, k) for k in terms})
        if not 0 < self.gamma <= 1:
            raise ValueError(f"gamma: must be in (0, 1], got {self.gamma}")
        positive_number("", "p0", self.p0)

    @property
    def names(self) -> tuple[str, ...]:
        """Names of the terms, in the order :meth:`terms` returns them."""
        first = "shaping" if self.kind == "shaped" else "potential"
        return (first, "on_boundary", "effort", "collision")

    def potential(self, union: Array) -> Array:
        """``Phi = -log(1 + P_T / p0)`` ``(B, N)`` of the raw union potential."""
        return -np.log1p(union / self.p0)

    def terms(
        self, phi: Array, phi_before: Array, on_boundary: NDArray[np.bool_], actions: Array, collisions: Array
    ) -> dict[str, Array]:
        """The signed terms ``(B, N)`` by name; ``phi``/``phi_before`` are
        :meth:`potential` after and before the step, ``actions (B, N, 6)`` the clipped
        normalised actions, ``collisions (B, N)`` the neighbours too close."""
        out: dict[str, Array] = {}
        if self.kind == "shaped":
            out["shaping"] = self.gamma * phi - phi_before
        else:
            out["potential"] = phi
        out["on_boundary"] = self.on_boundary_bonus * on_boundary
        out["effort"] = 0.0 - self.effort_weight * np.einsum("...i,...i->...", actions, actions) / 6.0
        out["collision"] = 0.0 - self.collision_penalty * collisions
        if self.team:
            shape = phi.shape
            out = {k: np.broadcast_to(v.mean(axis=-1, keepdims=True), shape).copy() for k, v in out.items()}
        return out

    @staticmethod
    def total(terms: dict[str, Array]) -> Array:
        """The reward: the sum of the terms."""
        return sum(terms.values())
