"""Training configurations: YAML files in the style of the RL Zoo, with dotted overrides.

A configuration has these top-level keys (all validated, unknown keys rejected)::

    algo            ppo | sac | td3
    env             union-boundary (the batched VecEnv with parameter sharing)
    scenario        scenario name (shoal.envs.tasks.scenarios), e.g. ismail2012-disturbed
    residual        learn a correction on top of the analytic controller
    n_envs          environments B stepped together (B * N policy slots)
    n_timesteps     total agent-steps (SB3 counts one step per slot)
    seed            training seed; env b is seeded seed + b
    env_kwargs      keyword arguments of the env (reward, residual_scale, ...) and
                    scenario overrides
    normalize       {obs: bool, reward: bool}: VecNormalize, saved with the model
    policy          SB3 policy name (MlpPolicy)
    hyperparams     keyword arguments of the SB3 algorithm (checked against it)
    eval            {freq, episodes, seed}: periodic evaluation on held-out seeds
                    (seed, seed + 1, ...; disjoint from the training seeds)
    checkpoint_freq agent-steps between atomic checkpoints
"""

from __future__ import annotations

import copy
import inspect
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

ALGOS = ("ppo", "sac", "td3")
ENVS = ("union-boundary",)
TOP_LEVEL_KEYS = (
    "algo",
    "env",
    "scenario",
    "residual",
    "n_envs",
    "n_timesteps",
    "seed",
    "env_kwargs",
    "normalize",
    "policy",
    "hyperparams",
    "eval",
    "checkpoint_freq",
)
EVAL_KEYS = ("freq", "episodes", "seed")
NORMALIZE_KEYS = ("obs", "reward")


def config_dir() -> Path:
    """The folder of the shipped YAML configs (package data of ``shoal.train``)."""
    return Path(str(resources.files("shoal.train") / "configs"))


def list_configs() -> list[str]:
    """Names of the shipped configs (``ppo_union-boundary``, ...)."""
    return sorted(p.stem for p in config_dir().glob("*.yaml"))


def default_config_name(algo: str, env: str, residual: bool) -> str:
    return f"{algo}_{env}{'-residual' if residual else ''}"


def read_config_file(path_or_name: str | Path) -> dict[str, Any]:
    """The YAML mapping of a config given by file path or shipped name (not validated;
    shared by the SB3 and RLlib backends)."""
    path = Path(path_or_name)
    if not path.exists():
        candidate = config_dir() / f"{path_or_name}.yaml"
        if not candidate.exists():
            raise ValueError(f"config {str(path_or_name)!r} not found; shipped configs: {list_configs()}")
        path = candidate
    with open(path) as fh:
        data = yaml.safe_load(fh)
    if not isinstance(data, dict):
        raise ValueError(f"config {path}: expected a mapping at the top level")
    return data


def load_config(path_or_name: str | Path) -> dict[str, Any]:
    """Load a config by file path or shipped name; validates it."""
    data = read_config_file(path_or_name)
    validate_config(data)
    return data


def apply_overrides(config: dict[str, Any], overrides: list[str], validate=None) -> dict[str, Any]:
    """Apply ``key=value`` overrides (dotted keys for nested values, YAML-parsed values),
    then check the result with ``validate`` (default :func:`validate_config`)."""
    out = copy.deepcopy(config)
    for item in overrides:
        if "=" not in item:
            raise ValueError(f"override {item!r}: expected key=value")
        key, raw = item.split("=", 1)
        value = yaml.safe_load(raw)
        parts = key.split(".")
        node = out
        for part in parts[:-1]:
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ValueError(f"override {key!r}: {part!r} is not a mapping")
        node[parts[-1]] = value
    (validate or validate_config)(out)
    return out


def _algo_class(algo: str):
    import stable_baselines3

    return {"ppo": stable_baselines3.PPO, "sac": stable_baselines3.SAC, "td3": stable_baselines3.TD3}[algo]


def validate_config(config: dict[str, Any]) -> None:
    """Raise ``ValueError`` naming any unknown or invalid key."""
    unknown = sorted(set(config) - set(TOP_LEVEL_KEYS))
    if unknown:
        raise ValueError(f"unknown config key(s) {unknown}; valid keys: {list(TOP_LEVEL_KEYS)}")
    algo = config.get("algo")
    if algo not in ALGOS:
        raise ValueError(f"config.algo: expected one of {ALGOS}, got {algo!r}")
    if config.get("env") not in ENVS:
        raise ValueError(f"config.env: expected one of {ENVS}, got {config.get('env')!r}")
    for key in ("n_envs", "n_timesteps", "checkpoint_freq"):
        value = config.get(key)
        if not isinstance(value, int) or value < 1:
            raise ValueError(f"config.{key}: expected a positive integer, got {value!r}")
    bad_eval = sorted(set(config.get("eval", {})) - set(EVAL_KEYS))
    if bad_eval:
        raise ValueError(f"unknown config key(s) eval.{bad_eval}; valid: {list(EVAL_KEYS)}")
    bad_norm = sorted(set(config.get("normalize", {})) - set(NORMALIZE_KEYS))
    if bad_norm:
        raise ValueError(f"unknown config key(s) normalize.{bad_norm}; valid: {list(NORMALIZE_KEYS)}")
    signature = inspect.signature(_algo_class(algo).__init__)
    valid = set(signature.parameters) - {"self", "policy", "env"}
    bad_hp = sorted(set(config.get("hyperparams", {})) - valid)
    if bad_hp:
        raise ValueError(f"unknown config key(s) hyperparams.{bad_hp} for {algo}; valid: {sorted(valid)}")
