"""Closed-loop simulation of the UVMS scenarios (:mod:`shoal.envs.tasks.uvms_scenarios`).

:func:`simulate_uvms` runs the plant (:mod:`shoal.envs.physics.uvms`; RK4 unless the scenario's
``integrator`` says otherwise) and the
sub-region controller (:mod:`shoal.controllers.uvms`) at the scenario's ``control_dt``
(2 kHz by default, see the scenarios module; the controller is re-evaluated at every physics
step, its output held over the RK4 stages) and records every ``env_dt`` (0.05 s) what the
claims of [B section 7] need.
"""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from .physics import uvms as U
from .physics.uvms_state import UVMSState
from .tasks.scenarios import uvms_scenario
from .tasks.uvms_scenarios import UVMSScenario
from .uvms_world import UVMSWorld

__all__ = ["simulate_uvms", "simulate_uvms_batch"]


def simulate_uvms(scenario_name: str | UVMSScenario, duration: float | None = None, **options: Any) -> dict:
    """Simulate a UVMS scenario and return time series (recorded every ``env_dt``).

    Args:
        scenario_name: a registered UVMS scenario name (``list_scenarios("uvms")``) or a built
            :class:`UVMSScenario`.
        duration: simulated time (s); default the scenario's (60 s).
        **options: overrides of the scenario (``get_scenario(name, **options)``: the registry's keys
            such as ``manipulability=False``; for a built scenario its fields), except
            ``controller_overrides`` (dict for ``UVMSSubRegionController.from_scenario``),
            ``plant`` (a :class:`UVMSParams` to simulate instead of the nominal model),
            ``nominal`` (the controller's nominal :class:`UVMSParams`, ``UVMSWorld.reset(nominal=[...])``)
            ``tau_extra`` (a callable ``tau_extra(world) -> (1, 6 + n) | None`` called before every
            environment step: the force added to the controller's over that step, e.g. a residual policy's),
            ``force_limit`` (the thrusters' per-axis limits ``(6 + n,)`` on the applied force,
            ``UVMSWorld.set_force_limits``) and ``measurement`` (a callable ``measurement(world) ->
            (1, 13 + 2 n) | None`` called before every step: the error of what the controller measures
            over that step, ``UVMSWorld.step(measurement_offset=)``).

    Returns:
        dict of arrays over the recording times ``t (T,)``: ``vehicle_position (T, 3)`` (NED),
        ``quaternion (T, 4)`` (vehicle attitude, scalar first),
        ``vehicle_centre (T, 3)``, ``vehicle_distance`` (|p_v - p_vd|, m),
        ``vehicle_outside`` (max region function, ~m outside; 0 inside every sub-region),
        ``vehicle_error`` (|e_pv|), ``ee_position (T, 3)`` (vehicle frame), ``ee_centre``,
        ``ee_distance`` (x-z distance to the circle centre, m), ``ee_outside``, ``ee_error``,
        ``e0`` (quaternion error scalar part), ``e1_norm``, ``q (T, n)``,
        ``manipulability`` (det(J J^T)), ``tau (T, 6 + n)``, ``energy_vehicle`` and
        ``energy_arm`` (cumulative ``int |tau|^2 dt`` over the vehicle's 6 and the arm's ``n``
        generalised forces, every control step), ``lyapunov`` (``V`` [B 33]-[B 42], [B 58] of
        :meth:`UVMSSubRegionController.lyapunov`, J, with the simulated plant's ``M`` and ``Phi``),
        and ``summary`` (dict of scalars).
    """
    nominal = options.pop("nominal", None)
    return simulate_uvms_batch(scenario_name, 1, duration, nominal=None if nominal is None else [nominal], **options)[0]


