"""Training configurations: YAML files in the style of the RL Zoo, with dotted overrides.

A configuration has these top-level keys (all validated, unknown keys rejected)::

    algo            ppo | sac | td3
    env             union-boundary (the batched multi-AUV VecEnv with parameter sharing) or
                    uvms (the batched vehicle-manipulator VecEnv); shoal.envs.training_envs
    scenario        scenario name of that env: shoal.envs.tasks.scenarios (e.g.
                    ismail2012-disturbed) or a UVMS scenario (e.g. uvms-robust-disturbed)
    residual        learn a correction on top of the analytic controller (uvms: the
                    adaptive-robust law, action_mode residual; else direct forces)
    n_envs          environments B stepped together (B * N policy slots)
    n_timesteps     total agent-steps (SB3 counts one step per slot)
    seed            training seed; env b is seeded seed + b
    env_kwargs      keyword arguments of the env (reward, residual_scale, ...) and
                    scenario overrides
    normalize       {obs: bool, reward: bool}: VecNormalize, saved with the model
    policy          SB3 policy name (MlpPolicy)
    hyperparams     keyword arguments of the SB3 algorithm (checked against it), plus the RL
                    Zoo's lin_<x> schedules and noise_type / noise_std action noise
                    (shoal.baselines.sb3_hyperparams)
    eval            {freq, episodes, seed}: periodic evaluation on held-out seeds
                    (seed, seed + 1, ...; disjoint from the training seeds)
    checkpoint_freq agent-steps between atomic checkpoints
    keep_checkpoints  (optional, false) also keep every checkpoint as a policy folder
                    ``checkpoints/step-<N>/`` for ``shoal-eval --policy sb3:...`` (model selection
                    on more episodes than the evaluation callback's, after the run)

A file may also start with ``base: NAME``, the config it extends (:func:`read_config_file`): the
base's keys, with this file's merged over them, before any check; the shipped UVMS variants are
written that way, and a run folder's ``config.yaml`` holds the resolved config.

Every value is checked before any work, with the field named: types (``n_envs=true`` is
not an integer, ``residual=maybe`` not a boolean), ranges (``gamma`` in [0, 1],
``eval.freq``, ``eval.episodes`` >= 1, seeds >= 0), hyper-parameters against the SB3
algorithm's signature (names, and types of its defaults; ``device``, ``seed``,
``tensorboard_log``, ``verbose``, ``env`` and ``policy`` are set by shoal and refused), and
the env (scenario fields such as ``env_kwargs.duration``) by building it once.
"""

from __future__ import annotations

import copy
import inspect
import math
from importlib import resources
from pathlib import Path
from typing import Any

import yaml

from shoal.baselines.sb3_hyperparams import NOISE_KEYS, SCHEDULED, check_noise, parse_schedule
from shoal.envs.training_envs import TRAINING_ENVS, training_env

ALGOS = ("ppo", "sac", "td3")
ENVS = tuple(TRAINING_ENVS)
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
    "keep_checkpoints",
)
EVAL_KEYS = ("freq", "episodes", "seed")
NORMALIZE_KEYS = ("obs", "reward")
#: Largest seed (numpy's seed sequences take 32-bit seeds; env ``b`` adds ``b``, eval episode ``k`` adds ``k``).
_MAX_SEED = 2**31 - 1
#: Keyword arguments of the SB3 algorithm that shoal sets itself (refused in ``hyperparams``).
RESERVED_HYPERPARAMS = ("device", "seed", "tensorboard_log", "verbose", "env", "policy", "_init_setup_model")
#: Hyper-parameters that are probabilities / discount factors, in [0, 1] (SB3 and RLlib names).
UNIT_INTERVAL = ("gamma", "gae_lambda", "lambda_", "tau")
#: Hyper-parameters that must be positive numbers.
POSITIVE = ("learning_rate", "lr", "n_steps", "batch_size", "n_epochs", "buffer_size", "clip_range", "max_grad_norm",
            "train_batch_size", "minibatch_size", "num_epochs", "policy_delay", "target_noise_clip", "target_kl",
            "clip_range_vf")  # fmt: skip
