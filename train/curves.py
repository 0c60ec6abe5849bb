"""Learning curves of ``shoal-train`` runs: ``python -m shoal.train.curves RUN [RUN ...] --out FILE``.

Plots the mean evaluation return on the held-out seeds (``RUN/evaluations.npz``, written
by the evaluation callback; dense reward, so minus the integrated region error plus
bonuses) against agent-steps, one line per run, with a 95 % confidence band of that mean:
a t-interval over the evaluation *episodes* (each episode's vehicles averaged first,
since the vehicles of one team episode are not independent draws). The figure is written
atomically.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import yaml
from matplotlib.figure import Figure
from scipy import stats

from shoal.baselines.plots import save_figure
from shoal.envs.training_envs import training_env


def _vehicles_per_episode(run: Path) -> int:
    """Policy slots (vehicles) of the run's scenario (its ``config.yaml``); 1 when unknown."""
    try:
        config = yaml.safe_load((run / "config.yaml").read_text())
        return training_env(config.get("env")).slots(config["scenario"])
    except (OSError, KeyError, TypeError, ValueError, yaml.YAMLError):
        return 1


def learning_curve(run: str | Path, level: float = 0.95) -> dict[str, np.ndarray]:
    """``timesteps``, ``mean``, ``low``, ``high`` and ``n_episodes`` of a run's evaluations:
    per evaluation the mean return per vehicle and its ``level`` t-interval over episodes."""
    run = Path(run)
    path = run / "evaluations.npz"
    if not path.is_file():
        raise FileNotFoundError(f"{path} does not exist (run the evaluation callback first)")
    data = np.load(path, allow_pickle=False)  # a user-pointed file: never unpickled
    steps, returns = data["timesteps"], np.asarray(data["results"], dtype=float)
    n_vehicles = _vehicles_per_episode(run)
    if returns.shape[1] % n_vehicles:
        n_vehicles = 1
    episodes = returns.reshape(len(steps), -1, n_vehicles).mean(axis=2)  # (evals, episodes)
    n = episodes.shape[1]
    mean = episodes.mean(axis=1)
    half = (stats.t.ppf(0.5 + level / 2, n - 1) * episodes.std(axis=1, ddof=1) / np.sqrt(n)) if n > 1 else 0 * mean
    return {"timesteps": steps, "mean": mean, "low": mean - half, "high": mean + half,
            "n_episodes": np.full(len(steps), n)}  # fmt: skip


def plot_learning_curves(runs: list[str | Path], out: str | Path, labels: list[str] | None = None) -> Path:
    """Write the learning curves of ``runs`` to ``out`` (PNG); returns the path."""
    fig = Figure(figsize=(7, 4.2))
    ax = fig.add_subplot(1, 1, 1)
    for i, run in enumerate(runs):
        curve = learning_curve(run)
        label = labels[i] if labels else Path(run).name
        n = int(curve["n_episodes"][0])
        ax.plot(curve["timesteps"], curve["mean"], label=f"{label} ({n} episodes per point)")
        ax.fill_between(curve["timesteps"], curve["low"], curve["high"], alpha=0.25)
    ax.set_xlabel("agent-steps")
    ax.set_ylabel("evaluation return per vehicle (dense, symlog)\nmean and 95 % CI over episodes")
    ax.set_yscale("symlog", linthresh=10.0)
    ax.grid(alpha=0.3)
    ax.legend()
    fig.tight_layout()
    return save_figure(fig, out)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Plot shoal-train learning curves.")
    parser.add_argument("runs", nargs="+", help="run folders")
    parser.add_argument("--out", default="learning_curve.png")
    parser.add_argument("--labels", nargs="*", help="one label per run")
    args = parser.parse_args(argv)
    print(plot_learning_curves(args.runs, args.out, args.labels))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
