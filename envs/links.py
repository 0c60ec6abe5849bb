"""Acoustic links between the vehicles of a team (pure numpy, seeded per episode).

Every vehicle broadcasts its state (position and NED velocity; its navigation solution,
taken as exact) every ``1 / link_rate`` seconds, rounded to a whole number of control steps
(``max(1, round(1 / (link_rate dt)))``: 3 Hz at ``dt = 0.05`` s is every 7 steps, 0.35 s;
``link_rate = None``: every control step). Each packet from ``j`` to ``i`` is lost with
probability ``link_drop``, or when the two are farther apart than ``link_range`` (m) when it
is sent, and arrives ``link_latency`` seconds after it was sent (rounded up to control
steps). A receiver
keeps the newest packet it received from each sender: :meth:`AcousticLinks.estimate`
gives that value, its age (``t - send time``) and whether anything arrived at all. At a
reset every vehicle knows the others' initial states (the mission plan), age 0.

The draws come from a generator spawned from the environment's own at every reset
(``Generator.spawn``, which does not advance the parent's stream), so an episode is
reproducible from its seed and the other random streams are those of a perfect link.
Perfect links (the defaults) are :func:`perfect`; then no :class:`AcousticLinks` exists
and neighbour information is exact.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from shoal.controllers.safety_filter import NeighbourEstimate

from .physics.state import VehicleState
from .tasks.scenarios import Scenario

Array = NDArray[np.float64]


def perfect(scenario: Scenario) -> bool:
    """Whether the scenario's links are perfect (every step, no latency, loss or range)."""
    return (
        scenario.link_rate is None
        and scenario.link_latency == 0
        and scenario.link_drop == 0
        and scenario.link_range is None
    )


def _pv(state: VehicleState) -> Array:
    out = np.empty((*state.batch_shape, 6))
    out[..., :3] = state.position
    out[..., 3:] = np.einsum("bnij,bnj->bni", state.rotation, state.linear_velocity)
    return out


class AcousticLinks:
    """The links of ``B`` environments of ``N`` vehicles (module docstring)."""

    def __init__(self, scenario: Scenario, n_envs: int) -> None:
        self.n_envs, self.n = n_envs, scenario.n_vehicles
        dt = scenario.dt
        self.period = 1 if scenario.link_rate is None else max(1, round(1.0 / (scenario.link_rate * dt)))
        self.delay = math.ceil(scenario.link_latency / dt - 1e-9)
        self.drop = float(scenario.link_drop)
        self.range = math.inf if scenario.link_range is None else float(scenario.link_range)
        self.dt = dt
        shape = (n_envs, self.n, self.n)
        self.value = np.zeros((*shape, 6))
        self.stamp = np.zeros(shape)  # send time (s) of the newest received packet
        self.rngs: list[np.random.Generator] = [np.random.default_rng(0) for _ in range(n_envs)]
        # in flight: (arrival step, send time (B,), values (B, N, 6), delivered mask (B, N, N))
        self._flight: list[tuple[NDArray[np.int64], Array, Array, NDArray[np.bool_]]] = []

    def reset_envs(self, env_ids: list[int], parents: list[np.random.Generator], state: VehicleState) -> None:
        """Start the episodes of ``env_ids``: exact initial knowledge, nothing in flight."""
        pv = _pv(state)
        for b, parent in zip(env_ids, parents, strict=True):
            self.rngs[b] = parent.spawn(1)[0]
            self.value[b] = pv[b][None, :, :]
            self.stamp[b] = 0.0
        ids = np.asarray(env_ids, dtype=int)
        kept = []
        for arrival, sent, values, mask in self._flight:
            mask = mask.copy()
            mask[ids] = False
            if mask.any():
                kept.append((arrival, sent, values, mask))
        self._flight = kept

    def update(self, time: Array, steps: NDArray[np.int64], state: VehicleState) -> None:
        """After a step: deliver what arrives now, then send (every ``period`` steps)."""
        sending = steps % self.period == 0
        if sending.any():
            pv = _pv(state)
            sep = state.separations
            mask = np.zeros((self.n_envs, self.n, self.n), dtype=bool)  # [b, receiver, sender]
            for b in np.flatnonzero(sending).tolist():
                lost = self.rngs[b].random((self.n, self.n)) < self.drop
                mask[b] = ~lost & (sep[b] <= self.range) & ~np.eye(self.n, dtype=bool)
            self._flight.append((steps + self.delay, time.copy(), pv, mask))
        kept = []
        for arrival, sent, values, mask in self._flight:
            now = (arrival <= steps)[:, None, None] & mask
            if now.any():
                newer = now & (sent[:, None, None] >= self.stamp)
                self.value = np.where(newer[..., None], values[:, None, :, :], self.value)
                self.stamp = np.where(newer, sent[:, None, None], self.stamp)
                mask = mask & ~now
            if mask.any():
                kept.append((arrival, sent, values, mask))
        self._flight = kept

    def estimate(self, time: Array) -> NeighbourEstimate:
        """Each vehicle's view of the others at ``time (B,)``: last received value and age."""
        age = np.maximum(time[:, None, None] - self.stamp, 0.0)
        known = np.broadcast_to(~np.eye(self.n, dtype=bool), age.shape)
        return NeighbourEstimate(self.value[..., :3], self.value[..., 3:], age, known)
