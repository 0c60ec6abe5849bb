"""Learning curves of ``shoal-train`` runs: ``python -m shoal.train.curves RUN [RUN ...] --out FILE``.

Plots the mean evaluation return on the held-out seeds (``RUN/evaluations.npz``, written
by the evaluation callback; dense reward, so minus the integrated region error plus
bonuses) against agent-steps, one line per run, with the spread over the evaluation
episodes shaded. The figure is written atomically.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from shoal.baselines.plots import save_figure


def plot_learning_curves(runs: list[str | Path], out: str | Path, labels: list[str] | None = None) -> Path:
    """Write the learning curves of ``runs`` to ``out`` (PNG); returns the path."""
    fig = Figure(figsize=(7, 4.2))
    ax = fig.add_subplot(1, 1, 1)
    for i, run in enumerate(runs):
        path = Path(run) / "evaluations.npz"
        if not path.is_file():
            raise FileNotFoundError(f"{path} does not exist (run the evaluation callback first)")
        data = np.load(path)
        steps, returns = data["timesteps"], data["results"]
        mean = returns.mean(axis=1)
        label = labels[i] if labels else Path(run).name
        ax.plot(steps, mean, label=label)
        ax.fill_between(steps, returns.min(axis=1), returns.max(axis=1), alpha=0.2)
    ax.set_xlabel("agent-steps")
    ax.set_ylabel("evaluation return per vehicle (dense, symlog)")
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
