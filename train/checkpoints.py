"""Atomic saving and loading of SB3 models, VecNormalize statistics and run state.

Every file is written to a temporary file in the destination folder and renamed over
the target (``os.replace``), so an interrupted run never leaves a half-written
checkpoint: the previous one stays loadable.
"""

from __future__ import annotations

import json
import pickle
from pathlib import Path
from typing import Any

from shoal.envs.fileio import atomic_write


def atomic_write_bytes(path: Path, write) -> None:
    """Call ``write(fh)`` on a temporary binary file next to ``path``, then rename it."""
    atomic_write(path, write)


def save_model(model, path: Path) -> None:
    """``model.save`` into ``path`` (a ``.zip``) atomically."""
    atomic_write_bytes(Path(path), lambda fh: model.save(fh))


def save_vecnormalize(vec_normalize, path: Path) -> None:
    """Pickle VecNormalize statistics atomically (its ``venv`` is not saved)."""
    if vec_normalize is None:
        return
    venv = vec_normalize.venv
    vec_normalize.venv = None
    try:
        blob = pickle.dumps(vec_normalize)
    finally:
        vec_normalize.venv = venv
    atomic_write_bytes(Path(path), lambda fh: fh.write(blob))


def save_json(data: dict[str, Any], path: Path) -> None:
    text = json.dumps(data, indent=2, sort_keys=True).encode()
    atomic_write_bytes(Path(path), lambda fh: fh.write(text))


def load_algo(algo: str, path: Path, env=None, device: str = "cpu"):
    """Load an SB3 model of ``algo`` with a clear error for a missing or corrupt file."""
    import stable_baselines3

    cls = {"ppo": stable_baselines3.PPO, "sac": stable_baselines3.SAC, "td3": stable_baselines3.TD3}[algo]
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"model file {path} does not exist")
    try:
        return cls.load(path, env=env, device=device)
    except Exception as exc:  # zipfile.BadZipFile, KeyError, pickle errors ...
        raise ValueError(f"model file {path} is corrupt or not a {algo.upper()} model: {exc}") from exc


def load_vecnormalize(path: Path, venv):
    """Load pickled VecNormalize statistics onto ``venv``."""
    path = Path(path)
    try:
        with open(path, "rb") as fh:
            vec_normalize = pickle.load(fh)
    except FileNotFoundError:
        raise FileNotFoundError(f"normalisation file {path} does not exist") from None
    except Exception as exc:
        raise ValueError(f"normalisation file {path} is corrupt: {exc}") from exc
    vec_normalize.set_venv(venv)
    return vec_normalize
