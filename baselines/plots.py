"""Figures of an evaluation episode (matplotlib, headless).

* :func:`plot_trajectories_3d`: the vehicles' paths with the boundaries (wireframes of the
  sphere and ellipsoid at the final reference position) and the slots, as in Fig. 1 of
  [A section 4];
* :func:`plot_projections`: XY, XZ and YZ projections of the same (Fig. 2);
* :func:`plot_time_series`: ``P_T(t)``, ``V(t)``, ``|tau(t)|`` and the adaptive estimate.

Figures are drawn on :class:`matplotlib.figure.Figure` with the Agg canvas (no pyplot,
no global backend change) and written atomically: to a temporary file in the target
folder, then ``os.replace``. The z axis is NED depth (positive down) and is drawn
inverted, so "up" is up on the page.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from numpy.typing import NDArray

from shoal.envs.fileio import atomic_write
from shoal.envs.tasks.obstacles import outline
from shoal.envs.tasks.scenarios import BoundarySpec, Scenario

Array = NDArray[np.float64]

_AXES = ("x (m, north)", "y (m, east)", "z (m, down)")


def save_figure(fig: Figure, path: str | os.PathLike, dpi: int = 120) -> Path:
    """Write ``fig`` to ``path`` atomically (temporary file + ``os.replace``)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    FigureCanvasAgg(fig)
    fmt = path.suffix.lstrip(".") or "png"
    atomic_write(path, lambda fh: fig.savefig(fh, format=fmt, dpi=dpi))
    return path


def _semi_axes(b: BoundarySpec) -> Array:
    if b.shape == "sphere":
        return np.full(3, float(b.size[0]))
    return np.asarray(b.size, dtype=float)


def _final_reference(record: Mapping[str, Any]) -> Array:
    if record.get("final_reference") is not None:
        return np.asarray(record["final_reference"], dtype=float)
    if record.get("reference_position") is not None:
        return np.asarray(record["reference_position"][-1], dtype=float)
    raise ValueError("record: needs final_reference or reference_position (record=True)")


def _colours(n: int) -> list:
    import matplotlib

    cmap = matplotlib.colormaps["tab10"]
    return [cmap(i % 10) for i in range(n)]


def plot_trajectories_3d(record: Mapping[str, Any], scenario: Scenario, path) -> Path:
    """3-D paths, boundary wireframes and slots at the final reference (Fig. 1)."""
    pos = np.asarray(record["position"], dtype=float)
    ref = _final_reference(record)
    fig = Figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 25), np.linspace(0, np.pi, 13))
    for b, ls in zip(scenario.boundaries, ("-", "--", ":", "-."), strict=False):
        a = _semi_axes(b)
        c = ref + np.asarray(b.center, dtype=float)
        ax.plot_wireframe(
            c[0] + a[0] * np.cos(u) * np.sin(v),
            c[1] + a[1] * np.sin(u) * np.sin(v),
            c[2] + a[2] * np.cos(v),
            color="0.6", linewidth=0.4, linestyle=ls, label=f"{b.shape} boundary",
        )  # fmt: skip
    cols = _colours(pos.shape[1])
    slots = ref + np.asarray(scenario.slots, dtype=float)
    for i in range(pos.shape[1]):
        ax.plot(pos[:, i, 0], pos[:, i, 1], pos[:, i, 2], color=cols[i], label=f"AUV {i + 1}")
        ax.scatter(*pos[0, i], color=cols[i], marker="o", s=20)
        ax.scatter(*slots[i], color=cols[i], marker="*", s=80, edgecolor="k", linewidth=0.5)
    if record.get("reference_position") is not None:
        r = np.asarray(record["reference_position"])
        ax.plot(r[:, 0], r[:, 1], r[:, 2], color="k", linestyle=":", label="reference")
    t_end = float(np.asarray(record["t"])[-1])
    for ob in scenario.obstacles:  # outlines at the end of the episode
        c = np.asarray(ob.center, dtype=float) + np.asarray(ob.velocity, dtype=float) * t_end
        if ob.shape == "sphere":
            ax.plot_wireframe(c[0] + ob.radius * np.cos(u) * np.sin(v), c[1] + ob.radius * np.sin(u) * np.sin(v),
                              c[2] + ob.radius * np.cos(v), color="tab:brown", linewidth=0.5)  # fmt: skip
        else:
            zs = np.linspace(float(pos[..., 2].min()) - 0.5, float(pos[..., 2].max()) + 0.5, 2)
            uu, zz = np.meshgrid(np.linspace(0, 2 * np.pi, 25), zs)
            ax.plot_wireframe(c[0] + ob.radius * np.cos(uu), c[1] + ob.radius * np.sin(uu), zz,
                              color="tab:brown", linewidth=0.5)  # fmt: skip
    ax.set_xlabel(_AXES[0])
    ax.set_ylabel(_AXES[1])
    ax.set_zlabel(_AXES[2])
    ax.invert_zaxis()
    ax.set_title(f"{record.get('scenario', scenario.name)} / {record.get('policy', '')}: "
                 "paths (o start, * slot)")  # fmt: skip
    ax.legend(loc="upper left", fontsize=7)
    return save_figure(fig, path)


