"""Atomic saving of SB3 models and run state, and the content key of a config.

Every file is written to a temporary file in the destination folder and renamed over
the target (``os.replace``), so an interrupted run never leaves a half-written
checkpoint: the previous one stays loadable. Normalisation statistics and pickle-free
loading are in :mod:`shoal.baselines.sb3_files`.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from shoal.envs.fileio import atomic_write


def atomic_write_bytes(path: Path, write) -> None:
    """Call ``write(fh)`` on a temporary binary file next to ``path``, then rename it."""
    atomic_write(path, write)


def save_json(data: dict[str, Any], path: Path) -> None:
    text = json.dumps(data, indent=2, sort_keys=True).encode()
    atomic_write_bytes(Path(path), lambda fh: fh.write(text))


def config_sha256(config: dict[str, Any]) -> str:
    """SHA-256 of the whole resolved config (canonical JSON): the key of a cached trial."""
    return hashlib.sha256(json.dumps(config, sort_keys=True, default=str).encode()).hexdigest()
