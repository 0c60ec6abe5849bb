"""The controller interface.

A controller is a plain object configured with a *nominal* vehicle model (which may
differ from the plant on purpose) and the task; it never sees the environment::

    controller.reset(batch_shape, rng)
    tau = controller(state, reference, t)      # (..., N, 6) body-frame force (N, N m)
    controller.diagnostics                      # what evaluation needs, per vehicle

``state`` is a :class:`~shoal.envs.physics.state.VehicleState` of shape ``(B, N)`` (what
the controller measures, possibly noisy), ``reference`` a
:class:`~shoal.envs.tasks.task.PoseReference`.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import numpy as np
from numpy.typing import NDArray

from shoal.envs.physics.state import VehicleState
from shoal.envs.tasks.task import PoseReference

Array = NDArray[np.float64]


class Controller(ABC):
    """Base class of the analytic control laws."""

    #: Short name used by the evaluation CLI.
    name: str = "controller"

    def __init__(self) -> None:
        self.diagnostics: dict[str, Array] = {}
        self._batch_shape: tuple[int, ...] | None = None

    def reset(
        self,
        batch_shape: tuple[int, ...],
        rng: np.random.Generator | None = None,
        nominal: list | None = None,
    ) -> None:
        """Start an episode for states of shape ``batch_shape`` (e.g. ``(B, N)``).

        ``nominal`` optionally gives one nominal :class:`VehicleParams` per environment
        (the first batch axis), e.g. a model drawn with mismatch for each episode.
        """
        if not isinstance(batch_shape, tuple | list) or not all(
            isinstance(n, int | np.integer) and not isinstance(n, bool) and n >= 1 for n in batch_shape
        ):
            raise TypeError(f"{type(self).__name__}.reset: batch_shape must be a tuple of positive ints "
                            f"such as (B, N), got {batch_shape!r}")  # fmt: skip
        self._batch_shape = tuple(int(n) for n in batch_shape)
        self.diagnostics = {}

    def __call__(self, state: VehicleState, reference: PoseReference, t: float) -> Array:
        if self._batch_shape is None:
            raise RuntimeError(f"{type(self).__name__}: call reset(batch_shape) first")
        if state.batch_shape != self._batch_shape:
            raise ValueError(
                f"{type(self).__name__}: state batch shape {state.batch_shape} differs from "
                f"the reset shape {self._batch_shape}"
            )
        if not np.all(np.isfinite(state.data)):
            raise ValueError(f"{type(self).__name__}: state contains non-finite values")
        for name, value in zip(getattr(reference, "_fields", ()), reference, strict=False):
            if not np.all(np.isfinite(value)):
                raise ValueError(f"{type(self).__name__}: reference {name} contains non-finite values")
        if not np.all(np.isfinite(t)):
            raise ValueError(f"{type(self).__name__}: t contains non-finite values")
        return self.compute(state, reference, t)

    @abstractmethod
    def compute(self, state: VehicleState, reference: PoseReference, t: float) -> Array:
        """The control law proper; ``tau (..., 6)``."""

    def batched_arrays(self) -> dict[str, Array]:
        """Copies of the controller's per-environment arrays (attributes whose leading
        axes are the reset batch shape, e.g. adaptive estimates ``(B, N, k)``), for
        :meth:`restore_envs`."""
        shape = self._batch_shape
        if shape is None:
            return {}
        n = len(shape)
        return {
            name: value.copy()
            for name, value in vars(self).items()
            if isinstance(value, np.ndarray) and value.shape[:n] == shape
        }

    def restore_envs(self, saved: dict[str, Array], keep: NDArray[np.bool_]) -> None:
        """Put back the rows ``keep (B,)`` of arrays saved by :meth:`batched_arrays`
        (a call meant for some environments only leaves the others' state as it was)."""
        for name, old in saved.items():
            new = np.array(getattr(self, name), copy=True)
            if new.shape == old.shape:
                new[keep] = old[keep]
                setattr(self, name, new)

    def get_state(self) -> dict[str, Any]:
        """Internal state (adaptive estimates) for checkpointing; empty for static laws."""
        return {}
