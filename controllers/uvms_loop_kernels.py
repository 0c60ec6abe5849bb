"""Compiled batch entry points of the UVMS law, and the closed loop (law + plant) over control periods.

* :func:`reference_velocity_batch`, :func:`control_batch`: the law of :mod:`.uvms_kernels` for every
  environment of a batch (what :class:`~shoal.controllers.uvms.UVMSSubRegionController` calls);
* :func:`closed_loop`: ``substeps`` control periods of every live environment, each
  ``tau = sat(law(x + offset, t) + tau_extra)`` followed by one step of the plant
  (:func:`shoal.envs.physics.uvms_batch_kernels.plant_step_env`: RK4, or semi-implicit Euler): the inner loop of
  :meth:`shoal.envs.uvms_world.UVMSWorld.step`, compiled so that a control period costs
  microseconds instead of a round of numpy calls.

Environments are independent, so environment ``b`` of a batch runs exactly the arithmetic of a lone
environment (bit for bit). Cache note: see :mod:`.uvms_kernels`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from shoal.envs.physics.uvms_batch_kernels import plant_step_env, workspace
from shoal.envs.physics.uvms_kernels import JIT_OPTIONS

from .uvms_kernels import env_control, env_reference_velocity, law_workspace, reference_outputs

__all__ = ["closed_loop", "control_batch", "reference_velocity_batch"]


@njit(**JIT_OPTIONS)
def _outputs_of(outs, b):
    return (outs[0][b], outs[1][b], outs[2][b], outs[3][b], outs[4][b], outs[5][b], outs[6][b], outs[7][b],
            outs[8][b], outs[9][b], outs[10][b], outs[11][b], outs[12][b])  # fmt: skip


@njit(**JIT_OPTIONS)
def _record(first, outs, b):
    """The diagnostics of period 0: ``e_pv, e~1, e_pm, (e~0, P_v, P_m, det), z, r, e_sub``."""
    first[0][b, :] = outs[0]
    first[1][b, :] = outs[1]
    first[2][b, :] = outs[2]
    first[3][b, :] = outs[3]
    first[4][b, :] = outs[7]
    first[5][b, :] = outs[10]
    first[6][b, :] = outs[12]


@njit(**JIT_OPTIONS)
def reference_velocity_batch(xs, refs, spec, outs):
    """:func:`.uvms_kernels.env_reference_velocity` for ``xs (B, S)``, ``refs (B, 28)`` into ``outs``
    (the arrays of :func:`.uvms_kernels.reference_outputs` with a leading batch axis)."""
    ws = law_workspace(spec)
    for b in range(xs.shape[0]):
        env_reference_velocity(xs[b], refs[b], spec, ws, _outputs_of(outs, b))


@njit(**JIT_OPTIONS)
def control_batch(xs, refs, ts, dts, phi_hat, vcs, vcds, spec, outs, taus, tau_fb, tau_rob):
    """:func:`.uvms_kernels.env_control` for every environment: ``ts, dts (B,)`` (s), ``phi_hat (B, K)``
    updated in place, ``vcs, vcds (B, 3)`` the measured current, outputs ``outs`` (reference velocity),
    ``taus``, ``tau_fb``, ``tau_rob (B, 6 + n)``."""
    ws = law_workspace(spec)
    pws = workspace(spec.n)
    for b in range(xs.shape[0]):
        env_control(xs[b], refs[b], ts[b], dts[b], phi_hat[b], vcs[b], vcds[b], spec, ws, pws,
                    _outputs_of(outs, b), taus[b], tau_fb[b], tau_rob[b])  # fmt: skip


@njit(**JIT_OPTIONS)
def _run_env(b, xs, steps, diverged, t_last, phi_hat, has_law, spec, refs, ctrl_vc, ctrl_vcd, extra, sensing,
             plant, plant_vc, plant_vcd, with_current, dt, substeps, energy, last_tau, impulse, first_x, first_tau,
             first_out, first_fb, first_rob, newly):  # fmt: skip
    """The periods of environment ``b`` (see :func:`closed_loop`), with work arrays of its own."""
    size = xs.shape[1]
    n, lay, geom, terms, mass_b, method = plant
    nd = n + 6
    ws = law_workspace(spec)
    pws = workspace(n)
    outs = reference_outputs(spec.n)
    tau = np.empty(nd)
    fb = np.zeros(nd)
    rob = np.zeros(nd)
    work = np.empty((5, size))
    new = np.empty(size)
    seen = np.empty(size)
    x = xs[b]
    offset, has_offset, limit, has_limit = sensing
    e0 = lay[1]
    for j in range(substeps):
        t = steps[b] * dt
        if has_law:
            da = 0.0 if math.isnan(t_last[b]) else max(t - t_last[b], 0.0)
            t_last[b] = t
            measured = x
            if has_offset:  # the measurement error held over the step; the quaternion renormalised
                for i in range(size):
                    seen[i] = x[i] + offset[b, i]
                norm = math.sqrt(seen[e0] ** 2 + seen[e0 + 1] ** 2 + seen[e0 + 2] ** 2 + seen[e0 + 3] ** 2)
                for i in range(e0, e0 + 4):
                    seen[i] = seen[i] / norm
                measured = seen
            env_control(measured, refs[b, j], t, da, phi_hat[b], ctrl_vc[b, j], ctrl_vcd[b, j], spec, ws, pws,
                        outs, tau, fb, rob)  # fmt: skip
        else:
            for i in range(nd):
                tau[i] = 0.0
        for i in range(nd):
            tau[i] += extra[b, i]
        if has_limit:  # the thrusters saturate the applied force, whatever asked for it
            for i in range(nd):
                tau[i] = min(max(tau[i], -limit[b, i]), limit[b, i])
        if j == 0:
            first_x[b, :] = x
            first_tau[b, :] = tau
            first_fb[b, :] = fb
            first_rob[b, :] = rob
            _record(first_out, outs, b)
        ev = 0.0
        ea = 0.0
        for i in range(6):
            ev += tau[i] * tau[i]
        for i in range(6, nd):
            ea += tau[i] * tau[i]
        energy[b, 0] += ev * dt
        energy[b, 1] += ea * dt
        for i in range(nd):
            impulse[b, i] += tau[i] * dt
        last_tau[b, :] = tau
        plant_step_env(method, x, n, lay, geom, tau, dt, plant_vc[b, j], plant_vcd[b, j], with_current, terms,
                       mass_b, pws, work, new)  # fmt: skip
        for i in range(size):
            if not math.isfinite(new[i]):
                diverged[b] = True
                newly[b] = True
                return
        for i in range(size):
            x[i] = new[i]
        steps[b] += 1


@njit(**JIT_OPTIONS)
def closed_loop(xs, steps, diverged, t_last, phi_hat, has_law, spec, refs, ctrl_vc, ctrl_vcd, extra, sensing,
                plant, plant_vc, plant_vcd, with_current, dt, substeps, energy, last_tau, impulse, first_x, first_tau,
                first_out, first_fb, first_rob, newly):  # fmt: skip
    """``substeps`` control periods of every environment of ``xs (B, S)`` (updated in place; the GIL is
    released, so disjoint slices of a batch can run on threads of their own).

    Per environment ``b`` and period ``j`` (time ``t = steps[b] dt``): ``tau = law(x, refs[b, j], t)``
    (when ``has_law``; adaptive time step ``t - t_last[b]``, 0 after a reset, where ``t_last`` is NaN)
    plus ``extra[b]``, saturated per axis at ``limit[b]``; ``sensing = (offset (B, S), has_offset,
    limit (B, 6 + n), has_limit)``: the law sees ``x + offset[b]`` (quaternion renormalised) when
    ``has_offset``, and the sum is clipped to ``[-limit[b], limit[b]]`` when ``has_limit``; the
    energies ``energy[b] += dt [|tau_v|^2, |tau_m|^2]`` and the impulse ``impulse[b] += dt tau`` (N s, N m s)
    of the applied force, then one step of
    ``plant = (n, lay, geom, terms, mass_b, method)`` (``method`` 0 RK4, 1 semi-implicit Euler) with the
    current ``plant_vc[b, j], plant_vcd[b, j] (3, 3)`` at the RK4 stage times (every input batch-first,
    so a slice ``[lo:hi]`` of each is a sub-batch). The state, the law's inputs and outputs at period 0
    go to ``first_*``. An environment whose state turns non-finite keeps its last finite state, is
    flagged in ``diverged`` and ``newly`` and is not advanced again; ``steps`` counts each environment's periods."""
    for b in range(xs.shape[0]):
        if not diverged[b]:
            _run_env(b, xs, steps, diverged, t_last, phi_hat, has_law, spec, refs, ctrl_vc, ctrl_vcd, extra,
                     sensing, plant, plant_vc, plant_vcd, with_current, dt, substeps, energy, last_tau, impulse,
                     first_x, first_tau, first_out, first_fb, first_rob, newly)  # fmt: skip
