"""Ocean-current models: inertial (NED) water velocity ``v_c(t)`` and its derivative.

A current is a callable ``current(t) -> (v_c, v_c_dot)`` with shapes broadcastable to
the vehicles' ``(..., 3)`` (m/s, m/s^2). The plant applies it through the relative
velocity ``nu_r = nu - [R^T v_c; 0]`` ([B 95], ``MATH.md`` section 2); controllers never
see it (to them it is the disturbance ``T_d`` of [B 49]).

Stateful models (the Gauss-Markov process) also have ``reset(rng, batch_shape)`` and
``advance(dt)``; the environment calls ``advance`` once per control period and the
value is held (``v_c_dot = 0``) over that period.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


def _vec3(value: ArrayLike, name: str) -> Array:
    arr = np.array(value, dtype=float)
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ValueError(f"{name}: expected a finite 3-vector, got {value!r}")
    arr.setflags(write=False)
    return arr


class Current:
    """Base class; subclasses implement ``__call__``. Stateless models ignore reset/advance."""

    def __call__(self, t: float) -> tuple[Array, Array]:  # pragma: no cover - interface
        raise NotImplementedError

    def reset(self, rng: np.random.Generator, batch_shape: tuple[int, ...]) -> None:
        """Start a new episode (stateless currents do nothing)."""

    def advance(self, dt: float) -> None:
        """Advance the internal state by one control period ``dt`` (s)."""

    def reset_envs(self, env_ids, rngs) -> None:
        """Restart the listed environments (stateless currents do nothing)."""


@dataclass
class ConstantCurrent(Current):
    """``v_c = velocity`` (m/s, NED), constant."""

    velocity: Array = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        self.velocity = _vec3(self.velocity, "ConstantCurrent.velocity")

    def __call__(self, t: float) -> tuple[Array, Array]:
        return self.velocity, np.zeros(3)


@dataclass
class SinusoidalCurrent(Current):
    """``v_c(t) = mean + amplitude sin(omega t + phase)`` (m/s, NED).

    The defaults are the scenario of [B 98]: ``[0.3 + 0.03 sin(0.5 t), 0, 0]``.
    """

    mean: Array = field(default_factory=lambda: np.array([0.3, 0.0, 0.0]))
    amplitude: Array = field(default_factory=lambda: np.array([0.03, 0.0, 0.0]))
    omega: float = 0.5
    phase: float = 0.0

    def __post_init__(self) -> None:
        self.mean = _vec3(self.mean, "SinusoidalCurrent.mean")
        self.amplitude = _vec3(self.amplitude, "SinusoidalCurrent.amplitude")
        if not np.isfinite(self.omega) or not np.isfinite(self.phase):
            raise ValueError("SinusoidalCurrent: omega and phase must be finite")

    def __call__(self, t) -> tuple[Array, Array]:
        """``t`` is a float or an array of per-environment times ``(B, 1, 1)``."""
        arg = self.omega * np.asarray(t) + self.phase
        return self.mean + self.amplitude * np.sin(arg), self.amplitude * self.omega * np.cos(arg)


@dataclass
class GaussMarkovCurrent(Current):
    """First-order Gauss-Markov current, per environment: ``dv = -(v - mean)/T dt + noise``.

    Exact discretisation over a period ``dt``:
    ``v <- mean + (v - mean) a + sigma sqrt(1 - a^2) n``, ``a = exp(-dt / T)``, ``n ~ N(0, I)``,
    so ``sigma`` (m/s) is the stationary standard deviation and ``time_constant`` ``T`` (s)
    the correlation time. Each environment ``b`` draws from its own generator (given to
    :meth:`reset`), so a batch of ``B`` environments equals ``B`` single ones. The value has
    shape ``(B, 1, 3)`` and broadcasts over the vehicles of each environment.
    """

    mean: Array = field(default_factory=lambda: np.zeros(3))
    sigma: Array = field(default_factory=lambda: np.array([0.05, 0.05, 0.01]))
    time_constant: float = 20.0
    _value: Array | None = field(default=None, init=False, repr=False)
    _rngs: list[np.random.Generator] = field(default_factory=list, init=False, repr=False)

    def __post_init__(self) -> None:
        self.mean = _vec3(self.mean, "GaussMarkovCurrent.mean")
        self.sigma = _vec3(self.sigma, "GaussMarkovCurrent.sigma")
        if np.any(self.sigma < 0):
            raise ValueError("GaussMarkovCurrent.sigma: must be non-negative")
        if not np.isfinite(self.time_constant) or self.time_constant <= 0:
            raise ValueError("GaussMarkovCurrent.time_constant: must be positive")

    def reset(self, rng, batch_shape: tuple[int, ...]) -> None:
        """Start all environments; ``rng`` is one generator or one per environment."""
        n_envs = batch_shape[0] if len(batch_shape) > 1 else 1
        rngs = list(rng) if isinstance(rng, list | tuple) else [rng] * n_envs
        if len(rngs) != n_envs:
            raise ValueError(f"GaussMarkovCurrent.reset: {len(rngs)} generators for {n_envs} envs")
        self._rngs = rngs
        self._value = np.zeros((n_envs, 1, 3))
        self.reset_envs(range(n_envs), rngs)

    def reset_envs(self, env_ids, rngs) -> None:
        """Restart the listed environments from the stationary distribution."""
        if self._value is None:
            raise RuntimeError("GaussMarkovCurrent: call reset(rng, batch_shape) first")
        for b, rng in zip(env_ids, rngs, strict=True):
            self._rngs[b] = rng
            self._value[b, 0] = self.mean + self.sigma * rng.standard_normal(3)

    def advance(self, dt: float) -> None:
        if self._value is None:
            raise RuntimeError("GaussMarkovCurrent: call reset(rng, batch_shape) first")
        a = np.exp(-dt / self.time_constant)
        noise = np.stack([rng.standard_normal(3) for rng in self._rngs])[:, None, :]
        self._value = (
            self.mean + (self._value - self.mean) * a + self.sigma * np.sqrt(1.0 - a * a) * noise
        )

    def __call__(self, t) -> tuple[Array, Array]:
        if self._value is None:
            raise RuntimeError("GaussMarkovCurrent: call reset(rng, batch_shape) first")
        return self._value, np.zeros_like(self._value)


@dataclass
class SumCurrent(Current):
    """Superposition of currents (e.g. the sinusoid of [B 98] plus a Gauss-Markov part)."""

    parts: tuple[Current, ...] = ()

    def __call__(self, t: float) -> tuple[Array, Array]:
        v, vd = np.zeros(3), np.zeros(3)
        for part in self.parts:
            pv, pvd = part(t)
            v, vd = v + pv, vd + pvd
        return v, vd

    def reset(self, rng: np.random.Generator, batch_shape: tuple[int, ...]) -> None:
        for part in self.parts:
            part.reset(rng, batch_shape)

    def advance(self, dt: float) -> None:
        for part in self.parts:
            part.advance(dt)

    def reset_envs(self, env_ids, rngs) -> None:
        for part in self.parts:
            part.reset_envs(env_ids, rngs)
