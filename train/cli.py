"""``shoal-train``: Stable-Baselines3 or RLlib on the shoal envs, with the residual option.

Examples::

    shoal-train --env union-boundary --algo ppo --residual --timesteps 2000000 --out runs/res-ppo
    shoal-train --env uvms --residual --out runs/uvms-residual   # residual PPO on the vehicle-manipulator
    shoal-train --config train/configs/sac_union-boundary.yaml --set hyperparams.learning_rate=1e-4
    shoal-train --resume runs/res-ppo                      # continue from the last checkpoint
    shoal-train --resume runs/res-ppo --timesteps 4000000  # ... to a larger step budget
    shoal-train --list
    shoal-train --backend rllib --algo ppo --env union-boundary --set policies=per-agent   # RLlib multi-agent PPO
    shoal-train --backend ray --sweep sweep.yaml --out runs/sweep   # a grid of runs on Ray Tune

``--backend sb3`` (the default for SB3 configs) is :mod:`shoal.train.sb3_trainer`;
``--backend rllib`` (the default for configs with ``backend: rllib``)
:mod:`shoal.train.rllib_backend`; ``--backend ray --sweep FILE`` :mod:`shoal.train.sweep`.

A run folder is never replaced by accident: a new run into a folder that holds one is
refused unless ``--overwrite``; ``--resume RUN`` continues it and may change only
``--timesteps`` (every other option is fixed by the run and refused);
the folder is locked while training (:mod:`shoal.train.run_state`). Every evaluation is
printed as a line (step, mean return with its 95 % interval, best so far), also when the
output goes to a file. Usage errors exit with status 2 and one line, like argparse.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import Any

from shoal.baselines.results_io import FolderLocked
from shoal.baselines.trust import KINDS as TRUST_KINDS
from shoal.baselines.trust import trusting

from . import rllib_backend
from .backends import BACKENDS, apply_any_overrides, backend_of, load_any_config
from .config import ALGOS, ENVS, apply_overrides, default_config_name, list_configs, load_config
from .sb3_trainer import make_vec_env, save_checkpoint, train
from .sweep import run_sweep

__all__ = ["BACKENDS", "backend_of", "build_parser", "load_any_config", "main", "make_vec_env", "save_checkpoint",
           "train"]  # fmt: skip

#: Options fixed by a run: refused together with ``--resume``.
_FIXED_ON_RESUME = ("config", "algo", "env", "scenario", "seed", "n_envs", "set", "residual", "overwrite", "sweep")


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="shoal-train", description="Train SB3 or RLlib agents on the shoal envs.")
    p.add_argument("--backend", choices=BACKENDS, help="sb3 (default for SB3 configs), rllib (multi-agent "
                   "RLlib on the PettingZoo env) or ray (a --sweep on Ray Tune)")  # fmt: skip
    p.add_argument("--sweep", metavar="FILE.yaml", help="sweep file for --backend ray (see shoal.train.sweep)")
    p.add_argument("--address", help="Ray cluster address for rllib / ray (default: a local Ray for the run)")
    p.add_argument("--num-cpus", type=int, help="CPUs of the local Ray started for rllib / ray")
    p.add_argument("--env", choices=ENVS, help="environment: union-boundary (multi-AUV, the default) or uvms "
                   "(vehicle-manipulator; --list shows its configs ppo_uvms*)")  # fmt: skip
    p.add_argument("--algo", choices=ALGOS, help="algorithm (default ppo)")
    p.add_argument("--residual", action="store_true", help="learn a correction on top of the adaptive law")
    p.add_argument("--config", help="YAML file or shipped config name (default: ALGO_ENV[-residual])")
    p.add_argument("--timesteps", type=int, help="total agent-steps (overrides n_timesteps; the one option "
                   "--resume may change)")  # fmt: skip
    p.add_argument("--n-envs", type=int, help="environments stepped together (overrides n_envs)")
    p.add_argument("--seed", type=int, help="training seed (overrides seed)")
    p.add_argument("--scenario", help="scenario name (overrides scenario)")
    p.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="override any config key")
    p.add_argument("--out", help="run folder (default runs/ALGO[-residual]-SEED); refused if it holds a run")
    p.add_argument("--overwrite", action="store_true", help="replace the run in --out (its files are removed)")
    p.add_argument("--resume", metavar="RUN_DIR", help="continue a run from its last checkpoint")
    p.add_argument("--trust-checkpoint", action="store_true", help="allow --resume of an RLlib run: RLlib reads "
                   "its checkpoints with pickle, which can run code; only for checkpoints you trust")  # fmt: skip
    p.add_argument("--trust-pickle", action="store_true", help="allow --resume of an SB3 run of an older shoal "
                   "whose checkpoints/vecnormalize.pkl is pickled (or convert it once: python -m "
                   "shoal.baselines.sb3_files --trust-pickle RUN_DIR)")  # fmt: skip
    p.add_argument("--torch-threads", type=int, default=1, help="torch threads per process (default 1)")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--max-minutes", type=float, help="stop (and save) after this much wall-clock")
    p.add_argument("--list", action="store_true", help="list envs and shipped configs")
    return p


def _cli_overrides(args: argparse.Namespace, residual_default: bool | None) -> list[str]:
    cli = [] if residual_default is None else [f"residual={str(residual_default).lower()}"]
    for key, value in (("n_timesteps", args.timesteps), ("n_envs", args.n_envs), ("seed", args.seed),
                       ("env", args.env), ("scenario", args.scenario)):  # fmt: skip
        if value is not None:
            cli.append(f"{key}={value}")
    return cli + list(args.set)


def _resumed(args: argparse.Namespace) -> tuple[dict[str, Any], str]:
    """The stored config of ``--resume RUN`` with the options a resume may change applied."""
    given = [name for name in _FIXED_ON_RESUME if getattr(args, name) not in (None, False, [])]
    if given:
        flag = "--" + given[0].replace("_", "-")
        raise ValueError(f"--resume {args.resume}: {flag} cannot be given on resume (the run fixes it); only "
                         "--timesteps may change; start a new run with another --out")  # fmt: skip
    if args.out is not None and Path(args.out).resolve() != Path(args.resume).resolve():
        raise ValueError(f"--resume {args.resume} trains into {args.resume}; --out {args.out} differs")
    if not (Path(args.resume) / "config.yaml").is_file():
        raise FileNotFoundError(f"--resume {args.resume}: no config.yaml there (not a shoal-train run folder)")
    config = load_any_config(Path(args.resume) / "config.yaml")
    if args.timesteps is not None:
        config = apply_any_overrides(config, [f"n_timesteps={args.timesteps}"])
    return config, args.resume


def _new_config(args: argparse.Namespace) -> tuple[dict[str, Any], str]:
    """The config of a new run from the CLI (SB3 or RLlib by ``--backend`` / the config's key)."""
    rllib = args.backend == "rllib" or (args.config is not None and backend_of(load_any_config(args.config)) == "rllib")
    if rllib:
        if args.algo is not None and args.algo not in rllib_backend.ALGOS:
            raise ValueError(f"--backend rllib: --algo must be one of {rllib_backend.ALGOS}, got {args.algo!r}")
        config = load_any_config(args.config or rllib_backend.DEFAULT_CONFIG)
        if backend_of(config) != "rllib":
            raise ValueError(f"--backend rllib: config {args.config!r} is an SB3 config (no 'backend: rllib')")
        config = rllib_backend.apply_overrides(config, _cli_overrides(args, True if args.residual else None))
        prefix = "rllib-"
    else:
        config = load_config(args.config or default_config_name(args.algo or "ppo", args.env or "union-boundary",
                                                                  args.residual))  # fmt: skip
        residual = bool(args.residual or config.get("residual")) if args.config is None or args.residual else None
        config = apply_overrides(config, _cli_overrides(args, residual))
        prefix = "" if config.get("env", "union-boundary") == "union-boundary" else f"{config['env']}-"
    name = f"{prefix}{config['algo']}{'-residual' if config.get('residual') else ''}-{config.get('seed', 0)}"
    return config, args.out or str(Path("runs") / name)


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    if args.list:
        print("envs:    " + ", ".join(ENVS))
        print("algos:   " + ", ".join(ALGOS))
        print("configs: " + ", ".join(list_configs()))
        return 0
    out = args.resume or args.out
    if args.out is not None and not args.out.strip():  # not silently the default folder
        print("shoal-train: error: --out: an empty name; give a folder", file=sys.stderr)
        return 2
    try:
        with trusting(*[k for k in TRUST_KINDS if getattr(args, f"trust_{k}")]):
            if args.sweep is not None or args.backend == "ray":
                return _main_sweep(args)
            config, out = _resumed(args) if args.resume else _new_config(args)
            return _train(args, config, out)
    except (ValueError, FileNotFoundError, ImportError) as exc:
        print(f"shoal-train: error: {exc}", file=sys.stderr)
        return 2
    except FolderLocked as exc:
        print(f"shoal-train: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        where = f"; the last checkpoint in {out} is kept: continue with --resume {out}" if out else ""
        print(f"shoal-train: interrupted{where}", file=sys.stderr)
        return 130


def _train(args: argparse.Namespace, config: dict[str, Any], out: str) -> int:
    max_seconds = None if args.max_minutes is None else 60.0 * args.max_minutes
    common = dict(resume=bool(args.resume), overwrite=args.overwrite, max_seconds=max_seconds,
                  torch_threads=args.torch_threads)  # fmt: skip
    if backend_of(config) == "rllib":
        if args.backend not in (None, "rllib"):
            raise ValueError(f"--backend {args.backend}: {out} is an RLlib run")
        summary = rllib_backend.train(config, out, address=args.address, num_cpus=args.num_cpus,
                                      verbose=0 if args.no_progress else 1, **common)  # fmt: skip
        print(f"trained {summary['num_timesteps']} env steps ({summary['iterations']} iterations) in "
              f"{summary['wall_clock_s']:.0f} s -> {summary['run_dir']}")  # fmt: skip
        return 0
    if args.backend not in (None, "sb3"):
        raise ValueError(f"--backend {args.backend}: {out} is an SB3 run")
    if args.address is not None or args.num_cpus is not None:
        raise ValueError("--address and --num-cpus apply to --backend rllib or ray only")
    summary = train(config, out, progress_bar=not args.no_progress, **common)
    print(f"trained {summary['num_timesteps']} steps in {summary['wall_clock_s']:.0f} s -> {summary['run_dir']}")
    return 0


def _main_sweep(args: argparse.Namespace) -> int:
    """``--backend ray --sweep FILE``: every trial of the sweep on Ray Tune."""
    if args.backend != "ray" or args.sweep is None:
        raise ValueError("--sweep FILE and --backend ray go together")
    out = args.out or str(Path("runs") / f"sweep-{Path(args.sweep).stem}")
    try:
        result = run_sweep(args.sweep, out, address=args.address, num_cpus=args.num_cpus)
    except RuntimeError as exc:
        if isinstance(exc, FolderLocked):
            raise
        print(f"shoal-train: error: {exc}", file=sys.stderr)
        return 1
    for row in result["trials"]:
        print(f"{row['name']}: {row.get('num_timesteps')} steps, {row.get('wall_clock_s', 0):.0f} s"
              f"{' (already done)' if row.get('skipped') else ''} -> {row['run_dir']}")  # fmt: skip
    print(f"sweep of {len(result['trials'])} trials -> {Path(out) / 'sweep.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
