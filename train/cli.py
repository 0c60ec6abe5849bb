"""``shoal-train``: Stable-Baselines3 on the shoal envs, with the residual option.

Examples::

    shoal-train --env union-boundary --algo ppo --residual --timesteps 2000000 --out runs/res-ppo
    shoal-train --config train/configs/sac_union-boundary.yaml --set hyperparams.learning_rate=1e-4
    shoal-train --resume runs/res-ppo          # continue from the last checkpoint
    shoal-train --list
    shoal-train --backend rllib --algo ppo --env union-boundary --set policies=per-agent   # RLlib multi-agent PPO
    shoal-train --backend ray --sweep sweep.yaml --out runs/sweep   # a grid of runs on Ray Tune

``--backend sb3`` (the default for SB3 configs) is described below; ``--backend rllib``
(the default for configs with ``backend: rllib``) in :mod:`shoal.train.rllib_backend`;
``--backend ray --sweep FILE`` in :mod:`shoal.train.sweep`.

A run folder holds ``config.yaml`` (the resolved config), ``checkpoints/last.zip`` and
``checkpoints/vecnormalize.pkl`` with ``checkpoints/state.json`` (step count), the best
model on the held-out evaluation seeds (``best_model.zip`` and its normalisation),
``final_model.zip``, TensorBoard logs under ``tb/`` and ``evaluations.json``. Every
file is written atomically.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path
from typing import Any

import yaml

from . import checkpoints
from .config import (
    ALGOS,
    ENVS,
    apply_overrides,
    default_config_name,
    list_configs,
    load_config,
)


def make_vec_env(config: dict[str, Any], n_envs: int, seed: int, training: bool = True):
    """The batched VecEnv (parameter sharing), wrapped in VecNormalize if configured."""
    from stable_baselines3.common.vec_env import VecMonitor, VecNormalize

    from shoal.envs.vec_env import UnionBoundaryVecEnv

    venv = UnionBoundaryVecEnv(
        n_envs=n_envs,
        scenario=config["scenario"],
        residual=bool(config.get("residual")),
        **config.get("env_kwargs", {}),
    )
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


class _AtomicCheckpoint:
    """SB3 callback factory: saves model, normalisation and step count every ``freq`` steps."""

    @staticmethod
    def make(run_dir: Path, freq: int):
        from stable_baselines3.common.callbacks import BaseCallback

        class AtomicCheckpointCallback(BaseCallback):
            def __init__(self) -> None:
                super().__init__()
                self._last = 0

            def _on_step(self) -> bool:
                if self.num_timesteps - self._last >= freq:
                    self._last = self.num_timesteps
                    save_checkpoint(self.model, run_dir)
                return True

        return AtomicCheckpointCallback()


def _wall_clock_limit(seconds: float | None):
    """Callback that stops training after ``seconds`` of wall-clock (``None``: no limit)."""
    from stable_baselines3.common.callbacks import BaseCallback

    class WallClockLimit(BaseCallback):
        def _on_training_start(self) -> None:
            self._start = time.perf_counter()

        def _on_step(self) -> bool:
            return seconds is None or time.perf_counter() - self._start < seconds

    return WallClockLimit()


def save_checkpoint(model, run_dir: Path) -> None:
    """Write ``checkpoints/last.zip``, ``vecnormalize.pkl`` and ``state.json`` atomically."""
    ckpt = run_dir / "checkpoints"
    checkpoints.save_model(model, ckpt / "last.zip")
    checkpoints.save_vecnormalize(_vecnormalize_of(model.get_env()), ckpt / "vecnormalize.pkl")
    checkpoints.save_json({"num_timesteps": int(model.num_timesteps)}, ckpt / "state.json")


def _eval_callback(config: dict[str, Any], run_dir: Path):
    from stable_baselines3.common.callbacks import BaseCallback, EvalCallback

    from shoal.envs.tasks.scenarios import get_scenario

    ev = config.get("eval", {})
    # Model selection on the dense reward: its undiscounted episode sum is minus the
    # integrated region error (plus bonus and penalties). The undiscounted sum of a
    # potential-based shaping reward is not a selection criterion: its (gamma - 1) sum(Phi)
    # term grows the longer a policy stays far from the target.
    eval_config = dict(config, env_kwargs=dict(config.get("env_kwargs", {}), reward="dense"))
    # One team per evaluation episode, stepped as one batch; every evaluation re-seeds
    # it to the same seeds (eval.seed .. eval.seed + episodes - 1), so successive
    # evaluations compare policies on the same episodes (common random numbers).
    n_episodes = int(ev.get("episodes", 2))
    eval_seed = int(ev.get("seed", 1_000_000))
    eval_env = make_vec_env(eval_config, n_envs=n_episodes, seed=eval_seed, training=False)
    n_vehicles = get_scenario(config["scenario"]).n_vehicles

    class SaveBest(BaseCallback):
        def _on_step(self) -> bool:
            checkpoints.save_model(self.model, run_dir / "best_model.zip")
            checkpoints.save_vecnormalize(_vecnormalize_of(self.model.get_env()), run_dir / "best_vecnormalize.pkl")
            return True

    class SameSeedsEval(EvalCallback):
        def _on_step(self) -> bool:
            if self.eval_freq > 0 and self.n_calls % self.eval_freq == 0:
                self.eval_env.seed(eval_seed)
            return super()._on_step()

    n_envs = int(config["n_envs"]) * n_vehicles
    return SameSeedsEval(
        eval_env,
        callback_on_new_best=SaveBest(),
        n_eval_episodes=n_episodes * n_vehicles,
        eval_freq=max(1, int(ev.get("freq", 50_000)) // n_envs),
        log_path=str(run_dir),
        deterministic=True,
        verbose=0,
    )


def train(
    config: dict[str, Any],
    out: str | Path,
    resume: bool = False,
    progress_bar: bool = True,
    torch_threads: int = 1,
    verbose: int = 0,
    max_seconds: float | None = None,
) -> dict[str, Any]:
    """Train (or resume) a run; returns a summary dict (``run_dir``, ``num_timesteps``,
    ``wall_clock_s``). The tests call this; :func:`main` is its command line."""
    import stable_baselines3
    import torch
    from stable_baselines3.common.callbacks import CallbackList

    from .residual import zero_init_policy_output

    torch.set_num_threads(int(torch_threads))
    run_dir = Path(out)
    run_dir.mkdir(parents=True, exist_ok=True)
    algo_cls = {"ppo": stable_baselines3.PPO, "sac": stable_baselines3.SAC, "td3": stable_baselines3.TD3}[
        config["algo"]
    ]
    seed = int(config.get("seed", 0))
    venv = make_vec_env(config, int(config["n_envs"]), seed)
    start = time.perf_counter()
    if resume:
        state_file = run_dir / "checkpoints" / "state.json"
        if not state_file.exists():
            raise FileNotFoundError(f"--resume: no checkpoint in {run_dir / 'checkpoints'}")
        norm_file = run_dir / "checkpoints" / "vecnormalize.pkl"
        if _vecnormalize_of(venv) is not None and norm_file.exists():
            venv = checkpoints.load_vecnormalize(norm_file, venv.venv)
        model = checkpoints.load_algo(config["algo"], run_dir / "checkpoints" / "last.zip", env=venv)
    else:
        hyper = dict(config.get("hyperparams", {}))
        model = algo_cls(
            config.get("policy", "MlpPolicy"),
            venv,
            seed=seed,
            tensorboard_log=str(run_dir / "tb"),
            verbose=verbose,
            device="cpu",
            **hyper,
        )
        if config.get("residual"):
            zero_init_policy_output(model)
        checkpoints.atomic_write_bytes(
            run_dir / "config.yaml", lambda fh: fh.write(yaml.safe_dump(config, sort_keys=False).encode())
        )
        save_checkpoint(model, run_dir)
    remaining = int(config["n_timesteps"]) - int(model.num_timesteps)
    callbacks = CallbackList(
        [
            _AtomicCheckpoint.make(run_dir, int(config["checkpoint_freq"])),
            _eval_callback(config, run_dir),
            _wall_clock_limit(max_seconds),
        ]
    )
    if remaining > 0:
        model.learn(
            total_timesteps=remaining,
            callback=callbacks,
            reset_num_timesteps=False,
            progress_bar=progress_bar,
            tb_log_name=config["algo"],
        )
    save_checkpoint(model, run_dir)
    checkpoints.save_model(model, run_dir / "final_model.zip")
    checkpoints.save_vecnormalize(_vecnormalize_of(model.get_env()), run_dir / "final_vecnormalize.pkl")
    wall = time.perf_counter() - start
    summary = {"run_dir": str(run_dir), "num_timesteps": int(model.num_timesteps), "wall_clock_s": wall}
    checkpoints.save_json(summary, run_dir / "summary.json")
    venv.close()
    return summary


#: Training backends of ``shoal-train --backend``.
BACKENDS = ("sb3", "rllib", "ray")


def backend_of(config: dict[str, Any]) -> str:
    """``rllib`` for a config with ``backend: rllib``, else ``sb3``."""
    return "rllib" if config.get("backend") == "rllib" else "sb3"


def load_any_config(path_or_name: str | Path) -> dict[str, Any]:
    """Load an SB3 or RLlib config (by its ``backend`` key) by path or shipped name."""
    from .config import config_dir

    path = Path(path_or_name)
    if not path.exists():
        path = config_dir() / f"{path_or_name}.yaml"
    try:
        with open(path) as fh:
            raw = yaml.safe_load(fh)
    except (OSError, yaml.YAMLError):
        raw = None
    if isinstance(raw, dict) and raw.get("backend") == "rllib":
        from . import rllib_backend

        return rllib_backend.load_config(path)
    return load_config(path_or_name)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="shoal-train", description="Train SB3 or RLlib agents on the shoal envs.")
    p.add_argument("--backend", choices=BACKENDS, help="sb3 (default for SB3 configs), rllib (multi-agent "
                   "RLlib on the PettingZoo env) or ray (a --sweep on Ray Tune)")  # fmt: skip
    p.add_argument("--sweep", metavar="FILE.yaml", help="sweep file for --backend ray (see shoal.train.sweep)")
    p.add_argument("--address", help="Ray cluster address for rllib / ray (default: a local Ray for the run)")
    p.add_argument("--num-cpus", type=int, help="CPUs of the local Ray started for rllib / ray")
    p.add_argument("--env", default="union-boundary", choices=ENVS)
    p.add_argument("--algo", default="ppo", choices=ALGOS)
    p.add_argument("--residual", action="store_true", help="learn a correction on top of the adaptive law")
    p.add_argument("--config", help="YAML file or shipped config name (default: ALGO_ENV[-residual])")
    p.add_argument("--timesteps", type=int, help="total agent-steps (overrides n_timesteps)")
    p.add_argument("--n-envs", type=int, help="environments stepped together (overrides n_envs)")
    p.add_argument("--seed", type=int, help="training seed (overrides seed)")
    p.add_argument("--scenario", help="scenario name (overrides scenario)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override any config key")
    p.add_argument("--out", help="run folder (default runs/ALGO[-residual]-SEED)")
    p.add_argument("--resume", metavar="RUN_DIR", help="continue a run from its last checkpoint")
    p.add_argument("--torch-threads", type=int, default=1, help="torch threads per process (default 1)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--max-minutes", type=float, help="stop (and save) after this much wall-clock")
    p.add_argument("--list", action="store_true", help="list envs and shipped configs")
    return p


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.list:
        print("envs:    " + ", ".join(ENVS))
        print("algos:   " + ", ".join(ALGOS))
        print("configs: " + ", ".join(list_configs()))
        return 0
    if args.sweep is not None or args.backend == "ray":
        return _main_sweep(args)
    try:
        if args.resume:
            config = load_any_config(Path(args.resume) / "config.yaml")
            out = args.resume
        elif args.backend == "rllib" or (args.config and backend_of(load_any_config(args.config)) == "rllib"):
            return _main_rllib(args)
        else:
            config = load_config(args.config or default_config_name(args.algo, args.env, args.residual))
            cli = []
            if args.config is None or args.residual:
                cli.append(f"residual={str(bool(args.residual or config.get('residual'))).lower()}")
            for key, value in (
                ("n_timesteps", args.timesteps),
                ("n_envs", args.n_envs),
                ("seed", args.seed),
                ("scenario", args.scenario),
            ):
                if value is not None:
                    cli.append(f"{key}={value}")
            config = apply_overrides(config, cli + list(args.set))
            name = f"{config['algo']}{'-residual' if config.get('residual') else ''}-{config.get('seed', 0)}"
            out = args.out or str(Path("runs") / name)
        if backend_of(config) == "rllib":
            return _main_rllib(args, config, out)
        if args.backend not in (None, "sb3"):
            raise ValueError(f"--backend {args.backend}: {out} is an SB3 run")
        if args.address is not None or args.num_cpus is not None:
            raise ValueError("--address and --num-cpus apply to --backend rllib or ray only")
        summary = train(
            config,
            out,
            resume=bool(args.resume),
            progress_bar=not args.no_progress,
            torch_threads=args.torch_threads,
            max_seconds=None if args.max_minutes is None else 60.0 * args.max_minutes,
        )
    except (ValueError, FileNotFoundError) as exc:
        print(f"shoal-train: error: {exc}", file=sys.stderr)
        return 2
    print(f"trained {summary['num_timesteps']} steps in {summary['wall_clock_s']:.0f} s -> {summary['run_dir']}")
    return 0


def _main_rllib(args: argparse.Namespace, config: dict[str, Any] | None = None, out: str | None = None) -> int:
    """``--backend rllib``: build the config from the CLI (or take a resumed run's), train."""
    from . import rllib_backend

    try:
        if config is None:
            if args.algo not in rllib_backend.ALGOS:
                raise ValueError(f"--backend rllib: --algo must be one of {rllib_backend.ALGOS}, got {args.algo!r}")
            config = load_any_config(args.config or rllib_backend.DEFAULT_CONFIG)
            if backend_of(config) != "rllib":
                raise ValueError(f"--backend rllib: config {args.config!r} is an SB3 config (no 'backend: rllib')")
            cli = ["residual=true"] if args.residual else []
            for key, value in (("n_timesteps", args.timesteps), ("n_envs", args.n_envs), ("seed", args.seed),
                               ("scenario", args.scenario)):  # fmt: skip
                if value is not None:
                    cli.append(f"{key}={value}")
            config = rllib_backend.apply_overrides(config, cli + list(args.set))
            name = f"rllib-{config['algo']}{'-residual' if config.get('residual') else ''}-{config.get('seed', 0)}"
            out = args.out or str(Path("runs") / name)
        elif args.backend not in (None, "rllib"):
            raise ValueError(f"--backend {args.backend}: {out} is an RLlib run")
        summary = rllib_backend.train(
            config,
            out,
            resume=bool(args.resume),
            max_seconds=None if args.max_minutes is None else 60.0 * args.max_minutes,
            address=args.address,
            num_cpus=args.num_cpus,
            torch_threads=args.torch_threads,
            verbose=0 if args.no_progress else 1,
        )
    except (ValueError, FileNotFoundError, ImportError) as exc:
        print(f"shoal-train: error: {exc}", file=sys.stderr)
        return 2
    print(f"trained {summary['num_timesteps']} env steps ({summary['iterations']} iterations) in "
          f"{summary['wall_clock_s']:.0f} s -> {summary['run_dir']}")  # fmt: skip
    return 0


def _main_sweep(args: argparse.Namespace) -> int:
    """``--backend ray --sweep FILE``: every trial of the sweep on Ray Tune."""
    if args.backend != "ray" or args.sweep is None:
        print("shoal-train: error: --sweep FILE and --backend ray go together", file=sys.stderr)
        return 2
    from .sweep import run_sweep

    out = args.out or str(Path("runs") / f"sweep-{Path(args.sweep).stem}")
    try:
        result = run_sweep(args.sweep, out, address=args.address, num_cpus=args.num_cpus)
    except (ValueError, FileNotFoundError, ImportError, RuntimeError) as exc:
        print(f"shoal-train: error: {exc}", file=sys.stderr)
        return 2 if not isinstance(exc, RuntimeError) else 1
    for row in result["trials"]:
        print(f"{row['name']}: {row.get('num_timesteps')} steps, {row.get('wall_clock_s', 0):.0f} s"
              f"{' (already done)' if row.get('skipped') else ''} -> {row['run_dir']}")  # fmt: skip
    print(f"sweep of {len(result['trials'])} trials -> {Path(out) / 'sweep.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
