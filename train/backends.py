"""Which trainer a config belongs to, and loading / overriding a config of either.

An SB3 config has no ``backend`` key (or ``backend: sb3``); an RLlib config has
``backend: rllib`` (:mod:`.rllib_backend`). Used by the CLI and the sweep alike.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from . import config as sb3_config
from . import rllib_backend

#: Training backends of ``shoal-train --backend``.
BACKENDS = ("sb3", "rllib", "ray")


def backend_of(config: dict[str, Any]) -> str:
    """``rllib`` for a config with ``backend: rllib``, else ``sb3``."""
    return "rllib" if config.get("backend") == "rllib" else "sb3"


def load_any_config(path_or_name: str | Path) -> dict[str, Any]:
    """Load and validate an SB3 or RLlib config (by its ``backend`` key), by path or shipped name."""
    raw = sb3_config.read_config_file(path_or_name)
    if backend_of(raw) == "rllib":
        rllib_backend.validate_config(raw)
    else:
        sb3_config.validate_config(raw)
    return raw


def apply_any_overrides(config: dict[str, Any], overrides: list[str]) -> dict[str, Any]:
    """Dotted ``key=value`` overrides, validated by the config's own backend."""
    if backend_of(config) == "rllib":
        return rllib_backend.apply_overrides(config, overrides)
    return sb3_config.apply_overrides(config, overrides)