#: Hyper-parameters that must be numbers >= 0 (a negative loss weight would reverse its term).
NON_NEGATIVE = ("ent_coef", "vf_coef")


def config_dir() -> Path:
    """The folder of the shipped YAML configs (package data of ``shoal.train``)."""
    return Path(str(resources.files("shoal.train") / "configs"))


def list_configs() -> list[str]:
    """Names of the shipped configs (``ppo_union-boundary``, ...)."""
    return sorted(p.stem for p in config_dir().glob("*.yaml"))


def default_config_name(algo: str, env: str, residual: bool) -> str:
    return f"{algo}_{env}{'-residual' if residual else ''}"


#: Key of a config file that names the config it extends (see :func:`read_config_file`).
BASE_KEY = "base"
#: Longest chain of ``base`` configs (a longer one is refused as a probable loop).
MAX_BASE_DEPTH = 8


def _config_path(path_or_name: str | Path) -> Path:
    path = Path(path_or_name)
    if not path.exists():
        if str(path_or_name) not in list_configs():  # a shipped name is a bare name, not a path into the package
            raise ValueError(f"config {str(path_or_name)!r} not found (neither a file nor a shipped name); shipped "
                             f"configs: {list_configs()}")  # fmt: skip
        candidate = config_dir() / f"{path_or_name}.yaml"
        if not candidate.exists():
            raise ValueError(f"config {str(path_or_name)!r} not found; shipped configs: {list_configs()}")
        path = candidate
    if not path.is_file():
        raise ValueError(f"config {path}: is a folder, not a YAML file")
    return path


def _read_mapping(path: Path) -> dict[str, Any]:
    try:
        data = yaml.safe_load(path.read_text())
    except yaml.YAMLError as exc:  # malformed YAML, or a tag such as !!python/object (safe_load refuses it)
        raise ValueError(f"config {path}: not valid YAML: {' '.join(str(exc).split())}") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"config {path}: cannot read it: {exc}") from None
    if not isinstance(data, dict):
        raise ValueError(f"config {path}: expected a mapping at the top level")
    return data


