"""Evaluation of the UVMS scenarios of [B section 7] (``shoal-eval --scenario uvms-...``).

:func:`shoal.baselines.evaluate.run` hands every scenario whose name starts with ``uvms-``
to :func:`run` here, which writes the same ``results.json`` / ``results.csv`` /
``episodes.csv`` layout (same ``schema_version``; ``config["system"] == "uvms"``) with
the UVMS metrics of :data:`UVMS_METRICS`, and :func:`format_table` prints them.

Scenarios (:data:`UVMS_EVAL_SCENARIOS`; ``MATH.md`` section 6, built by
:func:`shoal.envs.uvms_scenarios.make_uvms_scenario`):

* ``uvms-sim1``: simulation 1 with the manipulability sub-task ``H = det(J J^T)`` [B 91]
  (the default of ``make_uvms_scenario("uvms-sim1")``);
* ``uvms-sim1-nosubtask``: simulation 1 without sub-task (``z = 0``);
* ``uvms-sim2`` / ``uvms-sim2-nosubtask``: the moving vehicle sphere of [B 94];
* ``uvms-robust``: current [B 98], two sub-regions each, two sub-tasks [B 99].

Policies (:data:`UVMS_POLICIES`; the analytic controllers of :mod:`shoal.controllers.uvms`;
the prefix ``uvms-`` may be left out, and the default policy ``adaptive`` means
``uvms-adaptive``):

* ``uvms-adaptive``: [B 30]-[B 31] with the paper's block-diagonal regressor [B 89];
* ``uvms-adaptive-coupled``: the same law with the exact coupled regressor;
* ``uvms-robust``: the adaptive-robust law [B 49]-[B 56] as printed (block-diagonal);
* ``uvms-robust-stable``: [B 54] with the stabilising sign (``robust_sign=+1``, see the
  controller's module docstring), otherwise as printed;
* ``uvms-robust-current-ff``: a documented variant, not the paper's robust simulation: the
  controller measures the current and puts it in the regressor (the dynamic compensation
  of [B 96] the paper mentions and sets aside), the exact coupled regressor, and
  ``Phi_lower`` = the nominal vehicle parameters instead of 0 (printed sign of [B 54]).

Overrides (``--set KEY=VALUE``; :data:`UVMS_OVERRIDES`): ``duration``, ``control_dt``,
``k_sub``, ``manipulability`` (sim scenarios), ``divide_by_gain``, ``robust_sign``,
``sigma_r``, ``rho``, ``robust_delta``, ``phi0_scale`` (robust scenario) and
``model_mismatch`` (relative spread of a plant drawn by ``UVMSParams.perturbed`` from the
episode seed; 0, the default, simulates the nominal plant and every seed gives the same run).

Plots (first episode of each pair): ``<scenario>__<policy>__vertical_plane.png`` (vehicle
and end-effector paths, sub-regions and arm poses in the NED x-z plane, as [B Figs. 7, 12])
and ``<scenario>__<policy>__timeseries.png`` (distances to the sub-region centres,
``det(J J^T)``, ``e~0``, joint angles with their limits, forces and torques; [B Figs. 8-10,
13-14]), written atomically (:func:`shoal.baselines.plots.save_figure`).
"""

from __future__ import annotations

import math
import os
import sys
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from shoal.envs.tasks.scenarios import parse_bool
from shoal.envs.uvms_scenarios import UVMSScenario, make_uvms_scenario
from shoal.envs.uvms_sim import simulate_uvms

__all__ = [
    "UVMS_EVAL_SCENARIOS",
    "UVMS_METRICS",
    "UVMS_OVERRIDES",
    "UVMS_POLICIES",
    "build_scenario",
    "format_table",
    "is_uvms",
    "listing",
    "plot_uvms_episode",
    "requested",
    "resolve_policy",
    "run",
    "uvms_episode_metrics",
]

#: Evaluation scenarios: name -> (``make_uvms_scenario`` name, options, description).
UVMS_EVAL_SCENARIOS: dict[str, tuple[str, dict[str, Any], str]] = {
    "uvms-sim1": ("uvms-sim1", {"manipulability": True}, "[B sec. 7] simulation 1, manipulability sub-task [B 91]"),
    "uvms-sim1-nosubtask": ("uvms-sim1", {"manipulability": False}, "[B sec. 7] simulation 1, no sub-task"),
    "uvms-sim2": ("uvms-sim2", {"manipulability": True}, "[B sec. 7] simulation 2 (moving sphere [B 94]), sub-task"),
    "uvms-sim2-nosubtask": ("uvms-sim2", {"manipulability": False}, "[B sec. 7] simulation 2, no sub-task"),
    "uvms-robust": ("uvms-robust", {}, "[B sec. 7] current [B 98], two sub-regions, two sub-tasks [B 99]"),
}