def simulate_uvms_batch(
    scenario_name: str | UVMSScenario, n_envs: int, duration: float | None = None, **options: Any
) -> list[dict]:
    """``n_envs`` episodes of a UVMS scenario stepped as one :class:`UVMSWorld`: one record of
    :func:`simulate_uvms` per environment, record ``b`` bit for bit that of a lone world given the
    same inputs (environment ``b`` of a batch runs alone; tested). The options are
    :func:`simulate_uvms`'s, batched: ``nominal`` a list of ``n_envs`` models (or ``None``), ``force_limit``
    ``(6 + n,)`` or ``(n_envs, 6 + n)``, ``tau_extra(world)`` and ``measurement(world)`` return
    ``(n_envs, ...)`` rows; ``plant`` is shared. An environment that diverges (non-finite state) is
    recorded up to and including the step that diverged it (``summary["diverged"]``), held there by the
    world while the others go on; the run stops early only when every environment has diverged.

    ``world=`` and ``advance=`` instead record a world built and reset elsewhere (e.g. the env core of a
    trained policy, :class:`~shoal.baselines.uvms_policy.UVMSTrainedPolicy`): ``advance(world)`` steps it
    by one environment step and returns the newly diverged mask ``(B,)``; the options that build a
    world (scenario overrides, ``plant``, ``nominal``, ``force_limit``, ``controller_overrides``) and the
    step hooks (``tau_extra``, ``measurement``) are then refused, and ``scenario_name`` must name the
    world's scenario."""
    given, advance = options.pop("world", None), options.pop("advance", None)
    controller_overrides = options.pop("controller_overrides", None)
    plant = options.pop("plant", None)
    nominal = options.pop("nominal", None)
    tau_extra = options.pop("tau_extra", None)
    force_limit = options.pop("force_limit", None)
    measurement = options.pop("measurement", None)
    if given is not None:
        world = _given_world(given, advance, scenario_name, n_envs, options, plant=plant, nominal=nominal,
                             force_limit=force_limit, controller_overrides=controller_overrides or None,
                             tau_extra=tau_extra, measurement=measurement)  # fmt: skip
        sc = world.scenario
    else:
        if advance is not None:
            raise ValueError("simulate_uvms: advance= needs the world= it steps")
        sc = uvms_scenario(scenario_name, **options)
        if sc.model_mismatch and plant is None:
            raise ValueError(f"simulate_uvms: scenario {sc.name!r} has model_mismatch={sc.model_mismatch}: pass the "
                             "perturbed plant= to simulate (shoal-eval draws it from each episode's seed)")
        if nominal is not None and len(nominal) != n_envs:
            raise ValueError(f"simulate_uvms: nominal: expected {n_envs} models, got {len(nominal)}")
        world = UVMSWorld(sc, n_envs, plant=plant, controller_overrides=controller_overrides or {})
        world.reset(nominal=nominal)
        if force_limit is not None:
            world.set_force_limits(force_limit)

        def advance(w: UVMSWorld) -> np.ndarray:
            extra = None if tau_extra is None else tau_extra(w)
            return w.step(extra, measurement_offset=None if measurement is None else measurement(w))

    duration = sc.duration if duration is None else float(duration)
    n_env = round(duration / sc.env_dt)
    params = world.plant
    wall = time.perf_counter()
    # per step, batched: time, state, force, the law's diagnostics, the estimate (for V) and the energies at
    # the step's start; the derived series are computed per environment at the end (one batched call each)
    ts: list[np.ndarray] = []
    xs: list[np.ndarray] = []
    taus: list[np.ndarray] = []
    diags: list[dict[str, np.ndarray]] = []
    phis: list[np.ndarray] = []
    energies: list[np.ndarray] = []
    energy = np.zeros((n_envs, 2))
    alive = np.ones(n_envs, dtype=bool)
    length = np.zeros(n_envs, dtype=int)  # samples recorded per environment
    for _ in range(n_env):
        phi = world.controller.phi_hat.copy()
        newly = advance(world)
        t0, x0, tau0, d0 = world.step_start
        ts.append(np.array(t0, dtype=float))
        xs.append(x0)
        taus.append(tau0)
        diags.append(d0)
        phis.append(phi)
        energies.append(energy.copy())
        energy[alive] = np.stack((world.energy_vehicle, world.energy_arm), axis=-1)[alive]
        length[alive] += 1
        alive &= ~newly
        if not alive.any():
            break
    if alive.any():  # final sample, without advancing the controller's internal state
        phi = world.controller.phi_hat.copy()
        tau = world.control(advance=False)
        ts.append(np.array(world.t, dtype=float))
        xs.append(world.state.copy())
        taus.append(tau)
        diags.append(dict(world.controller.diagnostics))
        phis.append(phi)
        energies.append(energy.copy())
        length[alive] += 1
    wall_s = time.perf_counter() - wall
    records = []
    for b in range(n_envs):
        k = int(length[b])
        out = _series(sc, world, np.array([t[b] for t in ts[:k]]), np.array([x[b] for x in xs[:k]]),
                      np.array([u[b] for u in taus[:k]]), [{key: v[b] for key, v in d.items()} for d in diags[:k]],
                      np.array([p[b] for p in phis[:k]]), np.array([e[b] for e in energies[:k]]))  # fmt: skip
        out["summary"] = _summary(sc, params, out, not alive[b], float(energy[b, 0]), float(energy[b, 1]), wall_s)
        records.append(out)
    return records