def merge_configs(base: dict[str, Any], child: dict[str, Any]) -> dict[str, Any]:
    """``base`` updated by ``child``: mappings merged key by key (recursively), every other value
    (numbers, strings, lists, ``null``) replaced whole. Neither argument is modified."""
    out = copy.deepcopy(base)
    for key, value in child.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge_configs(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def read_config_file(path_or_name: str | Path, _chain: tuple[Path, ...] = ()) -> dict[str, Any]:
    """The YAML mapping of a config given by file path or shipped name (not validated;
    shared by the SB3 and RLlib backends).

    A file may start from another config with ``base: NAME``: ``NAME`` is a file beside this one
    (``NAME`` or ``NAME.yaml``), else a path or shipped name as for ``--config``; the result is
    the base config (itself resolved) merged with this file's keys (:func:`merge_configs`), with
    ``base`` removed. A loop or a chain longer than :data:`MAX_BASE_DEPTH` is an error."""
    path = _config_path(path_or_name)
    data = _read_mapping(path)
    if BASE_KEY not in data:
        return data
    base = data.pop(BASE_KEY)
    if not isinstance(base, str) or not base.strip():
        raise ValueError(f"config {path}: {BASE_KEY}: expected a config name or path, got {base!r}")
    chain = (*_chain, path.resolve())
    if len(chain) > MAX_BASE_DEPTH:
        raise ValueError(f"config {path}: {BASE_KEY}: more than {MAX_BASE_DEPTH} configs in the chain")
    beside = [p for p in (path.parent / base, path.parent / f"{base}.yaml") if p.is_file()]
    target: str | Path = beside[0] if beside else base
    if _config_path(target).resolve() in chain:
        raise ValueError(f"config {path}: {BASE_KEY}: {base!r} loops back to a config of the chain "
                         f"({' -> '.join(p.name for p in chain)})")  # fmt: skip
    return merge_configs(read_config_file(target, chain), data)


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
        try:
            value = yaml.safe_load(raw)
        except yaml.YAMLError:
            raise ValueError(f"override {item!r}: the value is not valid YAML") from None
        parts = key.split(".")
        if not all(parts):
            raise ValueError(f"override {item!r}: empty key")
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
        check_integer(f"config.{key}", config.get(key), 1)
    if not isinstance(config.get("keep_checkpoints", False), bool):
        raise ValueError(f"config.keep_checkpoints: expected true or false, got {config['keep_checkpoints']!r}")
    check_common(config)
    norm = check_section(config, "normalize", NORMALIZE_KEYS)
    for key, value in norm.items():
        if not isinstance(value, bool):
            raise ValueError(f"config.normalize.{key}: expected true or false, got {value!r}")
    cls = _algo_class(algo)
    policy = config.get("policy", "MlpPolicy")
    if policy not in cls.policy_aliases:
        raise ValueError(f"config.policy: expected one of {sorted(cls.policy_aliases)}, got {policy!r}")
    signature = inspect.signature(cls.__init__)
    valid = set(signature.parameters) - {"self", *RESERVED_HYPERPARAMS}
    hyper = check_section(config, "hyperparams", ())
    reserved = sorted(set(hyper) & set(RESERVED_HYPERPARAMS))
    if reserved:
        raise ValueError(f"config.hyperparams.{reserved[0]}: set by shoal-train itself (use --seed, the run folder, "
                         "...), not a hyper-parameter")  # fmt: skip
    takes_noise = "action_noise" in signature.parameters
    check_noise(hyper, takes_noise)  # noise_type / noise_std (shoal.baselines.sb3_hyperparams)
    bad_hp = sorted(set(hyper) - valid - set(NOISE_KEYS))
    if bad_hp:
        raise ValueError(f"unknown config key(s) hyperparams.{bad_hp} for {algo}; valid: {sorted(valid)}")
    for key, value in hyper.items():
        if key not in NOISE_KEYS:
            check_hyperparam(key, value, signature.parameters[key].default)
    check_env(config)


def check_integer(field: str, value: Any, low: int, high: int | None = None) -> int:
    """``value`` if it is an integer (not a boolean) in ``[low, high]``, else ``ValueError`` naming ``field``."""
    if not isinstance(value, int) or isinstance(value, bool) or value < low or (high is not None and value > high):
        span = f">= {low}" if high is None else f"in [{low}, {high}]"
        raise ValueError(f"{field}: expected an integer {span}, got {value!r}")
    return value


def check_section(config: dict[str, Any], section: str, keys: tuple[str, ...]) -> dict[str, Any]:
    """The mapping ``config[section]`` (``{}`` when absent); unknown keys refused when ``keys``."""
    value = config.get(section, {})
    if value is None:
        value = {}
    if not isinstance(value, dict):
        raise ValueError(f"config.{section}: expected a mapping, got {value!r}")
    bad = sorted(set(value) - set(keys)) if keys else []
    if bad:
        raise ValueError(f"unknown config key(s) {section}.{bad}; valid: {list(keys)}")
    return value


def check_common(config: dict[str, Any]) -> None:
    """The keys the SB3 and RLlib configs share: scenario, residual, seed and eval."""
    if not isinstance(config.get("scenario"), str):
        raise ValueError(f"config.scenario: expected a scenario name, got {config.get('scenario')!r}")
    training_env(config.get("env")).check_scenario(config["scenario"])
    if not isinstance(config.get("residual", False), bool):
        raise ValueError(f"config.residual: expected true or false, got {config.get('residual')!r}")
    check_integer("config.seed", config.get("seed", 0), 0, _MAX_SEED)
    ev = check_section(config, "eval", EVAL_KEYS)
    check_integer("config.eval.freq", ev.get("freq", 1), 1)
    check_integer("config.eval.episodes", ev.get("episodes", 1), 1)
    check_integer("config.eval.seed", ev.get("seed", 0), 0, _MAX_SEED)
    if not isinstance(config.get("env_kwargs", {}), dict):
        raise ValueError(f"config.env_kwargs: expected a mapping, got {config.get('env_kwargs')!r}")


def _is_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def check_hyperparam(key: str, value: Any, default: Any, section: str = "hyperparams") -> None:
    """Type and range of one hyper-parameter: a number where the default is one (finite;
    in [0, 1] for :data:`UNIT_INTERVAL`, positive for :data:`POSITIVE`, >= 0 for :data:`NON_NEGATIVE`;
    ``None`` where the default is ``None``), a boolean where
    it is a boolean, a mapping for ``*_kwargs``."""
    field = f"config.{section}.{key}"
    if value is None and default is None:  # e.g. target_kl, clip_range_vf: off
        return
    if key == "train_freq" and isinstance(value, list):
        if len(value) != 2 or not isinstance(value[0], int) or value[1] not in ("step", "episode"):
            raise ValueError(f"{field}: expected an integer or [integer, step|episode], got {value!r}")
        return
    if key.endswith("_kwargs"):
        if value is not None and not isinstance(value, dict):
            raise ValueError(f"{field}: expected a mapping, got {value!r}")
        return
    if key in SCHEDULED and isinstance(value, str):
        parse_schedule(field, value)  # lin_<x>: a linear decay (shoal.baselines.sb3_hyperparams)
        return
    if isinstance(default, bool) and not isinstance(value, bool):
        raise ValueError(f"{field}: expected true or false, got {value!r}")
    numeric = _is_number(default) or key in UNIT_INTERVAL or key in POSITIVE or key in NON_NEGATIVE
    if numeric and not (_is_number(value) or (isinstance(default, str) and isinstance(value, str))):
        raise ValueError(f"{field}: expected a number, got {value!r}")
    if _is_number(value):
        if not math.isfinite(value):
            raise ValueError(f"{field}: must be finite, got {value!r}")
        if key in UNIT_INTERVAL and not 0 <= value <= 1:
            raise ValueError(f"{field}: must be in [0, 1], got {value!r}")
        if key in POSITIVE and value <= 0:
            raise ValueError(f"{field}: must be positive, got {value!r}")
        if key in NON_NEGATIVE and value < 0:
            raise ValueError(f"{field}: must be >= 0, got {value!r}")


def check_env(config: dict[str, Any]) -> None:
    """Build the config's env once: scenario fields and env options in ``env_kwargs``."""
    try:
        make_training_vec_env(config, 1).close()
    except (TypeError, ValueError) as exc:
        raise ValueError(f"config.env_kwargs: {exc}") from None


def make_training_vec_env(config: dict[str, Any], n_envs: int, env_kwargs: dict[str, Any] | None = None):
    """The config's bare VecEnv of ``n_envs`` environments (:data:`~shoal.envs.training_envs.TRAINING_ENVS`);
    ``env_kwargs`` (default the config's) reach the env."""
    kwargs = dict(config.get("env_kwargs", {}) if env_kwargs is None else env_kwargs)
    return training_env(config.get("env")).make(n_envs, config["scenario"], bool(config.get("residual")), kwargs)


def validate_run_options(torch_threads: Any = 1, max_seconds: Any = None) -> None:
    """The options of a training process: ``torch_threads`` >= 1, ``max_seconds`` positive
    and finite (or ``None``)."""
    check_integer("--torch-threads", torch_threads, 1)
    if max_seconds is not None and not (_is_number(max_seconds) and math.isfinite(max_seconds) and max_seconds > 0):
        raise ValueError(f"--max-minutes: expected a positive finite number, got {max_seconds / 60!r}"
                         if _is_number(max_seconds) else f"--max-minutes: expected a number, got {max_seconds!r}")
