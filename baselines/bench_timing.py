"""The timing loop of the benchmarks (:mod:`.bench`, :mod:`.bench_vector`)."""

from __future__ import annotations

import time
from collections.abc import Callable

__all__ = ["timeit"]


def timeit(fn: Callable[[], object], min_time: float) -> float:
    """Seconds per call, repeating ``fn`` for at least ``min_time`` seconds after a warm-up
    of ``min_time / 2`` (the first second of a process runs up to 25 % slower here)."""
    start = time.perf_counter()
    while time.perf_counter() - start < 0.5 * min_time:
        fn()
    n, start = 0, time.perf_counter()
    while True:
        fn()
        n += 1
        elapsed = time.perf_counter() - start
        if elapsed >= min_time:
            return elapsed / n
