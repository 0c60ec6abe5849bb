"""The Gymnasium VectorEnvs against ``SyncVectorEnv`` of the single envs: ``python -m shoal.baselines.bench
--vector-only``.

Both give the same numbers bit for bit (``tests/envs/test_gym_vector.py``); this prints what batching
the core buys, in environment steps per second, the two alternated ``rounds`` times in one process (the
machine's speed drifts, so compare within a run). Numbers only; nothing here asserts a speed.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from .bench_timing import timeit

__all__ = ["bench_gym_vector"]


def _cases(b: int) -> dict[str, tuple[Callable[[], Any], Callable[[], Any]]]:
    from gymnasium.vector import SyncVectorEnv

    from shoal.envs.gym_envs import UnionBoundaryGymEnv
    from shoal.envs.gym_vector_env import UnionBoundaryVectorEnv
    from shoal.envs.uvms_env import UVMSSubRegionEnv
    from shoal.envs.uvms_vector_env import UVMSVectorEnv

    return {
        "UnionBoundary ismail2012": (
            lambda: UnionBoundaryVectorEnv(b),
            lambda: SyncVectorEnv([lambda: UnionBoundaryGymEnv() for _ in range(b)]),
        ),
        "UnionBoundary ismail2012, VectorEnv info_level=minimal": (
            lambda: UnionBoundaryVectorEnv(b, info_level="minimal"),
            lambda: SyncVectorEnv([lambda: UnionBoundaryGymEnv() for _ in range(b)]),
        ),
        "UVMSSubRegionResidual uvms-robust-disturbed": (
            lambda: UVMSVectorEnv(b, "uvms-robust-disturbed"),
            lambda: SyncVectorEnv([lambda: UVMSSubRegionEnv("uvms-robust-disturbed") for _ in range(b)]),
        ),
    }


def bench_gym_vector(rounds: int, min_time: float, b: int = 16) -> list[str]:
    """Environment steps per second of each VectorEnv and of ``SyncVectorEnv`` at ``B = b`` (zero
    actions, NEXT_STEP autoreset), alternated ``rounds`` times."""
    lines = []
    for name, makers in _cases(b).items():
        for r in range(rounds):
            rates = []
            for maker in makers:
                venv = maker()
                venv.reset(seed=0)
                zero = np.zeros(venv.action_space.shape, np.float32)
                rates.append(b / timeit(lambda v=venv, a=zero: v.step(a), min_time))
                venv.close()
            lines.append(f"Gymnasium vector {name} B={b} round {r + 1}: VectorEnv {rates[0]:8.1f} env-steps/s, "
                         f"SyncVectorEnv {rates[1]:8.1f}  x{rates[0] / rates[1]:.2f}")  # fmt: skip
    return lines
