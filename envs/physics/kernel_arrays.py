"""The one array type the compiled (numba) kernels are called with.

numba compiles one machine-code specialisation per combination of argument types, and for an array
the type includes its dtype, its layout and whether it is writable. A read-only view (what
``np.broadcast_to`` returns, and what ``np.ascontiguousarray`` passes through unchanged) is therefore a
different type from the same data in a writable array: a scenario that gives one gain as a vector
instead of a scalar, or a current that is already one row per environment, used to compile the UVMS
closed loop a second time (about a minute on a 2-core machine, several minutes of a fresh test run).
Every wrapper that hands user or scenario data to a kernel goes through :func:`kernel_array`.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["kernel_array"]


def kernel_array(value: Any, shape: tuple[int, ...] | None = None, dtype: Any = np.float64) -> NDArray[Any]:
    """``value`` as a C-contiguous, aligned, writable array of ``dtype`` (float64 by default),
    broadcast to ``shape`` when given; copied only when it is not one already (a writable
    C-contiguous float64 input of that shape is returned as it is, as ``np.ascontiguousarray`` would;
    a broadcast is a read-only view, so it is copied)."""
    a = np.asarray(value, dtype=dtype)
    if shape is not None and a.shape != tuple(shape):
        a = np.broadcast_to(a, shape)
    return np.require(a, dtype=dtype, requirements=("C", "A", "W"))