#: Policies: name -> (controller overrides, description).
UVMS_POLICIES: dict[str, tuple[dict[str, Any], str]] = {
    "uvms-adaptive": ({"law": "adaptive", "regressor": "blockdiag"}, "[B 30]-[B 31], block-diagonal regressor [B 89]"),
    "uvms-adaptive-coupled": ({"law": "adaptive", "regressor": "coupled"}, "[B 30]-[B 31], exact coupled regressor"),
    "uvms-robust": ({"law": "robust", "regressor": "blockdiag"}, "[B 49]-[B 56] as printed (block-diagonal)"),
    "uvms-robust-stable": (
        {"law": "robust", "regressor": "blockdiag", "robust_sign": 1.0},
        "[B 49]-[B 56] with the stabilising sign of [B 54] (robust_sign=+1)",
    ),
    "uvms-robust-current-ff": (
        {"law": "robust", "regressor": "coupled", "phi_lower": "nominal", "current": "measured"},
        "[B 49]-[B 56] (printed sign), current measured in the regressor [B 96], exact coupled regressor, "
        "Phi_lower = nominal vehicle parameters",
    ),
}

_SIM_KEYS = ("duration", "control_dt", "k_sub", "manipulability")
_ROBUST_KEYS = ("duration", "control_dt", "k_sub", "divide_by_gain", "robust_sign", "sigma_r", "rho",
                "robust_delta", "phi0_scale")  # fmt: skip
#: Valid ``--set`` keys per base scenario (``model_mismatch`` is valid for all).
UVMS_OVERRIDES: dict[str, tuple[str, ...]] = {
    "uvms-sim1": _SIM_KEYS,
    "uvms-sim2": _SIM_KEYS,
    "uvms-robust": _ROBUST_KEYS,
}
_BOOL_KEYS = ("manipulability", "divide_by_gain")
_CONTROLLER_KEYS = ("robust_sign", "sigma_r", "rho", "robust_delta", "phi0_scale")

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
    "diverged": "1 if the simulation went non-finite",
}

#: Columns of the printed table: (metric, header, format).
TABLE_COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("vehicle_entry_time", "t_in_v[s]", ".2f"),
    ("ee_entry_time", "t_in_ee[s]", ".2f"),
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
    ("diverged", "div", ".0f"),
)


def is_uvms(name: Any) -> bool:
    """Whether a scenario name (or a built :class:`UVMSScenario`) belongs to this module."""
    return isinstance(name, UVMSScenario) or (isinstance(name, str) and name.startswith("uvms-"))


def requested(scenario: Any) -> bool:
    """Whether a ``shoal-eval`` scenario argument (name, comma list or sequence) names a UVMS scenario."""
    values = [scenario] if isinstance(scenario, str) or not isinstance(scenario, Sequence) else list(scenario)
    return any(is_uvms(v) or (isinstance(v, str) and any(is_uvms(p.strip()) for p in v.split(","))) for v in values)


def resolve_policy(name: Any) -> str:
    """Canonical policy name (``adaptive`` -> ``uvms-adaptive``); ``ValueError`` listing the valid ones."""
    if not isinstance(name, str):
        raise ValueError(f"UVMS scenarios take a policy name out of {list(UVMS_POLICIES)}, got {name!r}")
    full = name if name.startswith("uvms-") else f"uvms-{name}"
    if full not in UVMS_POLICIES:
        raise ValueError(f"unknown UVMS policy {name!r}; known UVMS policies: {list(UVMS_POLICIES)}")
    return full


def _parse_value(key: str, value: Any) -> Any:
    if key in _BOOL_KEYS:
        return parse_bool(value, f"--set {key}")
    try:
        v = float(value)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"--set {key}: expected a number, got {value!r}") from exc
    if not math.isfinite(v):
        raise ValueError(f"--set {key}: must be finite, got {value!r}")
    return v


