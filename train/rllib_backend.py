"""``shoal-train --backend rllib``: multi-agent PPO (RLlib) on the PettingZoo env.

The env is :func:`shoal.envs.union_boundary_v0.parallel_env` through RLlib's
``ParallelPettingZooEnv`` wrapper; each AUV ``auv_i`` is an agent. ``policies: shared``
trains one module ``shared`` for every AUV (parameter sharing), ``per-agent`` one module
per AUV. The config is a YAML file in the style of the SB3 configs (shipped:
``rllib_ppo_union-boundary``), every key validated before Ray starts::

    backend         rllib
    algo            ppo
    env             union-boundary (the PettingZoo parallel env)
    scenario        scenario name
    residual        learn a correction on top of the analytic controller
    policies        shared | per-agent
    n_env_runners   RLlib EnvRunner actors (0: sample in the training process)
    n_envs          envs per EnvRunner
    n_timesteps     total env steps (one step moves every agent)
    seed            training seed (RLlib seeds the env runners' envs from it)
    env_kwargs      keyword arguments of the env (reward, residual_scale, ...) and
                    scenario overrides
    model           fields of RLlib's DefaultModelConfig (fcnet_hiddens, ...)
    hyperparams     keyword arguments of PPOConfig.training (lr, gamma, lambda_, ...)
    eval            {freq, episodes, seed}: evaluation hook on held-out seeds
    checkpoint_freq env steps between checkpoints

A run folder holds ``config.yaml``; ``checkpoints/ckpt-<steps>/`` (the last algorithm
checkpoint, ``Algorithm.save_to_path``) with ``checkpoints/state.json`` naming it (step
count; the pointer is replaced atomically after the checkpoint is complete, so a killed
run always leaves a loadable one); ``best/`` (best mean dense return of the evaluation
hook, like SB3's ``best_model.zip``), ``final/``, ``evaluations.json`` and
``summary.json``. Every algorithm checkpoint also holds ``shoal_config.yaml``, so any of
them is an evaluation policy: ``shoal-eval --policy rllib:RUN_DIR`` (``best/``, else
``final/``, else the last checkpoint) or ``rllib:RUN_DIR/final``.
"""

from __future__ import annotations

import copy
import dataclasses
import inspect
import json
import os
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from shoal.baselines.results_io import output_folder
from shoal.baselines.rllib_policy import CONFIG_FILE, POLICY_LAYOUTS, agent_ids, latest_checkpoint, module_for
from shoal.baselines.trust import require
from shoal.envs.fileio import current_umask

from . import checkpoints, run_state
from .config import apply_overrides as apply_config_overrides
from .config import check_common, check_hyperparam, check_integer, check_section, read_config_file, validate_run_options

#: Name the env is registered under in Ray's registry.
ENV_NAME = "shoal_union_boundary_v0"
ALGOS = ("ppo",)
ENVS = ("union-boundary",)
DEFAULT_CONFIG = "rllib_ppo_union-boundary"
TOP_LEVEL_KEYS = ("backend", "algo", "env", "scenario", "residual", "policies", "n_env_runners", "n_envs",
                  "n_timesteps", "seed", "env_kwargs", "model", "hyperparams", "eval", "checkpoint_freq")  # fmt: skip
EVAL_KEYS = ("freq", "episodes", "seed")


def _import_rllib():
    try:
        from ray.rllib.algorithms.ppo import PPOConfig
    except ImportError as exc:
        raise ImportError(
            f"--backend rllib needs the ray extra: pip install -c constraints.txt -e '.[ray]' ({exc})"
        ) from exc
    return PPOConfig


def training_keys() -> set[str]:
    """Keyword arguments of ``PPOConfig.training`` (deprecated ones left out)."""
    PPOConfig = _import_rllib()
    from ray.rllib.algorithms import algorithm_config

    deprecated = getattr(algorithm_config, "DEPRECATED_VALUE", object())
    keys: set[str] = set()
    for fn in (PPOConfig.training, algorithm_config.AlgorithmConfig.training):
        for name, par in inspect.signature(fn).parameters.items():
            if par.kind is par.KEYWORD_ONLY and par.default is not deprecated:
                keys.add(name)
    return keys - {"model", "lr_schedule", "learner_class", "learner_connector"}