def plot_projections(record: Mapping[str, Any], scenario: Scenario, path) -> Path:
    """XY, XZ and YZ projections of paths, boundary outlines and slots (Fig. 2)."""
    pos = np.asarray(record["position"], dtype=float)
    ref = _final_reference(record)
    slots = ref + np.asarray(scenario.slots, dtype=float)
    cols = _colours(pos.shape[1])
    fig = Figure(figsize=(13, 4.4))
    s = np.linspace(0, 2 * np.pi, 200)
    for k, (i, j) in enumerate(((0, 1), (0, 2), (1, 2))):
        ax = fig.add_subplot(1, 3, k + 1)
        for b in scenario.boundaries:
            a = _semi_axes(b)
            c = ref + np.asarray(b.center, dtype=float)
            ax.plot(c[i] + a[i] * np.cos(s), c[j] + a[j] * np.sin(s), color="0.6", lw=0.8)
        for n in range(pos.shape[1]):
            ax.plot(pos[:, n, i], pos[:, n, j], color=cols[n], label=f"AUV {n + 1}")
            ax.plot(pos[0, n, i], pos[0, n, j], "o", color=cols[n], ms=4)
            ax.plot(slots[n, i], slots[n, j], "*", color=cols[n], ms=10, mec="k", mew=0.5)
        depth = (float(pos[..., 2].min()) - 0.5, float(pos[..., 2].max()) + 0.5)
        t_end = float(np.asarray(record["t"])[-1])
        for k_ob, ob in enumerate(scenario.obstacles):
            for t_ob, style in ((0.0, ":"), (t_end, "-")) if any(ob.velocity) else ((t_end, "-"),):
                pts = outline(ob, t_ob, (i, j), depth)
                label = f"obstacle ({ob.shape})" if (k == 0 and k_ob == 0 and style == "-") else None
                ax.fill(pts[:, 0], pts[:, 1], color="tab:brown", alpha=0.25 if style == "-" else 0.08, label=label)
                ax.plot(pts[:, 0], pts[:, 1], style, color="tab:brown", lw=0.8)
        ax.set_xlabel(_AXES[i])
        ax.set_ylabel(_AXES[j])
        if j == 2:
            ax.invert_yaxis()
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(True, alpha=0.3)
    fig.axes[0].legend(fontsize=7)
    fig.suptitle(f"{record.get('scenario', scenario.name)} / {record.get('policy', '')}: projections")
    fig.tight_layout()
    return save_figure(fig, path)


def plot_time_series(record: Mapping[str, Any], scenario: Scenario, path) -> Path:
    """``P_T`` per vehicle, ``V``, ``|tau|`` per vehicle and the relative change of the
    adaptive estimate ``|theta_hat(t) - theta_hat(0)| / |theta_hat(0)|`` per vehicle."""
    t = np.asarray(record["t"], dtype=float)
    union = np.asarray(record["union"], dtype=float)
    tau = np.asarray(record["tau"], dtype=float)
    cols = _colours(union.shape[1])
    fig = Figure(figsize=(10, 7.5))
    axes = [fig.add_subplot(2, 2, k + 1) for k in range(4)]
    for n in range(union.shape[1]):
        axes[0].plot(t, union[:, n], color=cols[n], label=f"AUV {n + 1}")
        axes[2].plot(t, np.linalg.norm(tau[:, n], axis=-1), color=cols[n])
    axes[0].axhline(scenario.settle_tolerance, color="k", ls=":", lw=0.8, label="tolerance")
    axes[0].set_yscale("symlog", linthresh=scenario.settle_tolerance)
    axes[0].set_ylim(bottom=0.0)
    axes[0].set_ylabel("union potential $P_T$")
    axes[0].legend(fontsize=7)
    v = record.get("V")
    if v is not None:
        axes[1].plot(t, v, color="k")
        axes[1].set_yscale("symlog", linthresh=1e-3)
        axes[1].set_ylim(bottom=0.0)
        axes[1].set_ylabel("Lyapunov function V")
    else:
        axes[1].text(0.5, 0.5, "no Lyapunov function\nfor this policy", ha="center",
                     va="center", transform=axes[1].transAxes)  # fmt: skip
    axes[2].set_ylabel(r"$|\tau|$ applied (N, N m)")
    th = record.get("theta_hat")
    if th is not None:
        th = np.asarray(th, dtype=float)
        scale = np.maximum(np.linalg.norm(th[0], axis=-1), 1e-12)
        rel = np.linalg.norm(th - th[0], axis=-1) / scale
        for n in range(rel.shape[1]):
            axes[3].plot(t, rel[:, n], color=cols[n])
        axes[3].set_ylabel(r"$|\hat\theta - \hat\theta(0)| / |\hat\theta(0)|$")
    else:
        axes[3].text(0.5, 0.5, "no parameter estimate\nfor this policy", ha="center",
                     va="center", transform=axes[3].transAxes)  # fmt: skip
    for ax in axes:
        ax.set_xlabel("t (s)")
        ax.grid(True, alpha=0.3)
    fig.suptitle(f"{record.get('scenario', scenario.name)} / {record.get('policy', '')}")
    fig.tight_layout()
    return save_figure(fig, path)


def plot_episode(record: Mapping[str, Any], scenario: Scenario, out_dir, prefix: str = "") -> list[Path]:
    """All three figures into ``out_dir`` as ``{prefix}trajectories3d.png``,
    ``{prefix}projections.png`` and ``{prefix}timeseries.png``."""
    out_dir = Path(out_dir)
    return [
        plot_trajectories_3d(record, scenario, out_dir / f"{prefix}trajectories3d.png"),
        plot_projections(record, scenario, out_dir / f"{prefix}projections.png"),
        plot_time_series(record, scenario, out_dir / f"{prefix}timeseries.png"),
    ]