def _split_overrides(base: str, overrides: Mapping[str, Any] | None) -> tuple[dict, dict, float]:
    """``(scenario options, controller overrides, model_mismatch)`` from ``--set`` values."""
    valid = UVMS_OVERRIDES[base]
    opts: dict[str, Any] = {}
    ctrl: dict[str, Any] = {}
    mismatch = 0.0
    for key, value in (overrides or {}).items():
        if key == "model_mismatch":
            mismatch = _parse_value(key, value)
            if not 0.0 <= mismatch < 1.0:
                raise ValueError(f"--set model_mismatch: expected 0 <= value < 1, got {value!r}")
            continue
        if key not in valid:
            raise ValueError(f"unknown override {key!r} for {base}; valid keys: {[*valid, 'model_mismatch']}")
        v = _parse_value(key, value)
        if key in ("duration", "control_dt", "sigma_r") and v <= 0:
            raise ValueError(f"--set {key}: must be positive, got {value!r}")
        if key == "robust_sign" and v not in (-1.0, 1.0):
            raise ValueError(f"--set robust_sign: expected -1 or +1, got {value!r}")
        (ctrl if key in _CONTROLLER_KEYS else opts)[key] = v
    return opts, ctrl, mismatch


def build_scenario(name: str, overrides: Mapping[str, Any] | None = None) -> tuple[UVMSScenario, dict, float]:
    """Build an evaluation scenario: ``(scenario, controller overrides, model_mismatch)``."""
    if name not in UVMS_EVAL_SCENARIOS:
        raise ValueError(f"unknown UVMS scenario {name!r}; known UVMS scenarios: {list(UVMS_EVAL_SCENARIOS)}")
    base, options, description = UVMS_EVAL_SCENARIOS[name]
    opts, ctrl, mismatch = _split_overrides(base, overrides)
    merged = {**options, **opts}
    if "control_dt" in merged:  # keep env_dt a multiple of control_dt
        merged.setdefault("env_dt", 0.05)
    sc = make_uvms_scenario(base, **merged)
    from dataclasses import replace

    return replace(sc, name=name, description=description), ctrl, mismatch


def _scenario_config(sc: UVMSScenario, ctrl: Mapping[str, Any], mismatch: float) -> dict[str, Any]:
    def regions(pot: Any) -> list[dict[str, Any]]:
        return [{"weight": float(w), "region": type(r).__name__, "radius": float(getattr(r, "radius", math.nan))}
                for w, r in pot.terms]  # fmt: skip

    st = sc.subtask
    return {
        "name": sc.name,
        "description": sc.description,
        "duration": sc.duration,
        "control_dt": sc.control_dt,
        "env_dt": sc.env_dt,
        "law": sc.law,
        "regressor": sc.regressor,
        "kp": list(sc.gains.kp),
        "kr": list(sc.gains.kr),
        "lambda": [sc.gains.lambda_v1, sc.gains.lambda_v2, sc.gains.lambda_m1],
        "k_sub": sc.gains.k_sub,
        "subtask": {
            "manipulability_weight": st.manipulability_weight,
            "joint_limit_weight": st.joint_limit_weight,
            "q_min": st.q_min,
            "q_max": st.q_max,
            "c": st.c,
        },
        "vehicle_regions": regions(sc.vehicle_region),
        "ee_regions": regions(sc.ee_region),
        "current": None if sc.current is None else repr(sc.current),
        "p0": list(sc.p0),
        "q0": list(sc.q0),
        "controller_options": {**sc.controller_options, **ctrl},
        "model_mismatch": mismatch,
    }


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
) -> dict[str, float]:
    """The :data:`UVMS_METRICS` of one :func:`~shoal.envs.uvms_sim.simulate_uvms` record.

    Args:
        record: needs ``t``, ``vehicle_distance``, ``vehicle_outside``, ``ee_distance``,
            ``ee_outside``, ``manipulability``, ``e0``, ``q (T, n)``, ``tau (T, 6 + n)`` and
            ``summary`` with ``energy_vehicle``, ``energy_arm`` and ``diverged``.
        q_limits: ``(q_min, q_max)`` (rad, scalars or per joint) for ``joint_limit_margin``.
        hysteresis: metres outside needed to count an exit (avoids counting boundary chatter).
    """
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


def listing() -> list[str]:
    """Lines for ``shoal-eval --list``."""
    lines = ["uvms scenarios (--set keys: " + ", ".join(sorted({*_SIM_KEYS, *_ROBUST_KEYS, "model_mismatch"})) + "):"]
    lines += [f"  {name}: {desc}" for name, (_, _, desc) in UVMS_EVAL_SCENARIOS.items()]
    lines.append("uvms policies (for uvms-* scenarios; the uvms- prefix is optional):")
    lines += [f"  {name}: {desc}" for name, (_, desc) in UVMS_POLICIES.items()]
    return lines