def model_keys() -> set[str]:
    """Fields of RLlib's ``DefaultModelConfig``."""
    _import_rllib()
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig

    return {f.name for f in dataclasses.fields(DefaultModelConfig)}


def env_config(config: dict[str, Any]) -> dict[str, Any]:
    """Keyword arguments of ``union_boundary_v0.parallel_env`` for ``config``."""
    return {"scenario": config["scenario"], "residual": bool(config.get("residual")), **config.get("env_kwargs", {})}


def validate_config(config: dict[str, Any]) -> None:
    """Raise ``ValueError`` naming any unknown or invalid key (builds the env once)."""
    unknown = sorted(set(config) - set(TOP_LEVEL_KEYS))
    if unknown:
        raise ValueError(f"unknown config key(s) {unknown}; valid keys: {list(TOP_LEVEL_KEYS)}")
    if config.get("backend") != "rllib":
        raise ValueError(f"config.backend: expected 'rllib', got {config.get('backend')!r}")
    if config.get("algo") not in ALGOS:
        raise ValueError(f"config.algo: expected one of {ALGOS} for the rllib backend, got {config.get('algo')!r}")
    if config.get("env") not in ENVS:
        raise ValueError(f"config.env: expected one of {ENVS}, got {config.get('env')!r}")
    if config.get("policies", "shared") not in POLICY_LAYOUTS:
        raise ValueError(f"config.policies: expected one of {POLICY_LAYOUTS}, got {config.get('policies')!r}")
    for key, low in (("n_envs", 1), ("n_timesteps", 1), ("checkpoint_freq", 1), ("n_env_runners", 0)):
        check_integer(f"config.{key}", config.get(key, low), low)
    check_common(config)
    check_section(config, "model", tuple(sorted(model_keys())))
    for key, value in check_section(config, "hyperparams", tuple(sorted(training_keys()))).items():
        check_hyperparam(key, value, None)
    from shoal.envs import union_boundary_v0

    try:
        union_boundary_v0.parallel_env(**env_config(config))
    except (TypeError, ValueError) as exc:
        raise ValueError(f"config.env_kwargs: {exc}") from None


def load_config(path_or_name: str | Path) -> dict[str, Any]:
    """Load and validate an RLlib config by file path or shipped name."""
    data = read_config_file(path_or_name)
    validate_config(data)
    return data


def make_env(cfg: dict[str, Any]):
    """The RLlib env: the PettingZoo parallel env in ``ParallelPettingZooEnv``."""
    from ray.rllib.env.wrappers.pettingzoo_env import ParallelPettingZooEnv

    from shoal.envs import union_boundary_v0

    return ParallelPettingZooEnv(union_boundary_v0.parallel_env(**dict(cfg)))


def _shared_mapping(agent_id: str, *args: Any, **kwargs: Any) -> str:
    return module_for("shared", agent_id)


def _per_agent_mapping(agent_id: str, *args: Any, **kwargs: Any) -> str:
    return module_for("per-agent", agent_id)


def module_ids(config: dict[str, Any]) -> list[str]:
    from shoal.envs.tasks.scenarios import auv_scenario

    n = auv_scenario(config["scenario"]).n_vehicles
    layout = config.get("policies", "shared")
    return sorted({module_for(layout, a) for a in agent_ids(n)})


def build_algo_config(config: dict[str, Any]):
    """The ``PPOConfig`` of a validated shoal config (registers the env)."""
    PPOConfig = _import_rllib()
    from ray.rllib.core.rl_module.default_model_config import DefaultModelConfig
    from ray.tune.registry import register_env

    register_env(ENV_NAME, make_env)
    layout = config.get("policies", "shared")
    return (
        PPOConfig()
        .environment(ENV_NAME, env_config=env_config(config))
        .multi_agent(
            policies=set(module_ids(config)),
            policy_mapping_fn=_shared_mapping if layout == "shared" else _per_agent_mapping,
        )
        .env_runners(
            num_env_runners=int(config.get("n_env_runners", 0)), num_envs_per_env_runner=int(config.get("n_envs", 1))
        )
        .training(**config.get("hyperparams", {}))
        .rl_module(model_config=DefaultModelConfig(**config.get("model", {})))
        .debugging(seed=int(config.get("seed", 0)))
    )


