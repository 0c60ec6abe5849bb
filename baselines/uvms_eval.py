"""UVMS evaluation metrics and plots (``shoal-eval --scenario uvms-...``; the grid is run by
:func:`shoal.baselines.evaluate.run`, the episodes by :mod:`shoal.baselines.uvms_rollout`).

* :data:`UVMS_METRICS` and :func:`uvms_episode_metrics`: the per-episode metrics (units in the
  ``metric_units`` of ``results.json``), including the largest one-step increase of the
  Lyapunov function ``V`` [B 33]-[B 42], [B 58];
* :data:`TABLE_COLUMNS`: the printed table;
* :func:`plot_uvms_episode`: ``<scenario>__<policy>__vertical_plane.png`` (vehicle and
  end-effector paths, sub-regions and arm poses in the NED x-z plane, as [B Figs. 7, 12]) and
  ``<scenario>__<policy>__timeseries.png`` (distances to the sub-region centres,
  ``det(J J^T)``, ``e~0``, joint angles with their limits, forces and torques; [B Figs. 8-10,
  13-14]), written atomically (:func:`shoal.baselines.plots.save_figure`).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from shoal.envs.tasks.uvms_scenarios import UVMSScenario

__all__ = ["TABLE_COLUMNS", "UVMS_METRICS", "plot_uvms_episode", "uvms_episode_metrics"]

#: Episode metrics and their units (the ``metric_units`` of ``results.json``).
UVMS_METRICS: dict[str, str] = {
    "vehicle_entry_time": "s, first time the vehicle is inside its sub-region (intersection); nan if never",
    "ee_entry_time": "s, first time the end-effector is inside its sub-region (intersection); nan if never",
    "vehicle_mean_distance": "m, time mean of |p_v - p_vd| (distance to the sub-region centre)",
    "vehicle_final_distance": "m, |p_v - p_vd| at the end",
    "ee_mean_distance": "m, time mean of the x-z distance of the end-effector to its circle centre (vehicle frame)",
    "ee_final_distance": "m, that distance at the end",
    "vehicle_max_outside": "m, largest region-function value of the vehicle (0 inside the intersection)",
    "vehicle_final_outside": "m, the same at the end",
    "ee_max_outside": "m, largest region-function value of the end-effector",
    "ee_final_outside": "m, the same at the end",
    "vehicle_fraction_inside": "fraction of recorded steps with the vehicle inside its intersection",
    "ee_fraction_inside": "fraction of recorded steps with the end-effector inside its intersection",
    "vehicle_fraction_inside_final": "fraction of the recorded steps of the last final_window (30 s) with the "
    "vehicle inside its intersection (the whole episode if shorter)",
    "ee_fraction_inside_final": "the same for the end-effector",
    "vehicle_exits": "count of inside -> outside transitions of the vehicle (hysteresis 1 mm)",
    "vehicle_reentries": "count of outside -> inside transitions of the vehicle after an exit",
    "ee_exits": "count of inside -> outside transitions of the end-effector (hysteresis 1 mm)",
    "ee_reentries": "count of outside -> inside transitions of the end-effector after an exit",
    "min_manipulability": "det(J J^T) minimum (m^4) [B 91]",
    "final_manipulability": "det(J J^T) at the end (m^4)",
    "energy_vehicle": "N^2 s, int |tau_vehicle|^2 dt (6 generalised forces)",
    "energy_vehicle_dynamic": "N^2 s, int |tau_vehicle - tau_vehicle(end)|^2 dt on the env_dt records: the part of "
    "energy_vehicle that is not the final static hold (e.g. of the arm's weight)",
    "energy_arm": "N^2 m^2 s, int |tau_arm|^2 dt (joint torques)",
    "min_e0": "minimum of the scalar part of the attitude error quaternion (1 = no error)",
    "final_e0": "e~0 at the end",
    "q2_min": "rad, minimum of joint 2",
    "q2_max": "rad, maximum of joint 2",
    "joint_limit_margin": "rad, min over time and joints of the distance to q_min / q_max (negative: violated)",
    "max_abs_tau_vehicle": "N or N m, largest vehicle generalised force",
    "max_abs_tau_arm": "N m, largest joint torque",
    "lyapunov_initial": "J, V [B 33]-[B 42] ([B 58] for the robust law) at t = 0, with the plant's M and Phi",
    "lyapunov_max_increase": "J, largest increase of V between consecutive env_dt records (<= 0: V never grew)",
    "lyapunov_final": "J, V at the end",
    "diverged": "1 if the simulation went non-finite",
}

#: Columns of the printed table: (metric, header, format).
TABLE_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("vehicle_entry_time", "t_in_v[s]", ".2f"),
    ("ee_entry_time", "t_in_ee[s]", ".2f"),
    ("vehicle_fraction_inside", "v_in", ".3f"),
    ("vehicle_fraction_inside_final", "v_in_30s", ".3f"),
    ("vehicle_max_outside", "v_out_max[m]", ".3g"),
    ("ee_fraction_inside", "ee_in", ".3f"),
    ("vehicle_mean_distance", "d_v_mean[m]", ".3f"),
    ("vehicle_final_distance", "d_v_end[m]", ".3f"),
    ("ee_final_distance", "d_ee_end[m]", ".4f"),
    ("vehicle_exits", "v_exit", ".0f"),
    ("vehicle_reentries", "v_reent", ".0f"),
    ("min_manipulability", "det_min", ".4f"),
    ("final_manipulability", "det_end", ".4f"),
    ("energy_vehicle", "E_v", ".5g"),
    ("energy_vehicle_dynamic", "E_v_dyn", ".4g"),
    ("energy_arm", "E_arm", ".5g"),
    ("min_e0", "e0_min", ".5f"),
    ("final_e0", "e0_end", ".5f"),
    ("q2_min", "q2_min", ".3f"),
    ("q2_max", "q2_max", ".3f"),
    ("joint_limit_margin", "jl_margin", ".3f"),
    ("lyapunov_max_increase", "dV_max[J]", ".3g"),
    ("diverged", "div", ".0f"),
)



# ============================================================================ metrics


def _transitions(outside: np.ndarray, hysteresis: float) -> tuple[int, int]:
    """``(exits, re-entries)``: inside is ``outside == 0``; an exit needs ``outside > hysteresis``;
    a re-entry is a return inside after an exit (the first entry of a start outside is not one)."""
    exits = reentries = 0
    inside = bool(outside[0] <= 0.0) if outside.size else True
    for v in outside[1:]:
        if inside and v > hysteresis:
            inside = False
            exits += 1
        elif not inside and v <= 0.0:
            inside = True
            reentries += exits > 0
    return exits, reentries


def uvms_episode_metrics(
    record: Mapping[str, Any],
    q_limits: tuple[Any, Any] = (-2.10, 2.10),
    hysteresis: float = 1e-3,
    final_window: float = 30.0,
) -> dict[str, float]:
    """The :data:`UVMS_METRICS` of one :func:`~shoal.envs.uvms_sim.simulate_uvms` record.

    Args:
        record: needs ``t``, ``vehicle_distance``, ``vehicle_outside``, ``ee_distance``,
            ``ee_outside``, ``manipulability``, ``e0``, ``q (T, n)``, ``tau (T, 6 + n)`` and
            ``summary`` with ``energy_vehicle``, ``energy_arm`` and ``diverged``.
        q_limits: ``(q_min, q_max)`` (rad, scalars or per joint) for ``joint_limit_margin``.
        hysteresis: metres outside needed to count an exit (avoids counting boundary chatter).
        final_window: length (s) of the end of the episode of the ``*_fraction_inside_final`` metrics.
    """
    if not (math.isfinite(final_window) and final_window > 0):
        raise ValueError(f"uvms_episode_metrics.final_window: must be positive and finite, got {final_window!r}")
    t = np.asarray(record["t"], dtype=float)
    if t.size == 0:
        raise ValueError("uvms_episode_metrics: empty record")
    s = record["summary"]
    out: dict[str, float] = {}
    for who in ("vehicle", "ee"):
        outside = np.asarray(record[f"{who}_outside"], dtype=float)
        dist = np.asarray(record[f"{who}_distance"], dtype=float)
        inside = outside <= 0.0
        out[f"{who}_entry_time"] = float(t[np.argmax(inside)]) if inside.any() else math.nan
        out[f"{who}_mean_distance"] = float(np.mean(dist))
        out[f"{who}_final_distance"] = float(dist[-1])
        out[f"{who}_max_outside"] = float(np.max(outside))
        out[f"{who}_final_outside"] = float(outside[-1])
        out[f"{who}_fraction_inside"] = float(np.mean(inside))
        out[f"{who}_fraction_inside_final"] = float(np.mean(inside[t >= t[-1] - final_window]))
        exits, reentries = _transitions(outside, hysteresis)
        out[f"{who}_exits"] = float(exits)
        out[f"{who}_reentries"] = float(reentries)
    man = np.asarray(record["manipulability"], dtype=float)
    out["min_manipulability"] = float(np.min(man))
    out["final_manipulability"] = float(man[-1])
    out["energy_vehicle"] = float(s["energy_vehicle"])
    tau = np.asarray(record["tau"], dtype=float)
    dt_rec = float(t[1] - t[0]) if t.size > 1 else 0.0
    out["energy_vehicle_dynamic"] = float(np.sum((tau[:-1, :6] - tau[-1, :6]) ** 2) * dt_rec)
    out["energy_arm"] = float(s["energy_arm"])
    e0 = np.asarray(record["e0"], dtype=float)
    out["min_e0"] = float(np.min(e0))
    out["final_e0"] = float(e0[-1])
    q = np.asarray(record["q"], dtype=float)
    q2 = q[:, 1] if q.shape[1] > 1 else q[:, 0]
    out["q2_min"] = float(np.min(q2))
    out["q2_max"] = float(np.max(q2))
    q_min, q_max = (np.broadcast_to(np.asarray(x, dtype=float), q.shape[1:]) for x in q_limits)
    out["joint_limit_margin"] = float(np.min(np.minimum(q_max - q, q - q_min)))
    out["max_abs_tau_vehicle"] = float(np.max(np.abs(tau[:, :6])))
    out["max_abs_tau_arm"] = float(np.max(np.abs(tau[:, 6:])))
    lyap = np.asarray(record.get("lyapunov", ()), dtype=float)
    out["lyapunov_initial"] = float(lyap[0]) if lyap.size else math.nan
    out["lyapunov_max_increase"] = float(np.max(np.diff(lyap))) if lyap.size > 1 else math.nan
    out["lyapunov_final"] = float(lyap[-1]) if lyap.size else math.nan
    out["diverged"] = float(bool(s["diverged"]))
    return out


# ============================================================================ plots


def plot_uvms_episode(
    record: Mapping[str, Any], sc: UVMSScenario, out_dir: str | os.PathLike, prefix: str
) -> list[Path]:
    """Write ``prefix + {vertical_plane,timeseries}.png`` into ``out_dir`` (atomically)."""
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle

    from shoal.envs.physics import uvms as U
    from shoal.envs.physics.rotations import quat_to_rot

    from .plots import save_figure

    out_dir = Path(out_dir)
    t = np.asarray(record["t"])
    pv = np.asarray(record["vehicle_position"])
    rot = quat_to_rot(np.asarray(record["quaternion"]))  # (T, 3, 3) vehicle -> NED
    q = np.asarray(record["q"])
    kin = U.arm_kinematics(sc.params, q)
    joints = pv[:, None, :] + np.einsum("tij,tkj->tki", rot, kin.joints)  # (T, n + 1, 3) NED
    ee_c = pv + np.einsum("tij,tj->ti", rot, np.asarray(record["ee_centre"]))
    vc = np.asarray(record["vehicle_centre"])

    fig = Figure(figsize=(7.5, 6.5))
    ax = fig.add_subplot(1, 1, 1)
    snaps = np.unique(np.linspace(0, len(t) - 1, 7).round().astype(int))
    for i in snaps:
        c = "k" if i == snaps[0] else "0.7"
        ax.plot(joints[i, :, 0], joints[i, :, 2], "-o", color=c, lw=2 if i == snaps[0] else 1, ms=3)
        a, b = 0.5, 0.25  # ellipsoid_vehicle semi-axes (x, z)
        ang = np.linspace(0, 2 * np.pi, 60)
        hull = rot[i] @ np.stack((a * np.cos(ang), np.zeros_like(ang), b * np.sin(ang)))
        ax.plot(pv[i, 0] + hull[0], pv[i, 2] + hull[2], color=c, lw=0.8)
    ax.plot(pv[:, 0], pv[:, 2], "b-", lw=1.5, label="vehicle")
    ax.plot(vc[:, 0], vc[:, 2], "b--", lw=0.8, label="vehicle sub-region centre")
    ax.plot(joints[:, -1, 0], joints[:, -1, 2], "r-", lw=1.5, label="end-effector")
    ax.plot(ee_c[:, 0], ee_c[:, 2], "r--", lw=0.8, label="end-effector sub-region centre")
    for (_, reg), colour in ((sc.vehicle_region.terms[0], "b"), (sc.ee_region.terms[0], "r")):
        radius = float(getattr(reg, "radius", 0.0))
        centres = (vc if colour == "b" else ee_c)[[0, -1]]
        for j, cen in enumerate(centres):
            ax.add_patch(Circle((cen[0], cen[2]), radius, fill=False, ec=colour, ls=":" if j == 0 else "-", lw=0.8))
    ax.set_xlabel("x (m, north)")
    ax.set_ylabel("z (m, down)")
    ax.invert_yaxis()
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize=7, loc="best")
    ax.set_title(f"{sc.name}: vertical plane (arm poses grey, start black)", fontsize=9)
    paths = [save_figure(fig, out_dir / f"{prefix}vertical_plane.png")]

    fig = Figure(figsize=(11, 9))
    axs = fig.subplots(3, 2).ravel()
    axs[0].plot(t, record["vehicle_distance"], label="vehicle |p_v - p_vd|")
    axs[0].plot(t, record["ee_distance"], label="end-effector (x-z)")
    for (_, reg), ls in zip(sc.vehicle_region.terms, ("--", ":"), strict=False):
        axs[0].axhline(float(getattr(reg, "radius", 0.0)), color="C0", ls=ls, lw=0.7)
    for (_, reg), ls in zip(sc.ee_region.terms, ("--", ":"), strict=False):
        axs[0].axhline(float(getattr(reg, "radius", 0.0)), color="C1", ls=ls, lw=0.7)
    axs[0].set_ylabel("distance to centre (m)")
    axs[0].legend(fontsize=7)
    axs[1].plot(t, record["manipulability"])
    axs[1].set_ylabel("det(J J^T) (m^4)")
    axs[2].plot(t, record["e0"], label="e~0")
    axs[2].plot(t, record["e1_norm"], label="|e~1|")
    axs[2].set_ylabel("attitude error quaternion")
    axs[2].legend(fontsize=7)
    for j in range(q.shape[1]):
        axs[3].plot(t, q[:, j], label=f"q{j + 1}")
    st = sc.subtask
    for lim in (st.q_min, st.q_max):
        axs[3].axhline(float(np.min(lim)) if lim is st.q_min else float(np.max(lim)), color="k", ls=":", lw=0.7)
    axs[3].set_ylabel("joint angles (rad)")
    axs[3].legend(fontsize=7)
    tau = np.asarray(record["tau"])
    for j, name in enumerate(("X", "Y", "Z", "K", "M", "N")):
        axs[4].plot(t, tau[:, j], lw=0.8, label=name)
    axs[4].set_ylabel("vehicle forces (N) / moments (N m)")
    axs[4].legend(fontsize=6, ncol=3)
    for j in range(6, tau.shape[1]):
        axs[5].plot(t, tau[:, j], lw=0.8, label=f"tau{j - 5}")
    axs[5].set_ylabel("joint torques (N m)")
    axs[5].legend(fontsize=7)
    for a in axs:
        a.set_xlabel("t (s)")
        a.grid(alpha=0.3)
    fig.suptitle(f"{sc.name}", fontsize=10)
    fig.tight_layout()
    paths.append(save_figure(fig, out_dir / f"{prefix}timeseries.png"))
    return paths


# ============================================================================ run
