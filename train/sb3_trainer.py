"""The SB3 trainer of ``shoal-train`` (``--backend sb3``): one run folder, atomic checkpoints.

A run folder holds ``config.yaml`` (the resolved config), ``checkpoints/last.zip`` and
``checkpoints/vecnormalize.npz`` with ``checkpoints/state.json`` (step count and best
evaluation, :mod:`.run_state`), the best model on the held-out evaluation seeds
(``best_model.zip`` and ``best_vecnormalize.npz``), ``final_model.zip`` and
``final_vecnormalize.npz``, TensorBoard logs under ``tb/`` (always under the folder's
current path, also for a run moved and resumed) and ``evaluations.npz`` (every
evaluation of the run, resumed or not); with ``keep_checkpoints: true`` every checkpoint also as
a policy folder ``checkpoints/step-<N>/`` (:func:`publish_snapshot`). Every file is written atomically; the folder is
locked while the run trains (:func:`~shoal.baselines.results_io.output_folder`); nothing
is unpickled when a run is resumed (:mod:`shoal.baselines.sb3_files`).
"""

from __future__ import annotations

import math
import os
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

import yaml

from shoal.baselines.results_io import output_folder, sha256_file
from shoal.baselines.sb3_files import (
    algo_class,
    find_normalization,
    load_model,
    load_vecnormalize,
    save_model_and_stats,
)
from shoal.baselines.sb3_hyperparams import action_noise, sb3_hyperparams

from . import checkpoints, run_state
from .config import make_training_vec_env, validate_config, validate_run_options


def make_vec_env(config: dict[str, Any], n_envs: int, seed: int, training: bool = True):
    """The config's batched VecEnv (:data:`~shoal.envs.training_envs.TRAINING_ENVS`), wrapped in
    VecNormalize if configured."""
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    venv = make_training_vec_env(config, n_envs)
    venv.seed(seed)
    venv = VecMonitor(venv)
    norm = config.get("normalize", {})
    if norm.get("obs") or norm.get("reward"):
        venv = VecNormalize(
            venv,
            norm_obs=bool(norm.get("obs")),
            norm_reward=bool(norm.get("reward")) and training,
            gamma=config.get("hyperparams", {}).get("gamma", 0.99),
            training=training,
        )
    return venv


def _vecnormalize_of(venv):
    from stable_baselines3.common.vec_env import VecNormalize

    return venv if isinstance(venv, VecNormalize) else None


def save_model_with_stats(model, model_path: Path) -> None:
    """``model_path`` (``.zip``) and its normalisation statistics (``.npz``), atomically each, the pair
    recorded in the model (:func:`~shoal.baselines.sb3_files.save_model_and_stats`)."""
    save_model_and_stats(model, model_path, _vecnormalize_of(model.get_env()))


def save_checkpoint(model, run_dir: Path, state: dict[str, Any], config: dict[str, Any]) -> None:
    """Write ``checkpoints/last.zip``, ``vecnormalize.npz`` and ``state.json`` (the step
    count of the model, ``state``'s best evaluation, and the SHA-256 of ``last.zip`` and of the
    config's fixed keys, which a resume checks) atomically, the state last."""
    ckpt = run_dir / "checkpoints"
    save_model_with_stats(model, ckpt / "last.zip")
    state["num_timesteps"] = int(model.num_timesteps)
    state["model_sha256"] = sha256_file(ckpt / "last.zip")
    state["config_sha256"] = run_state.fixed_config_sha256(config)
    checkpoints.save_json(state, ckpt / "state.json")


def publish_snapshot(model, run_dir: Path) -> Path | None:
    """``checkpoints/step-<N>/`` of the model after ``N`` agent-steps of training: ``model.zip``,
    ``vecnormalize.npz`` and the run's ``config.yaml``, a policy folder for ``shoal-eval --policy
    sb3:...`` (``keep_checkpoints``: every ``checkpoint_freq`` steps and at the end). Written into a
    temporary folder beside it and renamed, so the folder appears whole or not at all; an existing one
    is kept (returns ``None``), never overwritten."""
    dest = run_dir / "checkpoints" / f"step-{int(model.num_timesteps)}"
    if dest.exists():
        return None
    tmp = Path(tempfile.mkdtemp(prefix=f".{dest.name}.", dir=dest.parent))
    try:
        save_model_with_stats(model, tmp / "model.zip")
        shutil.copyfile(run_dir / "config.yaml", tmp / "config.yaml")
        os.rename(tmp, dest)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    return dest