def _given_world(world: Any, advance: Any, scenario_name: Any, n_envs: int, overrides: dict[str, Any],
                 **building: Any) -> UVMSWorld:  # fmt: skip
    """``world`` checked for :func:`simulate_uvms_batch` (see its docstring)."""
    if not isinstance(world, UVMSWorld) or not callable(advance):
        raise ValueError("simulate_uvms: world= needs a UVMSWorld and a callable advance=")
    refused = sorted([*overrides, *(k for k, v in building.items() if v is not None)])
    if refused:
        raise ValueError(f"simulate_uvms: {refused} cannot apply to a given world= (it comes built and reset)")
    name = scenario_name.name if isinstance(scenario_name, UVMSScenario) else scenario_name
    if name != world.scenario.name or n_envs != world.n_envs or np.any(world.steps != 0):
        raise ValueError(f"simulate_uvms: world= must be a freshly reset world of {n_envs} environment(s) of "
                         f"{name!r}, got {world.n_envs} of {world.scenario.name!r} at steps {world.steps.tolist()}")
    return world


def _summary(sc: UVMSScenario, params: Any, out: dict[str, Any], diverged: bool, ev: float, ea: float,
             wall_s: float) -> dict[str, Any]:  # fmt: skip
    """The scalars of a record (``summary``)."""
    q2 = out["q"][:, 1] if params.n_links > 1 else out["q"][:, 0]
    return {
        "scenario": sc.name,
        "duration": float(out["t"][-1]),
        "diverged": diverged,
        "wall_s": wall_s,
        "min_manipulability": float(np.min(out["manipulability"])),
        "final_manipulability": float(out["manipulability"][-1]),
        "energy_vehicle": ev,
        "energy_arm": ea,
        "final_vehicle_distance": float(out["vehicle_distance"][-1]),
        "final_vehicle_outside": float(out["vehicle_outside"][-1]),
        "max_vehicle_outside": float(np.max(out["vehicle_outside"])),
        "final_ee_distance": float(out["ee_distance"][-1]),
        "final_ee_outside": float(out["ee_outside"][-1]),
        "max_ee_outside": float(np.max(out["ee_outside"])),
        "final_e0": float(out["e0"][-1]),
        "min_e0": float(np.min(out["e0"])),
        "q2_min": float(np.min(q2)),
        "q2_max": float(np.max(q2)),
        "max_abs_tau_vehicle": float(np.max(np.abs(out["tau"][:, :6]))),
        "max_abs_tau_arm": float(np.max(np.abs(out["tau"][:, 6:]))),
    }


def _series(sc: UVMSScenario, world: UVMSWorld, t: np.ndarray, x: np.ndarray, tau: np.ndarray,
            diags: list[dict[str, np.ndarray]], phi: np.ndarray, energy: np.ndarray) -> dict[str, Any]:
    """The recorded series of :func:`simulate_uvms` from the raw samples ``(T, ...)``: every quantity for
    all samples in one batched call (the reference at the sample times, the region excursions, the
    end-effector, ``V`` [B 33]-[B 42], [B 58] with the true plant at each sample's estimate)."""
    params = world.plant
    ref = sc.reference(t)
    s = UVMSState.of(params, x)
    pv, pm = s.position, U.end_effector_position(params, s.q)
    p_v, p_m = np.broadcast_to(ref.p_v, pv.shape), np.broadcast_to(ref.p_m, pm.shape)
    d = {k: np.array([di[k] for di in diags]) for k in ("e_pv", "e_pm", "e0", "e1", "manipulability")}
    lyap = world.controller.lyapunov(params, x, ref, phi_hat=phi)["V"]
    return {
        "t": t, "vehicle_position": pv.copy(), "quaternion": s.quaternion.copy(), "vehicle_centre": p_v.copy(),
        "vehicle_distance": np.linalg.norm(pv - p_v, axis=-1), "vehicle_outside": sc.vehicle_region.outside(pv - p_v),
        "vehicle_error": np.linalg.norm(d["e_pv"], axis=-1), "ee_position": pm, "ee_centre": p_m.copy(),
        "ee_distance": np.linalg.norm((pm - p_m)[:, [0, 2]], axis=-1), "ee_outside": sc.ee_region.outside(pm - p_m),
        "ee_error": np.linalg.norm(d["e_pm"], axis=-1), "e0": d["e0"], "e1_norm": np.linalg.norm(d["e1"], axis=-1),
        "q": s.q.copy(), "manipulability": d["manipulability"], "tau": tau,
        "energy_vehicle": energy[:, 0], "energy_arm": energy[:, 1], "lyapunov": np.asarray(lyap, dtype=float),
    }  # fmt: skip
