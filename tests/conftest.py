"""Test-session setup: keep numba's on-disk cache of the UVMS kernels consistent with their sources.

numba keys a cached function on its own file only, so after an edit of a kernel that others call
(e.g. ``envs/physics/uvms_kernels.py``) the callers in other files would load stale machine code.
Before the first import of shoal, the cached ``*kernels*`` entries are dropped when the combined hash of
the kernel sources differs from the one recorded with them. Installed copies never change, so this
only matters in a working tree.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

_ROOT = Path(__file__).resolve().parent.parent
_KERNEL_DIRS = (_ROOT / "envs" / "physics", _ROOT / "controllers")


def _refresh_kernel_cache() -> None:
    sources = sorted(p for d in _KERNEL_DIRS for p in d.glob("*kernels.py"))
    digest = hashlib.sha256(b"".join(p.read_bytes() for p in sources)).hexdigest()
    for d in _KERNEL_DIRS:
        cache = d / "__pycache__"
        stamp = cache / "shoal-kernels.sha256"
        if stamp.is_file() and stamp.read_text() == digest:
            continue
        for entry in list(cache.glob("*kernels*.nbi")) + list(cache.glob("*kernels*.nbc")):
            entry.unlink(missing_ok=True)
        cache.mkdir(exist_ok=True)
        stamp.write_text(digest)


_refresh_kernel_cache()