def _save_checkpoint(algo, config: dict[str, Any], target: Path) -> None:
    """``algo.save_to_path`` into a temporary folder next to ``target``, then swap it in."""
    target.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}-", dir=target.parent))
    os.chmod(tmp, 0o777 & ~current_umask())  # mkdtemp's 0o700 would ignore the umask
    algo.save_to_path(str(tmp))
    (tmp / CONFIG_FILE).write_text(yaml.safe_dump(config, sort_keys=False))
    old = None
    if target.exists():
        old = target.parent / f".{target.name}-old-{os.getpid()}"
        os.replace(target, old)
    os.replace(tmp, target)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def save_periodic(algo, config: dict[str, Any], run_dir: Path, steps: int, iteration: int) -> Path:
    """``checkpoints/ckpt-<steps>`` and ``state.json`` pointing to it; older ones removed."""
    ckpt_dir = run_dir / "checkpoints"
    name = f"ckpt-{steps:010d}"
    _save_checkpoint(algo, config, ckpt_dir / name)
    checkpoints.save_json({"num_timesteps": steps, "iteration": iteration, "checkpoint": name}, ckpt_dir / "state.json")
    for old in ckpt_dir.glob("ckpt-*"):
        if old.name != name:
            shutil.rmtree(old, ignore_errors=True)
    return ckpt_dir / name


def evaluate_modules(modules: dict[str, Any], config: dict[str, Any], episodes: int, seed: int) -> list[float]:
    """Evaluation hook: per episode (seeds ``seed, seed + 1, ..``) the undiscounted
    per-agent mean of the dense reward (the SB3 path's selection criterion)."""
    from shoal.baselines.rllib_policy import module_actions
    from shoal.envs import union_boundary_v0

    env = union_boundary_v0.parallel_env(**dict(env_config(config), reward="dense"))
    layout = config.get("policies", "shared")
    returns = []
    for k in range(episodes):
        obs, _ = env.reset(seed=seed + k)
        total = 0.0
        while env.agents:
            agents = list(env.agents)
            act = module_actions(modules, layout, np.stack([obs[a] for a in agents]))
            obs, rew, _, _, _ = env.step({a: act[i] for i, a in enumerate(agents)})
            total += float(np.mean(list(rew.values())))
        returns.append(total)
    return returns


def _lifetime_steps(result: dict[str, Any]) -> int:
    from ray.rllib.utils.metrics import ENV_RUNNER_RESULTS, NUM_ENV_STEPS_SAMPLED_LIFETIME

    value = result.get(ENV_RUNNER_RESULTS, {}).get(NUM_ENV_STEPS_SAMPLED_LIFETIME)
    if value is None:
        value = result.get(NUM_ENV_STEPS_SAMPLED_LIFETIME, 0)
    return int(value)


def train(
    config: dict[str, Any],
    out: str | Path,
    resume: bool = False,
    max_seconds: float | None = None,
    address: str | None = None,
    num_cpus: int | None = None,
    torch_threads: int = 1,
    max_iterations: int | None = None,
    verbose: int = 0,
    overwrite: bool = False,
) -> dict[str, Any]:
    """Train (or resume) an RLlib run; returns ``run_dir``, ``num_timesteps``,
    ``iterations``, ``wall_clock_s`` and ``best_mean_reward`` (also in ``summary.json``).

    ``max_iterations`` stops after that many ``algo.train()`` calls (tests). A new run into
    a folder holding a run needs ``overwrite``; ``resume`` restores the last checkpoint,
    which RLlib unpickles, so it needs the ``checkpoint`` trust (``--trust-checkpoint``)."""
    validate_config(config)
    validate_run_options(torch_threads=torch_threads, max_seconds=max_seconds)
    run_dir = run_state.precheck(out, resume, overwrite)
    if resume:
        require("checkpoint", f"--resume {run_dir}: the RLlib checkpoint in {run_dir / 'checkpoints'}")
    with output_folder(run_dir, "shoal-train --backend rllib"):
        run_state.prepare(run_dir, resume, overwrite)
        return _train_locked(config, run_dir, resume, max_seconds, address, num_cpus, torch_threads, max_iterations,
                             verbose, overwrite)  # fmt: skip


