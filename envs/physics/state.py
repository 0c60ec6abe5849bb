"""Batched vehicle state with named fields.

A state packs, per vehicle, ``[position (3), quaternion (4), nu (6)]`` into one
``(..., 13)`` array (structure of arrays over the leading batch axes, usually
``(B, N)``: ``B`` environments of ``N`` vehicles). The fields are named views:

* ``position``: ``eta1 = [x, y, z]`` in NED (m);
* ``quaternion``: unit quaternion ``e = [e0, e1, e2, e3]`` (scalar first), body -> NED;
* ``velocity``: ``nu = [u, v, w, p, q, r]`` in the body frame (m/s, rad/s);
* ``euler``: ``eta2 = [phi, theta, psi]`` (rad) derived on demand.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .rotations import euler_to_quat, quat_to_rot, rot_to_euler

Array = NDArray[np.float64]

STATE_SIZE = 13
POSITION = slice(0, 3)
QUATERNION = slice(3, 7)
VELOCITY = slice(7, 13)
LINEAR_VELOCITY = slice(7, 10)
ANGULAR_VELOCITY = slice(10, 13)


@dataclass(frozen=True)
class VehicleState:
    """Immutable batched state; ``data`` has shape ``(..., 13)``."""

    data: Array

    def __post_init__(self) -> None:
        data = np.asarray(self.data, dtype=float)
        if data.ndim < 1 or data.shape[-1] != STATE_SIZE:
            raise ValueError(f"VehicleState: expected shape (..., {STATE_SIZE}), got {data.shape}")
        object.__setattr__(self, "data", data)

    @classmethod
    def from_fields(
        cls,
        position: ArrayLike,
        quaternion: ArrayLike | None = None,
        velocity: ArrayLike | None = None,
        euler: ArrayLike | None = None,
    ) -> VehicleState:
        """Build from named fields; attitude from ``quaternion`` or ``euler`` (identity if neither)."""
        pos = np.asarray(position, dtype=float)
        if pos.shape[-1:] != (3,):
            raise ValueError(f"position: expected shape (..., 3), got {pos.shape}")
        batch = pos.shape[:-1]
        if quaternion is not None and euler is not None:
            raise ValueError("give quaternion or euler, not both")
        if euler is not None:
            quat = euler_to_quat(np.broadcast_to(np.asarray(euler, dtype=float), (*batch, 3)))
        elif quaternion is not None:
            quat = np.broadcast_to(np.asarray(quaternion, dtype=float), (*batch, 4))
            norm = np.linalg.norm(quat, axis=-1)
            if not np.allclose(norm, 1.0, atol=1e-6):
                raise ValueError("quaternion: must have unit norm")
        else:
            quat = np.broadcast_to(np.array([1.0, 0.0, 0.0, 0.0]), (*batch, 4))
        vel = np.zeros((*batch, 6)) if velocity is None else np.asarray(velocity, dtype=float)
        vel = np.broadcast_to(vel, (*batch, 6))
        data = np.concatenate((pos, quat, vel), axis=-1)
        if not np.all(np.isfinite(data)):
            raise ValueError("VehicleState: non-finite values in position, attitude or velocity")
        return cls(data)

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return self.data.shape[:-1]

    @property
    def position(self) -> Array:
        return self.data[..., POSITION]

    @property
    def quaternion(self) -> Array:
        return self.data[..., QUATERNION]

    @property
    def velocity(self) -> Array:
        return self.data[..., VELOCITY]

    @property
    def linear_velocity(self) -> Array:
        return self.data[..., LINEAR_VELOCITY]

    @property
    def angular_velocity(self) -> Array:
        return self.data[..., ANGULAR_VELOCITY]

    @cached_property
    def euler(self) -> Array:
        """``[phi, theta, psi]`` (rad), derived from the quaternion (computed once)."""
        return rot_to_euler(self.rotation)

    @cached_property
    def finite(self) -> NDArray[np.bool_]:
        """``(...)``: True where every component of the vehicle's state is finite (computed once)."""
        return np.isfinite(self.data).all(axis=-1)

    @cached_property
    def separations(self) -> Array:
        """Centre distances ``(..., N, N)`` (m) between the vehicles of the last batch axis,
        ``inf`` on the diagonal (computed once, read-only)."""
        if self.data.ndim < 2:
            raise ValueError(f"separations: need a vehicle axis, state shape is {self.data.shape}")
        p = self.position
        rel = p[..., None, :, :] - p[..., :, None, :]
        out = np.sqrt(np.einsum("...i,...i->...", rel, rel))
        n = p.shape[-2]
        out.reshape(*out.shape[:-2], n * n)[..., :: n + 1] = np.inf  # the diagonal
        out.setflags(write=False)
        return out

    @cached_property
    def rotation(self) -> Array:
        """``R (..., 3, 3)`` body -> NED (computed once; the state is immutable)."""
        return quat_to_rot(self.quaternion)

    def __getitem__(self, index) -> VehicleState:
        """Index the batch axes, e.g. ``state[0]`` or ``state[:, 2]``."""
        if not isinstance(index, tuple):
            index = (index,)
        return VehicleState(self.data[(*index, slice(None))])

    def copy(self) -> VehicleState:
        return VehicleState(self.data.copy())
