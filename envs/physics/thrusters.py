"""Thruster layouts: allocation, saturation and faults.

A layout with ``n`` thrusters maps thrust commands ``u`` (N, one per thruster) to the
body-frame generalised force ``tau = A u`` (N, N m), ``A`` the ``6 x n`` allocation
matrix whose column ``j`` is ``[d_j; r_j x d_j]`` for a thruster at body position
``r_j`` (m) pushing along the unit direction ``d_j`` (``MATH.md`` section 2, "full
actuation"). Commands are saturated per thruster at ``max_thrust``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .validation import finite_array

Array = NDArray[np.float64]
SaturationMode = Literal["clip", "scale"]


@dataclass(frozen=True)
class ThrusterFault:
    """A fault pattern over the ``n`` thrusters of a layout.

    Attributes:
        efficiency: ``(n,)`` multiplier in ``[0, 1]`` on each thruster's delivered thrust
            (``1`` healthy, ``0.5`` weakened to half, ``0`` dead).
        stuck: ``(n,)`` thrust (N) at which a thruster is stuck, ``NaN`` where it is not
            stuck. A stuck thruster ignores its command.
    """

    efficiency: Array
    stuck: Array

    def __post_init__(self) -> None:
        eff = np.array(self.efficiency, dtype=float)
        stuck = np.array(self.stuck, dtype=float)
        if eff.ndim != 1 or stuck.shape != eff.shape:
            raise ValueError(
                f"ThrusterFault: efficiency {eff.shape} and stuck {stuck.shape} must be equal 1-D"
            )
        if not np.all(np.isfinite(eff)) or np.any(eff < 0) or np.any(eff > 1):
            raise ValueError("ThrusterFault.efficiency: must be finite and within [0, 1]")
        if np.any(np.isinf(stuck)):
            raise ValueError("ThrusterFault.stuck: must be finite or NaN (not stuck)")
        object.__setattr__(self, "efficiency", eff)
        object.__setattr__(self, "stuck", stuck)

    @classmethod
    def healthy(cls, n: int) -> ThrusterFault:
        """No fault on any of ``n`` thrusters."""
        return cls(np.ones(n), np.full(n, np.nan))

    @classmethod
    def weakened(cls, n: int, index: int, efficiency: float) -> ThrusterFault:
        """Thruster ``index`` delivers only ``efficiency`` of its command."""
        eff = np.ones(n)
        eff[index] = efficiency
        return cls(eff, np.full(n, np.nan))

    @classmethod
    def stuck_at(cls, n: int, index: int, thrust: float) -> ThrusterFault:
        """Thruster ``index`` is stuck at ``thrust`` newtons whatever it is commanded."""
        stuck = np.full(n, np.nan)
        stuck[index] = thrust
        return cls(np.ones(n), stuck)

    def apply(self, u: Array) -> Array:
        """Delivered thrust for commanded (already saturated) thrust ``u (..., n)``."""
        return np.where(np.isnan(self.stuck), self.efficiency * u, self.stuck)


@dataclass(frozen=True)
class ThrusterLayout:
    """Allocation matrix and per-thruster limits.

    Attributes:
        allocation: ``(6, n)`` matrix ``A``, ``tau = A u``.
        max_thrust: ``(n,)`` per-thruster limit (N), commands saturate at ``±max_thrust``.
        names: optional thruster names.
    """

    allocation: Array
    max_thrust: Array
    names: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        a = finite_array("ThrusterLayout", "allocation", self.allocation, (6, None), readonly=True)
        m = finite_array("ThrusterLayout", "max_thrust", self.max_thrust, (a.shape[1],), readonly=True)
        if np.any(m <= 0):
            raise ValueError("ThrusterLayout.max_thrust: every limit must be positive")
        if np.linalg.matrix_rank(a) < 6:
            raise ValueError(
                "ThrusterLayout.allocation: rank < 6, the layout does not actuate all six DOF"
            )
        if self.names and len(self.names) != a.shape[1]:
            raise ValueError("ThrusterLayout.names: one name per thruster expected")
        object.__setattr__(self, "allocation", a)
        object.__setattr__(self, "max_thrust", m)
        pinv = np.linalg.pinv(a)
        pinv.setflags(write=False)
        object.__setattr__(self, "_pinv", pinv)

    @classmethod
    def from_geometry(
        cls,
        positions: ArrayLike,
        directions: ArrayLike,
        max_thrust: ArrayLike,
        names: tuple[str, ...] = (),
    ) -> ThrusterLayout:
        """Layout from thruster body positions ``(n, 3)`` (m) and thrust directions ``(n, 3)``."""
        r = np.asarray(positions, dtype=float)
        d = np.asarray(directions, dtype=float)
        if r.shape != d.shape or r.ndim != 2 or r.shape[1] != 3:
            raise ValueError(f"positions {r.shape} and directions {d.shape} must both be (n, 3)")
        d = d / np.linalg.norm(d, axis=1, keepdims=True)
        a = np.concatenate((d, np.cross(r, d)), axis=1).T
        mt = np.broadcast_to(np.asarray(max_thrust, dtype=float), (r.shape[0],))
        return cls(a, mt, names)

    @classmethod
    def generalized(cls, tau_max: ArrayLike) -> ThrusterLayout:
        """Identity allocation: one virtual actuator per DOF with limit ``tau_max (6,)``."""
        return cls(np.eye(6), np.asarray(tau_max, dtype=float))

    @property
    def n_thrusters(self) -> int:
        return int(self.allocation.shape[1])

    @property
    def tau_max(self) -> Array:
        """Largest force/torque reachable along each single axis with the min-norm allocation.

        For axis ``i`` the command is ``u = A^+ e_i s``; ``s`` grows until one thruster hits
        its limit. Used to normalise actions to ``[-1, 1]``.
        """
        pinv = self._pinv  # type: ignore[attr-defined]
        with np.errstate(divide="ignore"):
            ratio = self.max_thrust[:, None] / np.abs(pinv)
        return ratio.min(axis=0)

    def allocate(self, tau: Array) -> Array:
        """Minimum-norm thrust commands ``u = A^+ tau`` for ``tau (..., 6)`` (unsaturated)."""
        return tau @ self._pinv.T  # type: ignore[attr-defined]

    def saturate(self, u: Array, mode: SaturationMode = "clip") -> Array:
        """Saturate commands ``u (..., n)``: per thruster (``clip``) or by one common factor
        that keeps the direction of ``u`` (``scale``)."""
        if mode == "clip":
            return np.clip(u, -self.max_thrust, self.max_thrust)
        if mode == "scale":
            factor = np.max(np.abs(u) / self.max_thrust, axis=-1, keepdims=True)
            return u / np.maximum(factor, 1.0)
        raise ValueError(f"saturation mode: expected 'clip' or 'scale', got {mode!r}")

    def thrust_to_tau(self, u: Array, fault: ThrusterFault | None = None) -> Array:
        """``tau = A fault(saturate(u))`` for commands ``u (..., n)``."""
        u = self.saturate(u, "clip")
        if fault is not None:
            u = fault.apply(u)
        return u @ self.allocation.T

    def realise(
        self, tau: Array, mode: SaturationMode = "clip", fault: ThrusterFault | None = None
    ) -> tuple[Array, Array]:
        """What the thrusters actually deliver for a demanded ``tau (..., 6)``.

        Returns ``(tau_delivered, u)`` with ``u`` the saturated (pre-fault) commands.
        """
        u = self.saturate(self.allocate(tau), mode)
        delivered = u if fault is None else fault.apply(u)
        return delivered @ self.allocation.T, u
