"""``UVMSWorld``: ``B`` UVMS environments of one scenario, stepped together (the only UVMS loop).

The counterpart of :class:`~shoal.envs.world.MultiAUVWorld`: every simulation of a UVMS
(:func:`~shoal.envs.uvms_sim.simulate_uvms`, the Gymnasium env, the SB3 ``VecEnv`` and
``shoal-eval``) calls :meth:`UVMSWorld.step`. One environment step lasts the scenario's
``env_dt`` and runs ``substeps = env_dt / control_dt`` control periods; in each the
controller (if any) is evaluated at the current state as measured (the true state plus the
step's ``measurement_offset``, zero by default) and time, the extra generalised force
``tau_extra`` (the agent's residual, or the whole force without a controller) is added, the sum is
saturated per axis at each environment's thruster limits (:meth:`UVMSWorld.set_force_limits`,
none by default: the thrusters act on the total, whatever asked for it), and
the plant advances ``control_dt`` by the scenario's ``integrator`` (``"rk4"``, the default: the kernel of
:func:`~shoal.envs.physics.uvms_plant.rk4_step`, the scenario's current sampled at the RK4 stages; or
``"semi-implicit-euler"``, one model evaluation per period, an option for training); the periods of a
step run in one compiled loop (:func:`shoal.controllers.uvms_loop_kernels.closed_loop`).

Time is kept per environment as an integer count of control periods since its reset
(``t_b = k_b * control_dt``), so every caller sees the same times and an environment restarted
by :meth:`reset_envs` starts its scenario (moving sub-regions, current) from ``t = 0``.
Batched state ``(B, 13 + 2 n)`` (:class:`UVMSState` layout);
environment ``b`` of a batch follows exactly the trajectory of a world of one environment
given the same initial state and forces (tested bit for bit). An environment whose state
becomes non-finite is *diverged*: its state is held at the last finite one, its controller
input too, and it is not advanced again until :meth:`reset`.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from functools import cache
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from shoal.controllers.uvms import UVMSSubRegionController
from shoal.controllers.uvms_kernels import REF_SIZE
from shoal.controllers.uvms_loop_kernels import closed_loop
from shoal.controllers.uvms_spec import pack_reference

from .physics.kernel_arrays import kernel_array
from .physics.uvms_dynamics import body_mass, flat_current, geometry, layout, true_terms
from .physics.uvms_params import UVMSParams
from .physics.uvms_state import UVMSState
from .physics.validation import integer_at_least, real_array
from .tasks.scenarios import uvms_scenario
from .tasks.uvms_scenarios import PLANT_INTEGRATORS, UVMSScenario

Array = NDArray[np.float64]

__all__ = ["UVMSWorld"]


@cache
def _pool(threads: int) -> ThreadPoolExecutor:
    """One pool per thread count for the process (the compiled loop releases the GIL)."""
    return ThreadPoolExecutor(max_workers=threads, thread_name_prefix="shoal-uvms")


class UVMSWorld:
    """``B`` UVMS environments of one scenario (one plant model, one batched controller).

    Args:
        scenario: a :class:`UVMSScenario` or a registered UVMS scenario name (``get_scenario``).
        n_envs: batch size ``B >= 1``.
        controller: ``"scenario"`` (default: :meth:`UVMSSubRegionController.from_scenario`
            with ``controller_overrides``), a built controller, or ``None`` (no controller:
            the applied force is ``tau_extra`` alone).
        plant: the :class:`UVMSParams` simulated (default the scenario's nominal model).
        controller_overrides: constructor overrides for the scenario's controller.
        threads: threads that step disjoint slices of the batch (default the machine's cores; results
            do not depend on it: each environment runs alone).
    """

    def __init__(
        self,
        scenario: UVMSScenario | str = "uvms-sim1",
        n_envs: int = 1,
        controller: Any = "scenario",
        plant: UVMSParams | None = None,
        controller_overrides: dict[str, Any] | None = None,
        threads: int | None = None,
    ) -> None:
        self.n_envs = integer_at_least("UVMSWorld", "n_envs", n_envs, 1)
        self.scenario = uvms_scenario(scenario)
        threads = (os.cpu_count() or 1) if threads is None else threads
        self.threads = integer_at_least("UVMSWorld", "threads", threads, 1)
        self.plant = self.scenario.params if plant is None else plant
        if not isinstance(self.plant, UVMSParams):
            raise ValueError(f"UVMSWorld.plant: expected UVMSParams, got {type(self.plant).__name__}")
        if isinstance(controller, str):
            if controller != "scenario":
                raise ValueError(f"UVMSWorld.controller: expected 'scenario', a controller or None, got {controller!r}")
            controller = UVMSSubRegionController.from_scenario(self.scenario, **(controller_overrides or {}))
        elif controller_overrides:
            raise ValueError("UVMSWorld.controller_overrides: only with controller='scenario'")
        if controller is not None and not isinstance(controller, UVMSSubRegionController):
            raise ValueError(
                "UVMSWorld.controller: expected 'scenario', a UVMSSubRegionController or None, "
                f"got {type(controller).__name__}"
            )
        self.controller = controller
        if controller is None:  # the compiled loop is typed on a law even when none acts
            typing = UVMSSubRegionController.from_scenario(self.scenario)
            self._spec_for_typing = typing.spec
            self._no_phi = np.zeros((self.n_envs, typing.phi_size))
        p = self.plant
        self._plant_data = (p.n_links, layout(p), geometry(p), true_terms(p), body_mass(p),
                            PLANT_INTEGRATORS.index(self.scenario.integrator))
        self.n_dof = self.plant.n_dof
        self.dt = self.scenario.control_dt
        self.substeps = self.scenario.substeps
        self.state = np.zeros((self.n_envs, self.plant.state_size))
        self._zero_offset = np.zeros_like(self.state)
        self.steps = np.zeros(self.n_envs, dtype=np.int64)  # control periods since each env's reset
        self.diverged = np.zeros(self.n_envs, dtype=bool)
        self.energy_vehicle = np.zeros(self.n_envs)
        self.energy_arm = np.zeros(self.n_envs)
        self.last_tau = np.zeros((self.n_envs, self.n_dof))
        #: The applied force averaged over the periods of the last :meth:`step` ``(B, 6 + n)`` (N, N m):
        #: its impulse over the step divided by the time stepped (0 for an environment not advanced).
        self.mean_tau = np.zeros((self.n_envs, self.n_dof))
        #: Per-axis limits of the applied force ``(B, 6 + n)`` (N, N m; ``inf``: none), see :meth:`set_force_limits`.
        self.force_limit = np.full((self.n_envs, self.n_dof), np.inf)
        #: ``(t, state, tau, diagnostics)`` at the first control period of the last :meth:`step`.
        self.step_start: tuple[float, Array, Array, dict[str, Array]] | None = None

    # ------------------------------------------------------------------ state
    @property
    def t(self) -> Array:
        """Simulated time of every environment since its reset ``(B,)`` (s)."""
        return self.steps * self.dt

    @property
    def view(self) -> UVMSState:
        """Named view of the batched state."""
        return UVMSState.of(self.plant, self.state)

    def reset(self, states: ArrayLike | None = None, nominal: list | None = None) -> Array:
        """Start all environments at ``states`` ``(B, 13 + 2 n)`` (default the scenario's initial
        state); ``nominal`` optionally gives the controller one nominal model per environment."""
        x = self.scenario.initial_state((self.n_envs,)) if states is None else np.array(states, dtype=float)
        if x.shape != self.state.shape:
            raise ValueError(f"UVMSWorld.reset: states must have shape {self.state.shape}, got {x.shape}")
        if not np.all(np.isfinite(x)):
            raise ValueError("UVMSWorld.reset: states contain non-finite values")
        self.state = x
        self.steps[:] = 0
        self.diverged[:] = False
        self.energy_vehicle[:] = 0.0
        self.energy_arm[:] = 0.0
        self.last_tau = np.zeros((self.n_envs, self.n_dof))
        self.mean_tau = np.zeros((self.n_envs, self.n_dof))
        self.step_start = None
        if self.controller is not None:
            self.controller.reset((self.n_envs,), nominal=nominal)
        return self.state

    def reset_envs(self, mask: ArrayLike, states: ArrayLike) -> None:
        """Restart the environments of ``mask (B,)`` at ``states`` (``(mask.sum(), 13 + 2 n)``): the
        others, the shared clock and the controller's other estimates are untouched (the controller
        estimates of the restarted ones return to the nominal values). Used by auto-resetting VecEnvs."""
        mask = np.asarray(mask, dtype=bool)
        self.state[mask] = states
        self.steps[mask] = 0
        self.diverged[mask] = False
        self.energy_vehicle[mask] = 0.0
        self.energy_arm[mask] = 0.0
        self.mean_tau[mask] = 0.0
        if self.controller is not None and hasattr(self.controller, "phi_hat"):
            saved = self.controller.get_state()
            self.controller.reset((self.n_envs,))
            fresh = self.controller.phi_hat
            saved["phi_hat"][mask] = fresh[mask]
            if saved["t_last"] is not None:
                saved["t_last"] = np.broadcast_to(saved["t_last"], mask.shape).copy()
                saved["t_last"][mask] = np.nan
            self.controller.set_state(saved)

    def set_force_limits(self, limits: ArrayLike, mask: ArrayLike | None = None) -> None:
        """Per-axis limits ``(6 + n,)`` or ``(k, 6 + n)`` (N, N m; ``inf`` for an axis without one) of the
        force applied to the environments of ``mask (B,)`` (default all, ``k`` = their count): the sum of
        the controller's force and ``tau_extra`` is clipped to ``[-limit, limit]`` every control period
        (the thrusters). They persist across resets until set again."""
        rows = np.ones(self.n_envs, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        if rows.shape != (self.n_envs,):
            raise ValueError(f"UVMSWorld.set_force_limits: mask must have shape {(self.n_envs,)}, got {rows.shape}")
        lim = np.asarray(limits, dtype=float)
        try:
            lim = np.broadcast_to(lim, (int(rows.sum()), self.n_dof))
        except ValueError:
            raise ValueError(f"UVMSWorld.set_force_limits: expected limits of shape ({self.n_dof},) or "
                             f"({int(rows.sum())}, {self.n_dof}), got {lim.shape}") from None  # fmt: skip
        if np.any(np.isnan(lim)) or np.any(lim <= 0):
            raise ValueError("UVMSWorld.set_force_limits: limits must be positive (inf for none), not NaN")
        self.force_limit[rows] = lim

    def reference(self, t: ArrayLike | None = None):
        """The scenario's desired signals at ``t`` ``(B,)`` (default every environment's time)."""
        return self.scenario.reference(self.t if t is None else t)  # centres (B, 3), constants broadcast

    def control(self, t: ArrayLike | None = None, advance: bool = True) -> Array:
        """The controller's force at the current state and time ``(B, 6 + n)`` (zeros without one);
        ``advance=False`` leaves the controller's internal state (adaptive estimates) unchanged."""
        if self.controller is None:
            return np.zeros((self.n_envs, self.n_dof))
        t = self.t if t is None else t
        if advance:
            return self.controller(self.state, self.reference(t), t)
        saved = self.controller.get_state()
        tau = self.controller(self.state, self.reference(t), t)
        self.controller.set_state(saved)
        return tau

    # ------------------------------------------------------------------ the loop
    def _stage_inputs(self, sub: int) -> tuple[Array, Array, Array, Array, Array, bool]:
        """For the next ``sub`` periods (batch-first): desired signals ``(B, sub, 28)``, the controller's
        measured current ``(B, sub, 3)`` x 2, the plant's current at the RK4 stages ``(B, sub, 3, 3)`` x 2."""
        b = self.n_envs
        times = ((self.steps[:, None] + np.arange(sub)[None, :]) * self.dt).reshape(-1)  # (B * sub,)
        if self.controller is not None:
            refs = pack_reference(self.scenario.reference(times), (b * sub,)).reshape(b, sub, REF_SIZE)
            cvc, cvcd = self.controller.measured_current(times)
        else:
            refs = np.zeros((b, sub, REF_SIZE))
            cvc = cvcd = np.zeros((b * sub, 3))
        pvc = np.zeros((b, sub, 3, 3))
        pvcd = np.zeros((b, sub, 3, 3))
        current = self.scenario.current
        if current is not None:
            for i, tt in enumerate((times, times + 0.5 * self.dt, times + self.dt)):
                vc, vcd, _ = flat_current(current(tt[:, None]), (b * sub,))
                pvc[:, :, i] = vc.reshape(b, sub, 3)
                pvcd[:, :, i] = vcd.reshape(b, sub, 3)
        return refs, cvc.reshape(b, sub, 3), cvcd.reshape(b, sub, 3), pvc, pvcd, current is not None

    def step(
        self,
        tau_extra: ArrayLike | None = None,
        substeps: int | None = None,
        measurement_offset: ArrayLike | None = None,
    ) -> Array:
        """Advance every live environment by ``substeps`` control periods (default one ``env_dt``).

        ``tau_extra`` ``(B, 6 + n)`` (N, N m), held over the step, is added to the controller's
        force; ``measurement_offset`` ``(B, 13 + 2 n)`` (state units), held over the step, is the
        error of what the controller measures: it sees ``x + offset`` (quaternion renormalised)
        at every period, a sensor sampled once per step. Returns the newly diverged mask ``(B,)``.
        The periods run in the compiled closed loop (:func:`shoal.controllers.uvms_loop_kernels.closed_loop`):
        per period the law at the measured state and time, the sum saturated at :attr:`force_limit`,
        then one step of the plant (the scenario's ``integrator``).
        """
        if substeps is not None and (isinstance(substeps, bool) or not isinstance(substeps, int | np.integer)):
            raise ValueError(f"UVMSWorld.step: substeps must be an integer >= 1, got {substeps!r}")
        sub = self.substeps if substeps is None else int(substeps)
        if sub < 1:
            raise ValueError(f"UVMSWorld.step: substeps must be >= 1, got {substeps!r}")
        nb, nd = self.n_envs, self.n_dof
        extra = np.zeros((nb, nd))
        if tau_extra is not None:
            extra = kernel_array(real_array(tau_extra, "tau_extra"))
            if extra.shape != (nb, nd):
                raise ValueError(f"tau_extra: expected shape {(nb, nd)}, got {extra.shape}")
            if not np.all(np.isfinite(extra)):
                raise ValueError("tau_extra: contains non-finite values")
        offset = self._zero_offset
        if measurement_offset is not None:
            offset = kernel_array(real_array(measurement_offset, "measurement_offset"))
            if offset.shape != self.state.shape:
                raise ValueError(f"measurement_offset: expected shape {self.state.shape}, got {offset.shape}")
            if not np.all(np.isfinite(offset)):
                raise ValueError("measurement_offset: contains non-finite values")
        has_offset = measurement_offset is not None and bool(np.any(offset != 0))
        limit = kernel_array(self.force_limit)
        has_limit = bool(np.any(np.isfinite(limit)))
        refs, cvc, cvcd, pvc, pvcd, with_current = self._stage_inputs(sub)
        ctrl = self.controller
        if ctrl is not None:
            phi = kernel_array(ctrl.phi_hat).reshape(nb, -1)
            t_last = kernel_array(ctrl._t_last, (nb,))
            spec = ctrl.spec
        else:
            phi, t_last, spec = self._no_phi, np.full(nb, np.nan), self._spec_for_typing
        t0 = self.t
        energy = np.stack((self.energy_vehicle, self.energy_arm), axis=-1)
        first_x, first_tau, impulse = self.state.copy(), np.zeros((nb, nd)), np.zeros((nb, nd))
        steps0 = self.steps.copy()
        first_fb, first_rob = np.zeros((nb, nd)), np.zeros((nb, nd))
        n = spec.n
        first_out = (np.zeros((nb, 3)), np.zeros((nb, 3)), np.zeros((nb, 2)), np.zeros((nb, 4)), np.zeros((nb, n)),
                     np.zeros((nb, nd)), np.zeros((nb, n)))  # fmt: skip
        newly = np.zeros(nb, dtype=bool)

        def run(lo: int, hi: int) -> None:
            cut = slice(lo, hi)
            sensing = (offset[cut], has_offset, limit[cut], has_limit)
            closed_loop(self.state[cut], self.steps[cut], self.diverged[cut], t_last[cut], phi[cut], ctrl is not None,
                        spec, refs[cut], cvc[cut], cvcd[cut], extra[cut], sensing, self._plant_data, pvc[cut],
                        pvcd[cut], with_current, self.dt, sub, energy[cut], self.last_tau[cut], impulse[cut],
                        first_x[cut], first_tau[cut], tuple(o[cut] for o in first_out), first_fb[cut], first_rob[cut],
                        newly[cut])  # fmt: skip

        bounds = np.linspace(0, nb, min(self.threads, nb) + 1).astype(int)
        if len(bounds) == 2:
            run(0, nb)
        else:
            list(_pool(self.threads).map(run, bounds[:-1], bounds[1:]))
        self.energy_vehicle, self.energy_arm = energy[:, 0].copy(), energy[:, 1].copy()
        stepped = (self.steps - steps0) * self.dt
        self.mean_tau = np.divide(impulse, stepped[:, None], out=np.zeros_like(impulse), where=stepped[:, None] > 0)
        diag: dict[str, Array] = {}
        if ctrl is not None:
            ctrl.phi_hat = phi
            ctrl._t_last = t_last
            e_pv, e1, e_pm, scal, z, r, e_sub = first_out
            named = {"e_pv": e_pv, "e1": e1, "e_pm": e_pm, "e0": scal[:, 0], "P_v": scal[:, 1], "P_m": scal[:, 2],
                     "manipulability": scal[:, 3], "z": z, "r": r, "e_sub": e_sub}  # fmt: skip
            ctrl.set_diagnostics(named, first_tau, first_fb, first_rob)
            diag = ctrl.diagnostics
        self.step_start = (t0, first_x, first_tau, diag)
        return newly
