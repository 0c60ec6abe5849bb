"""``UVMSWorld``: ``B`` UVMS environments of one scenario, stepped together (the only UVMS loop).

The counterpart of :class:`~shoal.envs.world.MultiAUVWorld`: every simulation of a UVMS
(:func:`~shoal.envs.uvms_sim.simulate_uvms`, the Gymnasium env, the SB3 ``VecEnv`` and
``shoal-eval``) calls :meth:`UVMSWorld.step`. One environment step lasts the scenario's
``env_dt`` and runs ``substeps = env_dt / control_dt`` control periods; in each the
controller (if any) is evaluated at the current state and time, the extra generalised force
``tau_extra`` (the agent's residual, or the whole force without a controller) is added, and
the plant (:func:`~shoal.envs.physics.uvms_plant.rk4_step`, the scenario's current sampled at
the RK4 stages) advances ``control_dt``.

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

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from shoal.controllers.uvms import UVMSSubRegionController

from .physics.uvms_params import UVMSParams
from .physics.uvms_plant import rk4_step
from .physics.uvms_state import UVMSState
from .uvms_scenarios import UVMSScenario, make_uvms_scenario

Array = NDArray[np.float64]

__all__ = ["UVMSWorld"]


class UVMSWorld:
    """``B`` UVMS environments of one scenario (one plant model, one batched controller).

    Args:
        scenario: a :class:`UVMSScenario` or a scenario name (``make_uvms_scenario``).
        n_envs: batch size ``B >= 1``.
        controller: ``"scenario"`` (default: :meth:`UVMSSubRegionController.from_scenario`
            with ``controller_overrides``), a built controller, or ``None`` (no controller:
            the applied force is ``tau_extra`` alone).
        plant: the :class:`UVMSParams` simulated (default the scenario's nominal model).
        controller_overrides: constructor overrides for the scenario's controller.
    """

    def __init__(
        self,
        scenario: UVMSScenario | str = "uvms-sim1",
        n_envs: int = 1,
        controller: Any = "scenario",
        plant: UVMSParams | None = None,
        controller_overrides: dict[str, Any] | None = None,
    ) -> None:
        if isinstance(n_envs, bool) or not isinstance(n_envs, int | np.integer) or n_envs < 1:
            raise ValueError(f"UVMSWorld.n_envs: expected an integer >= 1, got {n_envs!r}")
        self.scenario = scenario if isinstance(scenario, UVMSScenario) else make_uvms_scenario(scenario)
        self.n_envs = int(n_envs)
        self.plant = self.scenario.params if plant is None else plant
        if not isinstance(self.plant, UVMSParams):
            raise ValueError(f"UVMSWorld.plant: expected UVMSParams, got {type(self.plant).__name__}")
        if isinstance(controller, str):
            if controller != "scenario":
                raise ValueError(f"UVMSWorld.controller: expected 'scenario', a controller or None, got {controller!r}")
            controller = UVMSSubRegionController.from_scenario(self.scenario, **(controller_overrides or {}))
        elif controller_overrides:
            raise ValueError("UVMSWorld.controller_overrides: only with controller='scenario'")
        self.controller = controller
        self.n_dof = self.plant.n_dof
        self.dt = self.scenario.control_dt
        self.substeps = self.scenario.substeps
        self.state = np.zeros((self.n_envs, self.plant.state_size))
        self.steps = np.zeros(self.n_envs, dtype=np.int64)  # control periods since each env's reset
        self.diverged = np.zeros(self.n_envs, dtype=bool)
        self.energy_vehicle = np.zeros(self.n_envs)
        self.energy_arm = np.zeros(self.n_envs)
        self.last_tau = np.zeros((self.n_envs, self.n_dof))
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
        if self.controller is not None and hasattr(self.controller, "phi_hat"):
            saved = self.controller.get_state()
            self.controller.reset((self.n_envs,))
            fresh = self.controller.phi_hat
            saved["phi_hat"][mask] = fresh[mask]
            if saved["t_last"] is not None:
                saved["t_last"] = np.broadcast_to(saved["t_last"], mask.shape).copy()
                saved["t_last"][mask] = np.nan
            self.controller.set_state(saved)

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
    def step(self, tau_extra: ArrayLike | None = None, substeps: int | None = None) -> Array:
        """Advance every live environment by ``substeps`` control periods (default one ``env_dt``).

        ``tau_extra`` ``(B, 6 + n)`` (N, N m), held over the step, is added to the controller's
        force. Returns the newly diverged mask ``(B,)``.
        """
        sub = self.substeps if substeps is None else int(substeps)
        extra = None
        if tau_extra is not None:
            extra = np.asarray(tau_extra, dtype=float)
            if extra.shape != (self.n_envs, self.n_dof):
                raise ValueError(f"tau_extra: expected shape {(self.n_envs, self.n_dof)}, got {extra.shape}")
            if not np.all(np.isfinite(extra)):
                raise ValueError("tau_extra: contains non-finite values")
        newly = np.zeros(self.n_envs, dtype=bool)
        current = self.scenario.current
        if current is not None:
            base = current

            def current(tt: Array) -> tuple[Array, Array]:  # per-environment times as a column
                return base(np.asarray(tt)[:, None])

        for j in range(sub):
            t = self.t
            tau = self.control(t)
            if extra is not None:
                tau = tau + extra
            if j == 0:
                diag = {} if self.controller is None else self.controller.diagnostics
                self.step_start = (t, self.state.copy(), tau, diag)
            live = ~self.diverged
            self.energy_vehicle += live * np.sum(tau[:, :6] ** 2, axis=-1) * self.dt
            self.energy_arm += live * np.sum(tau[:, 6:] ** 2, axis=-1) * self.dt
            self.last_tau = tau
            x = rk4_step(self.plant, self.state, tau, self.dt, t, current)
            bad = ~np.all(np.isfinite(x), axis=-1) & live
            if np.any(bad):
                newly |= bad
                self.diverged |= bad
                x[bad] = self.state[bad]
            if np.any(self.diverged):
                x[self.diverged] = self.state[self.diverged]
            self.state = x
            self.steps += live
            if np.all(self.diverged):
                break
        return newly
