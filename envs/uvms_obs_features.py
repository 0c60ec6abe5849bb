"""Observation features with memory of the UVMS RL core: the leaky offset integral and the
momentum-residual disturbance observer.

Both are options of :class:`~shoal.envs.uvms_core.UVMSCore` (off by default), computed once per
environment step from what the vehicle measures, batched over the ``B`` environments, and restarted
per environment at a reset. They give a memoryless policy what a steady disturbance (the ocean
current) leaves only in the history of the measurements.

:class:`OffsetIntegral` (``offset_integral_time`` ``T`` > 0, s): ``I <- I + env_dt (o - I / T)``
after each step, ``o`` the measured vehicle offset from its reference in the body frame (m), so
``I`` (m s) is a leaky integral, 0 at a reset, bounded by ``+-5 T``.

:class:`DisturbanceObserver` (``disturbance_observer_time`` ``T`` > 0, s): the generalised force
(N, N m, the ``6 + n`` entries of ``tau``) that the controller's nominal model does not explain.
The coupled equations of motion are ``M(q) zeta_dot + n(x) = tau + d`` with
``n(x) = C(q, zeta) zeta + D(q, zeta) zeta + g(e, q)`` [B 14] (the model of
:func:`shoal.envs.physics.uvms_dynamics.lhs` at ``a = 0``); ``d`` is everything else: the current acting on
relative velocities [B 95] and the error of the nominal model. Over an environment step
``k -> k + 1`` of length ``dt`` (measured states ``x_k, x_{k+1}``, the applied force averaged over
the step's control periods ``tau_bar``, :attr:`~shoal.envs.uvms_world.UVMSWorld.mean_tau`) the
residual of the nominal equations (the hat: the episode's nominal model, what the controller knows)::

    d_k = M^(q_{k+1}) (zeta_{k+1} - zeta_k) / dt + (n^(x_k) + n^(x_{k+1})) / 2 - tau_bar,
    d^  <- a d^ + (1 - a) d_k,   a = exp(-dt / T),   0 at a reset

is low-passed with the time constant ``T`` (the measurement noise on ``zeta`` enters ``d_k`` divided
by ``dt``; the filter keeps ``sqrt((1 - a) / (1 + a))`` of it, 0.11 at ``T = 2`` s). With the
exact model and no noise ``d^`` follows ``n(x) - n_c(x)``, the generalised force of the current
(tested). Observation bounds: ``+-(200, 200, 200, 50, 50, 50, 20, ...)``, ten times the default
residual scale.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from .physics.uvms_dynamics import lhs_per_model, stacked_terms
from .physics.uvms_state import UVMSState

Array = NDArray[np.float64]

__all__ = ["DisturbanceObserver", "ObservationMemory", "OffsetIntegral"]


def _rows(mask: Array | None, n_envs: int) -> Array:
    return np.ones(n_envs, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)


class OffsetIntegral:
    """The leaky integral ``I (B, 3)`` (m s) of the measured vehicle offset (module docstring)."""

    def __init__(self, n_envs: int, time_constant: float, env_dt: float) -> None:
        self.time_constant = float(time_constant)
        self.env_dt = float(env_dt)
        self.value = np.zeros((int(n_envs), 3))

    def bounds(self) -> tuple[Array, Array]:
        """Observation bounds ``(low, high)`` of the 3 entries (m s)."""
        high = np.full(3, 5.0 * self.time_constant)
        return -high, high

    def restart(self, mask: Array | None = None) -> None:
        """Zero the environments of ``mask`` (default all)."""
        self.value[_rows(mask, self.value.shape[0])] = 0.0

    def update(self, offset: Array) -> Array:
        """One step with the offsets ``(B, 3)`` measured after it; returns ``I``."""
        self.value += self.env_dt * (offset - self.value / self.time_constant)
        return self.value


class DisturbanceObserver:
    """The low-passed residual ``d^ (B, 6 + n)`` (N, N m) of the nominal equations (module docstring)."""

    def __init__(self, n_envs: int, n_links: int, time_constant: float, env_dt: float) -> None:
        self.time_constant = float(time_constant)
        self.env_dt = float(env_dt)
        self.n_links = int(n_links)
        nd = 6 + self.n_links
        self.keep = float(np.exp(-self.env_dt / self.time_constant))
        self.value = np.zeros((int(n_envs), nd))
        self._zeta = np.zeros((int(n_envs), nd))  # the measured zeta_k of each environment
        self._n = np.zeros((int(n_envs), nd))  # n^(x_k)
        self._models: tuple[Any, ...] = ()  # the nominal models stacked in _terms
        self._terms: Any = None

    def bounds(self) -> tuple[Array, Array]:
        """Observation bounds ``(low, high)`` of the ``6 + n`` entries (N, N m)."""
        high = np.array([200.0] * 3 + [50.0] * 3 + [20.0] * self.n_links)
        return -high, high

    def _model_terms(self, nominals: list[Any], envs: Array, states: Array, zeta_rate: Array) -> tuple[Array, Array]:
        """``(n^(x), M^(q) zeta_rate)`` ``(len(envs), 6 + n)`` each of the environments ``envs`` (indices; rows
        of ``states`` and ``zeta_rate``), each with its own nominal model, from one call of the model (three
        rows per environment)."""
        same = len(nominals) == len(self._models) and all(m is k for m, k in zip(nominals, self._models, strict=True))
        if not same:  # restack only when a reset drew new nominal models (held here, so compared by identity)
            self._terms, self._models = stacked_terms(nominals), tuple(nominals)
        b, nd = zeta_rate.shape
        zeta, zero = UVMSState(states, self.n_links).zeta, np.zeros((b, nd))
        v = np.stack((zeta, zero, zero), axis=1).reshape(-1, nd)
        a = np.stack((zero, zeta_rate, zero), axis=1).reshape(-1, nd)
        rows = np.repeat(envs, 3)
        out = lhs_per_model(nominals, np.repeat(states, 3, axis=0), v, a, rows, self._terms).reshape(b, 3, nd)
        return out[:, 0], out[:, 1] - out[:, 2]

    def restart(self, states: Array, nominals: list[Any], mask: Array | None = None) -> None:
        """Start the environments of ``mask`` (default all) at the measured ``states (B, 13 + 2 n)``."""
        envs = np.flatnonzero(_rows(mask, self.value.shape[0]))
        if envs.size == 0:
            return
        self._n[envs], _ = self._model_terms(nominals, envs, states[envs], np.zeros((envs.size, self._zeta.shape[1])))
        self._zeta[envs] = UVMSState(states[envs], self.n_links).zeta
        self.value[envs] = 0.0

    def update(self, states: Array, mean_tau: Array, nominals: list[Any]) -> Array:
        """One step: ``states (B, 13 + 2 n)`` measured after it, ``mean_tau (B, 6 + n)`` applied over
        it, one nominal model per environment; returns ``d^``."""
        zeta = UVMSState(states, self.n_links).zeta
        envs = np.arange(self.value.shape[0])
        n_new, m_rate = self._model_terms(nominals, envs, states, (zeta - self._zeta) / self.env_dt)
        raw = m_rate + 0.5 * (self._n + n_new) - mean_tau
        self.value = self.keep * self.value + (1.0 - self.keep) * raw
        self._zeta, self._n = zeta.copy(), n_new
        return self.value


class ObservationMemory:
    """The features with memory a core observes (either, both or none; ``T = 0`` leaves one out), in
    the order of the observation: ``I_o`` then ``d^``."""

    def __init__(self, n_envs: int, n_links: int, env_dt: float, offset_integral_time: float = 0.0,
                 disturbance_observer_time: float = 0.0) -> None:  # fmt: skip
        self.integral = OffsetIntegral(n_envs, offset_integral_time, env_dt) if offset_integral_time > 0 else None
        self.observer: DisturbanceObserver | None = None
        if disturbance_observer_time > 0:
            self.observer = DisturbanceObserver(n_envs, n_links, disturbance_observer_time, env_dt)

    def bounds(self) -> tuple[Array, Array]:
        """Observation bounds ``(low, high)`` of the entries (empty without a feature)."""
        parts = [f.bounds() for f in (self.integral, self.observer) if f is not None]
        if not parts:
            return np.zeros(0), np.zeros(0)
        return np.concatenate([low for low, _ in parts]), np.concatenate([high for _, high in parts])

    def entries(self, state: Array, offset: Array, mean_tau: Array, nominals: list[Any], envs: Array | None,
                advance: bool) -> list[Array]:  # fmt: skip
        """The entries after a step (``advance``: ``state`` and the body-frame ``offset (B, 3)`` measured
        after it, ``mean_tau`` applied over it) or at a reset of the environments of ``envs`` (default
        all; the features restart there)."""
        out = []
        if self.integral is not None:
            if advance:
                self.integral.update(offset)
            else:
                self.integral.restart(envs)
            out.append(self.integral.value)
        if self.observer is not None:
            if advance:
                self.observer.update(state, mean_tau, nominals)
            else:
                self.observer.restart(state, nominals, envs)
            out.append(self.observer.value)
        return out