def _names(value: Any) -> list[str]:
    values = [value] if isinstance(value, str) else list(value)
    out: list[str] = []
    for v in values:
        for p in str(v).split(","):
            p = p.strip()
            if p and p not in out:
                out.append(p)
    return out


def run(
    scenario: str | Sequence[str] = "uvms-sim1",
    policy: Any = "uvms-adaptive",
    episodes: int = 1,
    seed: int = 0,
    overrides: dict[str, Any] | None = None,
    out: str | os.PathLike | None = None,
    plots: bool = True,
    progress: bool = True,
) -> dict[str, Any]:
    """Evaluate UVMS policies on UVMS scenarios; the result and files follow
    :func:`shoal.baselines.evaluate.run` (``schema_version``, ``config``, ``rows``,
    ``episodes``, ``files``; ``results.json``, ``results.csv``, ``episodes.csv`` in ``out``)."""
    from . import evaluate as ev

    if not isinstance(episodes, int) or episodes < 1:
        raise ValueError(f"episodes: must be a positive integer, got {episodes!r}")
    scen_names = _names(scenario)
    if not scen_names:
        raise ValueError("no scenario given")
    mixed = [s for s in scen_names if not is_uvms(s)]
    if mixed:
        raise ValueError(f"UVMS scenarios cannot be mixed with multi-AUV scenarios {mixed} in one run")
    policies = [resolve_policy(p) for q in ([policy] if isinstance(policy, str) else list(policy)) for p in _names(q)]
    if not policies:
        raise ValueError(f"no policy given; known UVMS policies: {list(UVMS_POLICIES)}")
    built = [(name, *build_scenario(name, overrides)) for name in scen_names]  # validates before simulating
    out_dir = None if out is None else Path(out)
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
    files: list[str] = []
    rows: list[dict[str, Any]] = []
    per_episode: list[dict[str, Any]] = []
    configs: dict[str, Any] = {}
    total = len(built) * len(policies) * episodes
    done = 0
    for name, sc, ctrl_over, mismatch in built:
        configs[name] = _scenario_config(sc, ctrl_over, mismatch)
        st = sc.subtask
        for pol in policies:
            overrides_c = {**UVMS_POLICIES[pol][0], **ctrl_over}
            if overrides_c.get("current") == "measured":  # the controller is told the scenario's current
                overrides_c["current"] = sc.current
            metrics_list = []
            for e in range(episodes):
                ep_seed = seed + e
                plant = None if mismatch == 0 else sc.params.perturbed(np.random.default_rng(ep_seed), mismatch)
                t0 = time.perf_counter()
                rec = simulate_uvms(sc, controller_overrides=overrides_c, plant=plant)
                wall = time.perf_counter() - t0
                m = uvms_episode_metrics(rec, (st.q_min, st.q_max))
                metrics_list.append(m)
                diverged = bool(rec["summary"]["diverged"])
                per_episode.append({"scenario": name, "policy": pol, "episode": e, "seed": ep_seed,
                                    "diverged": diverged, "wall_s": round(wall, 3), **m})  # fmt: skip
                done += 1
                if progress:
                    print(f"[{done}/{total}] {name} {pol} seed={ep_seed}: d_v_end={m['vehicle_final_distance']:.3f}m "
                          f"d_ee_end={m['ee_final_distance']:.4f}m det_min={m['min_manipulability']:.4f} "
                          f"E_v={m['energy_vehicle']:.4g} ({wall:.1f} s)", file=sys.stderr, flush=True)  # fmt: skip
                if plots and out_dir is not None and e == 0:
                    paths = plot_uvms_episode(rec, sc, out_dir, prefix=f"{name}__{pol}__")
                    files += [str(p) for p in paths]
            rows.append(ev.summary_row(name, pol, episodes, metrics_list, UVMS_METRICS))
    return ev.results_document(
        scen_names, policies, episodes, seed, overrides, out_dir, plots, UVMS_METRICS, configs, rows, per_episode,
        files, system="uvms",
    )  # fmt: skip


def format_table(results: Mapping[str, Any]) -> str:
    """One line per (scenario, policy) with the :data:`TABLE_COLUMNS` (``mean +- ci95`` with several episodes)."""
    from .evaluate import format_rows

    return format_rows(results["rows"], TABLE_COLUMNS, hide_zero_ci=True)
