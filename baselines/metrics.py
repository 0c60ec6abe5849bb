"""Episode metrics of the multi-AUV boundary task (pure numpy) and their summary.

An *episode record* is a mapping of time series sampled at the control instants
``t_k = k dt`` (``k = 0 .. T-1``), as :func:`shoal.baselines.rollout.rollout` returns it:

``t (T,)``
    time (s);
``union (T, N)``
    the raw union potential ``P_T`` of each vehicle (dimensionless);
``position (T, N, 3)``
    vehicle positions (m, NED);
``tau (T, N, 6)``
    the force delivered to the plant over ``[t_k, t_k + dt)`` (N, N m), i.e. after
    saturation where the scenario enables it;
``min_separation (T,)``
    smallest pairwise centre distance (m);
``V (T,)`` or ``None``
    the Lyapunov function [A 27] (only the adaptive controller has one);
``euler (T, N, 3)`` (optional)
    attitude (rad); the reference attitude is level and north-facing (zero);
``dt`` (optional)
    the control period (s); inferred from ``t`` otherwise;
``obstacle_distance (T,)`` (optional)
    smallest vehicle-centre-to-obstacle-surface distance (m);
``filter_active (T, N)``, ``filter_change (T, N)`` (optional)
    whether the safety filter changed each vehicle's force, and by how much (N, N m).

Time integrals use the left rectangle rule ``sum_k f(t_k) dt_k``, which is exact for the
zero-order-hold force the plant receives. All metrics are floats (``nan`` where
undefined), so per-episode dictionaries serialise directly.

Metrics (units in brackets):

* ``success`` [bool]: every vehicle's ``P_T <= settle_tolerance`` from some sample on
  until the end of the episode;
* ``time_to_slot`` [s]: mean over vehicles of the first time after which ``P_T`` stays
  ``<= settle_tolerance``; ``nan`` if some vehicle never settles
  (``time_to_slot_max`` [s]: the slowest vehicle's);
* ``fraction_on_boundary`` [1]: time fraction, averaged over vehicles, with
  ``P_T <= settle_tolerance`` (the potential is zero exactly inside a slot);
* ``final_potential`` [1]: mean over vehicles of ``P_T`` at the last sample;
* ``rms_potential`` [1]: root mean square of ``P_T`` over time and vehicles;
* ``region_error`` [s]: ``sum_i integral psi(P_T,i) dt`` with ``psi(P) = log(1 + P / P0)``,
  ``P0 = 1`` (:data:`PSI_SCALE`); a saturating measure of time spent off the slots;
* ``control_energy`` [N^2 s, with (N m)^2 s for the moments]:
  ``sum_i integral |tau_i|^2 dt``;
* ``peak_force`` [N or N m]: the largest ``|tau|`` component over time and vehicles;
* ``min_separation`` [m]: the smallest pairwise centre distance in the episode;
* ``collision_steps`` [count]: samples with some pair closer than ``safety_distance``;
  ``collided`` [bool]: whether there is any;
* ``obstacle_collision_steps`` [count]: samples with some vehicle closer to an obstacle's
  surface than the hull radius ``safety_distance / 2``; ``min_obstacle_distance`` [m]:
  the smallest vehicle-to-surface distance (both ``nan`` without obstacles);
* ``filter_active_fraction`` [1]: fraction of vehicle-samples where the safety filter
  changed the force; ``filter_change_mean``, ``filter_change_max`` [N]: mean over all
  vehicle-samples and largest ``|tau - tau_demanded|`` (all ``nan`` without a filter);
* ``max_lyapunov_increase`` [J-like units of V]: ``max_k (V_{k+1} - V_k)``; ``<= 0`` up to
  round-off when ``V`` is non-increasing; ``nan`` without ``V``;
* ``max_attitude_error`` [rad]: largest wrapped Euler-angle error ``|phi|, |theta|, |psi|``
  over time and vehicles (``nan`` without ``euler``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.special import stdtrit  # Student-t quantile (what scipy.stats.t.ppf calls), lighter to import

Array = NDArray[np.float64]

#: ``P0`` of ``psi(P) = log(1 + P / P0)`` in :func:`region_error`.
PSI_SCALE = 1.0

#: Metric names in table order, with units (the CLI table and the CSV use this order).
METRICS: dict[str, str] = {
    "success": "bool",
    "time_to_slot": "s",
    "time_to_slot_max": "s",
    "fraction_on_boundary": "1",
    "final_potential": "1",
    "rms_potential": "1",
    "region_error": "s",
    "control_energy": "N^2 s",
    "peak_force": "N",
    "min_separation": "m",
    "collision_steps": "count",
    "collided": "bool",
    "obstacle_collision_steps": "count",
    "min_obstacle_distance": "m",
    "filter_active_fraction": "1",
    "filter_change_mean": "N",
    "filter_change_max": "N",
    "max_lyapunov_increase": "V",
    "max_attitude_error": "rad",
}


def intervals(t: Array, dt: float | None = None) -> Array:
    """Lengths ``dt_k`` of the sample intervals ``[t_k, t_{k+1})`` (s); the last one is
    ``dt`` (or the previous interval when ``dt`` is not given)."""
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size == 0:
        raise ValueError(f"t: expected a non-empty 1-D array, got shape {t.shape}")
    if dt is None:
        dt = float(t[-1] - t[-2]) if t.size > 1 else 1.0
    return np.diff(t, append=t[-1] + dt)


def settle_times(t: Array, union: Array, tolerance: float) -> Array:
    """Per vehicle, the first sample time from which ``P_T <= tolerance`` holds to the end
    (s); ``nan`` when the last sample is above the tolerance."""
    t = np.asarray(t, dtype=float)
    union = np.asarray(union, dtype=float)
    inside = union <= tolerance  # (T, N)
    out = np.full(union.shape[1], np.nan)
    for n in range(union.shape[1]):
        outside = np.flatnonzero(~inside[:, n])
        if outside.size == 0:
            out[n] = t[0]
        elif outside[-1] < len(t) - 1:
            out[n] = t[outside[-1] + 1]
    return out


def region_error(union: Array, dts: Array, scale: float = PSI_SCALE) -> float:
    """``sum_i integral log(1 + P_T,i / P0) dt`` (s)."""
    psi = np.log1p(np.asarray(union, dtype=float) / scale)
    return float(np.sum(psi.sum(axis=1) * dts))


def control_energy(tau: Array, dts: Array) -> float:
    """``sum_i integral |tau_i|^2 dt`` over vehicles (N^2 s, (N m)^2 s for moments)."""
    tau = np.asarray(tau, dtype=float)
    return float(np.sum(np.sum(tau * tau, axis=(1, 2)) * dts))


def max_increase(v: Array | None) -> float:
    """``max_k (V_{k+1} - V_k)``; ``nan`` when ``v`` is ``None`` or has < 2 samples."""
    if v is None:
        return math.nan
    v = np.asarray(v, dtype=float)
    if v.size < 2:
        return math.nan
    return float(np.max(np.diff(v)))


def wrap_angle(a: Array) -> Array:
    """Angles wrapped into ``[-pi, pi)``."""
    return (np.asarray(a, dtype=float) + np.pi) % (2 * np.pi) - np.pi


def episode_metrics(record: Mapping[str, Any], settle_tolerance: float, safety_distance: float) -> dict[str, float]:
    """All metrics of one episode record (see the module docstring for keys and units)."""
    t = np.asarray(record["t"], dtype=float)
    union = np.asarray(record["union"], dtype=float)
    tau = np.asarray(record["tau"], dtype=float)
    sep = np.asarray(record["min_separation"], dtype=float)
    T = t.size
    if union.ndim != 2 or union.shape[0] != T:
        raise ValueError(f"union: expected shape (T={T}, N), got {union.shape}")
    if tau.ndim != 3 or tau.shape[:2] != union.shape or tau.shape[2] != 6:
        raise ValueError(f"tau: expected shape {(*union.shape, 6)}, got {tau.shape}")
    if sep.shape != (T,):
        raise ValueError(f"min_separation: expected shape ({T},), got {sep.shape}")
    dts = intervals(t, record.get("dt"))
    duration = float(np.sum(dts))
    settle = settle_times(t, union, settle_tolerance)
    settled = bool(np.all(np.isfinite(settle)))
    inside = (union <= settle_tolerance).astype(float)
    collisions = int(np.count_nonzero(sep < safety_distance))
    euler = record.get("euler")
    att = math.nan if euler is None else float(np.max(np.abs(wrap_angle(euler))))
    return {
        "success": settled,
        "time_to_slot": float(np.mean(settle)) if settled else math.nan,
        "time_to_slot_max": float(np.max(settle)) if settled else math.nan,
        "fraction_on_boundary": float(np.sum(inside.mean(axis=1) * dts) / duration),
        "final_potential": float(np.mean(union[-1])),
        "rms_potential": float(np.sqrt(np.mean(union * union))),
        "region_error": region_error(union, dts),
        "control_energy": control_energy(tau, dts),
        "peak_force": float(np.max(np.abs(tau))),
        "min_separation": float(np.min(sep)),
        "collision_steps": collisions,
        "collided": collisions > 0,
        **safety_metrics(record, safety_distance / 2),
        "max_lyapunov_increase": max_increase(record.get("V")),
        "max_attitude_error": att,
    }


def safety_metrics(record: Mapping[str, Any], hull_radius: float) -> dict[str, float]:
    """Obstacle and safety-filter metrics of one record (``nan`` where the record has no
    obstacles or no filter; see the module docstring)."""
    nan = math.nan
    out = {k: nan for k in ("obstacle_collision_steps", "min_obstacle_distance")}
    dist = record.get("obstacle_distance")
    if dist is not None:
        dist = np.asarray(dist, dtype=float)
        out = {"obstacle_collision_steps": int(np.count_nonzero(dist < hull_radius)),
               "min_obstacle_distance": float(np.min(dist))}  # fmt: skip
    active, change = record.get("filter_active"), record.get("filter_change")
    if active is None or change is None:
        return {**out, "filter_active_fraction": nan, "filter_change_mean": nan, "filter_change_max": nan}
    change = np.asarray(change, dtype=float)
    return {
        **out,
        "filter_active_fraction": float(np.mean(np.asarray(active, dtype=float))),
        "filter_change_mean": float(np.mean(change)),
        "filter_change_max": float(np.max(change)),
    }


def mean_ci(values: Sequence[float], confidence: float = 0.95) -> dict[str, float]:
    """Mean and two-sided Student-t confidence interval of the finite ``values``.

    Returns ``mean``, ``ci95`` (half width), ``low``, ``high``, ``std`` (sample) and ``n``
    (finite values used). With one value the interval is ``nan``; with none, everything
    but ``n`` is.
    """
    x = np.asarray([float(v) for v in values], dtype=float)
    x = x[np.isfinite(x)]
    n = int(x.size)
    if n == 0:
        nan = math.nan
        return {"mean": nan, "ci95": nan, "low": nan, "high": nan, "std": nan, "n": 0}
    mean = float(np.mean(x))
    if n == 1:
        return {"mean": mean, "ci95": math.nan, "low": math.nan, "high": math.nan,
                "std": math.nan, "n": 1}  # fmt: skip
    std = float(np.std(x, ddof=1))
    half = float(stdtrit(n - 1, 0.5 + confidence / 2) * std / math.sqrt(n))
    return {"mean": mean, "ci95": half, "low": mean - half, "high": mean + half, "std": std, "n": n}


def summarise(per_episode: Sequence[Mapping[str, float]], confidence: float = 0.95) -> dict[str, dict[str, float]]:
    """Per metric, :func:`mean_ci` over episodes (booleans count as 0/1, so the mean of
    ``success`` is the success rate). ``nan`` values (e.g. the time to slot of an episode
    that never settled) are left out of that metric's statistics."""
    if not per_episode:
        raise ValueError("summarise: no episodes")
    names = [k for k in per_episode[0] if isinstance(per_episode[0][k], int | float | bool)]
    return {k: mean_ci([ep[k] for ep in per_episode], confidence) for k in names}