def _callbacks(config: dict[str, Any], run_dir: Path, state: dict[str, Any], max_seconds: float | None):
    """Checkpoints every ``checkpoint_freq`` steps, the evaluation (best model, log,
    one printed line per evaluation) and the wall-clock limit."""
    from stable_baselines3.common.callbacks import BaseCallback, CallbackList, EvalCallback

    from shoal.envs.training_envs import training_env

    freq = int(config["checkpoint_freq"])
    keep = bool(config.get("keep_checkpoints", False))

    class AtomicCheckpoint(BaseCallback):
        def _on_training_start(self) -> None:
            self._last = self.num_timesteps
            self._start = time.perf_counter()

        def _on_step(self) -> bool:
            if self.num_timesteps - self._last >= freq:
                self._last = self.num_timesteps
                save_checkpoint(self.model, run_dir, state, config)
            return max_seconds is None or time.perf_counter() - self._start < max_seconds

    class KeepSnapshots(BaseCallback):
        """``keep_checkpoints``: a policy folder every ``checkpoint_freq`` steps, taken when a rollout
        starts (after the update that the last rollout fed; during a rollout the step count runs
        ahead of the parameters)."""

        def _on_training_start(self) -> None:
            self._last = self.num_timesteps

        def _on_rollout_start(self) -> None:
            if self.num_timesteps - self._last >= freq:
                self._last = self.num_timesteps
                publish_snapshot(self.model, run_dir)

        def _on_step(self) -> bool:
            return True

    class SaveBest(BaseCallback):
        def _on_step(self) -> bool:
            save_model_with_stats(self.model, run_dir / "best_model.zip")
            state["best_mean_reward"] = float(self.parent.best_mean_reward)
            state["best_num_timesteps"] = int(self.num_timesteps)
            # The step count stays the last checkpoint's (state.json describes last.zip).
            checkpoints.save_json(state, run_dir / "checkpoints" / "state.json")
            return True

    class LogEvaluation(BaseCallback):
        def _on_step(self) -> bool:
            ev = self.parent
            returns, lengths = ev.evaluations_results[-1], ev.evaluations_length[-1]
            run_state.append_evaluation(run_dir, self.num_timesteps, returns, lengths)
            print(run_state.evaluation_line(self.num_timesteps, returns, run_state.best_of(state),
                                            state.get("best_num_timesteps")), flush=True)  # fmt: skip
            return True

    ev = config.get("eval", {})
    # Model selection on the env's evaluation reward (multi-AUV: the dense reward, whose
    # undiscounted episode sum is minus the integrated region error plus bonus and penalties;
    # the undiscounted sum of a potential-based shaping reward is not a selection criterion:
    # its (gamma - 1) sum(Phi) term grows the longer a policy stays far from the target).
    kind = training_env(config.get("env"))
    eval_config = dict(config, env_kwargs=dict(config.get("env_kwargs", {}), **kind.eval_env_kwargs))
    # One team per evaluation episode, stepped as one batch; every evaluation re-seeds it
    # to the same seeds (eval.seed .. eval.seed + episodes - 1), so successive evaluations
    # compare policies on the same episodes (common random numbers).
    n_episodes, eval_seed = int(ev.get("episodes", 2)), int(ev.get("seed", 1_000_000))
    eval_env = make_vec_env(eval_config, n_envs=n_episodes, seed=eval_seed, training=False)
    n_vehicles = kind.slots(config["scenario"])
    n_envs = int(config["n_envs"]) * n_vehicles

    class SameSeedsEval(EvalCallback):
        def _on_step(self) -> bool:
            if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
                self.eval_env.seed(eval_seed)
            return super()._on_step()

    evaluation = SameSeedsEval(
        eval_env,
        callback_on_new_best=SaveBest(),
        callback_after_eval=LogEvaluation(),
        n_eval_episodes=n_episodes * n_vehicles,
        eval_freq=max(1, int(ev.get("freq", 50_000)) // n_envs),
        # SB3 keeps its per-run lists here (a scratch file); the log of the run is evaluations.npz.
        log_path=str(run_dir / "checkpoints" / "sb3-eval"),
        deterministic=True,
        verbose=0,
    )
    evaluation.best_mean_reward = run_state.best_of(state)  # a resumed run keeps its best model unless beaten
    return CallbackList([AtomicCheckpoint(), evaluation, *([KeepSnapshots()] if keep else [])])


def train(
    config: dict[str, Any],
    out: str | Path,
    resume: bool = False,
    progress_bar: bool = True,
    torch_threads: int = 1,
    verbose: int = 0,
    max_seconds: float | None = None,
    overwrite: bool = False,
) -> dict[str, Any]:
    """Train (or resume) a run; returns a summary dict (``run_dir``, ``num_timesteps``,
    ``wall_clock_s``). A new run into a folder holding a run needs ``overwrite``; a
    resumed run's ``config`` may differ from its ``config.yaml`` only in
    :data:`~.run_state.RESUMABLE` keys. Everything is validated before any work."""
    validate_config(config)
    validate_run_options(torch_threads=torch_threads, max_seconds=max_seconds)
    import torch

    from .residual import zero_init_policy_output

    run_dir = Path(out)
    run_state.precheck(run_dir, resume, overwrite)
    with output_folder(run_dir, "shoal-train"):
        run_state.prepare(run_dir, resume, overwrite)
        state = run_state.read_state(run_dir) if resume else {}
        if resume:
            stored = yaml.safe_load((run_dir / "config.yaml").read_text())
            run_state.check_resume(stored, config, int(state.get("num_timesteps", 0)))
            run_state.check_checkpoint(run_dir, state, stored)
            run_state.recover_best(run_dir, state)
        torch.set_num_threads(int(torch_threads))
        seed = int(config.get("seed", 0))
        venv = make_vec_env(config, int(config["n_envs"]), seed)
        start = time.perf_counter()
        tb = str(run_dir.resolve() / "tb")
        if resume:
            last = run_dir / "checkpoints" / "last.zip"
            norm = find_normalization(last)
            if _vecnormalize_of(venv) is not None and norm is not None:
                venv = load_vecnormalize(norm, venv.venv)
            model = load_model(config["algo"], last, env=venv, config=config, tensorboard_log=tb)
            if int(model.num_timesteps) != int(state.get("num_timesteps", model.num_timesteps)):
                raise ValueError(f"--resume {run_dir}: state.json says {state['num_timesteps']} steps, last.zip holds "
                                 f"{model.num_timesteps}; the checkpoint is not consistent")  # fmt: skip
            noise = action_noise(config.get("hyperparams", {}), math.prod(venv.action_space.shape))
            if noise is not None:  # SB3 does not keep the noise in the model file
                model.action_noise = noise
        else:
            hyper = sb3_hyperparams(config.get("hyperparams", {}), action_dim=math.prod(venv.action_space.shape))
            try:
                policy = config.get("policy", "MlpPolicy")
                model = algo_class(config["algo"])(policy, venv, seed=seed, tensorboard_log=tb, verbose=verbose,
                                                   device="cpu", **hyper)  # fmt: skip
            except (TypeError, ValueError, RuntimeError, AssertionError, KeyError) as exc:
                venv.close()
                raise ValueError(f"config: SB3 cannot build the model from config.policy / config.hyperparams "
                                 f"({type(exc).__name__}: {exc}); {run_dir} is unchanged") from None  # fmt: skip
            if config.get("residual"):
                zero_init_policy_output(model)
            if overwrite:
                run_state.clear_run(run_dir)
            save_checkpoint(model, run_dir, state, config)
        # config.yaml last: a resumed run records its new step target once it can continue.
        checkpoints.atomic_write_bytes(
            run_dir / "config.yaml", lambda fh: fh.write(yaml.safe_dump(config, sort_keys=False).encode())
        )
        remaining = int(config["n_timesteps"]) - int(model.num_timesteps)
        if remaining > 0:
            model.learn(total_timesteps=remaining, callback=_callbacks(config, run_dir, state, max_seconds),
                        reset_num_timesteps=False, progress_bar=progress_bar, tb_log_name=config["algo"])  # fmt: skip
        save_checkpoint(model, run_dir, state, config)
        if config.get("keep_checkpoints", False):
            publish_snapshot(model, run_dir)  # the final model
        save_model_with_stats(model, run_dir / "final_model.zip")
        wall = time.perf_counter() - start
        best = run_state.best_of(state)
        summary = {"run_dir": str(run_dir), "num_timesteps": int(model.num_timesteps), "wall_clock_s": wall,
                   "best_mean_reward": best if math.isfinite(best) else None,
                   "config_sha256": checkpoints.config_sha256(config)}  # fmt: skip
        checkpoints.save_json(summary, run_dir / "summary.json")
        venv.close()
    return summary
