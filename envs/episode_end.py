"""Episode ends of the union-boundary RL environments (pure numpy).

Per environment, all vehicles together: *truncated* when ``steps`` reaches the horizon;
*terminated* on a non-finite state (reason ``"non_finite_state"``), a vehicle more than
``max_offset`` (m) from its slot (``"out_of_bounds"``), or, with
``terminate_on_collision``, a collision (``"collision"``). The first of these that holds
names the reason; a truncated or running environment has reason ``""``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from .physics.validation import positive_number
from .tasks.field_types import parse_bool

Array = NDArray[np.float64]
Mask = NDArray[np.bool_]

#: Termination reasons, in priority order.
REASONS = ("non_finite_state", "out_of_bounds", "collision")


@dataclass(frozen=True)
class EpisodeEnd:
    """The rule of the module docstring.

    Args:
        max_offset: distance from the own slot (m) beyond which the episode terminates.
        terminate_on_collision: end the episode when two vehicles come too close.
    """

    max_offset: float = 50.0
    terminate_on_collision: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "max_offset", positive_number("", "max_offset", self.max_offset))
        object.__setattr__(self, "terminate_on_collision", parse_bool(self.terminate_on_collision,
                                                                      "terminate_on_collision"))

    def evaluate(
        self, nonfinite: Mask, slot_offset: Array, collisions: Array, steps: NDArray[np.int64], horizon: int
    ) -> tuple[Mask, Mask, list[str]]:
        """``(terminated (B,), truncated (B,), reasons)`` from the non-finite environments
        ``(B,)``, each vehicle's offset from its slot ``(B, N, 3)`` (m), the collision
        counts ``(B, N)`` and the step counters ``(B,)``."""
        with np.errstate(invalid="ignore"):  # non-finite states compare False; flagged below
            offset = np.sqrt(np.einsum("...i,...i->...", slot_offset, slot_offset))
            out = (offset > self.max_offset).any(axis=-1) & ~nonfinite
        collided = (collisions > 0).any(axis=-1) & self.terminate_on_collision
        terminated = nonfinite | out | collided
        truncated = (steps >= horizon) & ~terminated
        reasons = [""] * len(terminated)
        for b in np.flatnonzero(terminated).tolist() if terminated.any() else ():
            reasons[b] = REASONS[0] if nonfinite[b] else REASONS[1] if out[b] else REASONS[2]
        return terminated, truncated, reasons