def _train_locked(config, run_dir: Path, resume, max_seconds, address, num_cpus, torch_threads, max_iterations,
                  verbose, overwrite=False) -> dict[str, Any]:  # fmt: skip
    import torch

    from shoal.baselines.ray_backend import ray_session

    restore_from = None
    restored_steps = 0
    if resume:
        restore_from = latest_checkpoint(run_dir)
        if restore_from is None:
            raise FileNotFoundError(f"--resume: no checkpoint in {run_dir / 'checkpoints'}")
        restored_steps = int(run_state.read_state(run_dir).get("num_timesteps", 0))
        stored = yaml.safe_load((run_dir / "config.yaml").read_text())
        run_state.check_resume(stored, config, restored_steps)
    torch.set_num_threads(int(torch_threads))
    ev = config.get("eval", {})
    eval_freq, eval_episodes = int(ev.get("freq", 50_000)), int(ev.get("episodes", 2))
    eval_seed = int(ev.get("seed", 1_000_000))
    evals_file = run_dir / "evaluations.json"
    evaluations = json.loads(evals_file.read_text())["evaluations"] if resume and evals_file.exists() else []
    best = max((e["mean_reward"] for e in evaluations), default=-np.inf)
    best_step = max(evaluations, key=lambda e: e["mean_reward"])["num_timesteps"] if evaluations else None
    start = time.perf_counter()
    with ray_session(address, num_cpus):
        algo = build_algo_config(config).build_algo()
        try:
            if restore_from is not None:
                algo.restore_from_path(str(restore_from))
            elif overwrite:  # only now that the new run's algorithm exists
                run_state.clear_run(run_dir)
            checkpoints.atomic_write_bytes(
                run_dir / "config.yaml", lambda fh: fh.write(yaml.safe_dump(config, sort_keys=False).encode())
            )
            steps, iteration = restored_steps, 0
            last_ckpt = last_eval = restored_steps
            mids = module_ids(config)
            while steps < int(config["n_timesteps"]):
                result = algo.train()
                iteration += 1
                steps = max(restored_steps + 1, _lifetime_steps(result), steps + 1)
                out_of_time = max_seconds is not None and time.perf_counter() - start >= max_seconds
                last = steps >= int(config["n_timesteps"]) or out_of_time or iteration == max_iterations
                if verbose:
                    ret = result.get("env_runners", {}).get("episode_return_mean")
                    print(f"iteration {iteration}: {steps} env steps, episode return {ret}", flush=True)
                if steps - last_eval >= eval_freq or (last and not evaluations):
                    last_eval = steps
                    modules = {mid: algo.get_module(mid) for mid in mids}
                    returns = evaluate_modules(modules, config, eval_episodes, eval_seed)
                    mean = float(np.mean(returns))
                    evaluations.append({"num_timesteps": steps, "mean_reward": mean, "returns": returns})
                    if mean > best:
                        _save_checkpoint(algo, config, run_dir / "best")
                        best, best_step = mean, steps
                    checkpoints.save_json({"evaluations": evaluations}, evals_file)
                    print(run_state.evaluation_line(steps, returns, best, best_step), flush=True)
                if steps - last_ckpt >= int(config["checkpoint_freq"]) or last:
                    last_ckpt = steps
                    save_periodic(algo, config, run_dir, steps, iteration)
                if last:
                    break
            _save_checkpoint(algo, config, run_dir / "final")
        finally:
            algo.stop()
    summary = {"run_dir": str(run_dir), "num_timesteps": steps, "iterations": iteration,
               "wall_clock_s": time.perf_counter() - start,
               "best_mean_reward": None if not np.isfinite(best) else float(best),
               "config_sha256": checkpoints.config_sha256(config)}  # fmt: skip
    checkpoints.save_json(summary, run_dir / "summary.json")
    return summary


def apply_overrides(config: dict[str, Any], overrides: list[str]) -> dict[str, Any]:
    """Dotted ``key=value`` overrides (YAML values), validated like a config file."""
    return apply_config_overrides(copy.deepcopy(config), overrides, validate=validate_config)
