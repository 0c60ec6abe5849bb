"""The UVMS state layout and its named view :class:`UVMSState` (the only code that knows the layout).

Batched state ``(..., 13 + 2 n)`` (:data:`STATE_LAYOUT`)::

    [p_v (3, NED, m), e (4, unit quaternion vehicle -> NED, scalar first), nu = [v; omega]
     (6, vehicle body frame, m/s, rad/s), q (n, rad), q_dot (n, rad/s)]

Generalised velocity ``zeta = [nu; q_dot]`` (``6 + n``). Mirrors :mod:`.state`
(``VehicleState``) of the multi-AUV side.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from .rotations import quat_normalize

Array = NDArray[np.float64]

__all__ = ["STATE_LAYOUT", "UVMSState", "field_columns", "generalized_velocity", "make_state", "state_size"]


def state_size(n_links: int) -> int:
    """Length of the UVMS state vector, ``13 + 2 n``."""
    return 13 + 2 * n_links


def STATE_LAYOUT(n_links: int) -> dict[str, slice]:
    """Slices of the state vector for an ``n_links`` arm."""
    n = n_links
    return {
        "position": slice(0, 3),
        "quaternion": slice(3, 7),
        "velocity": slice(7, 13),
        "q": slice(13, 13 + n),
        "q_dot": slice(13 + n, 13 + 2 * n),
    }


def make_state(
    position: ArrayLike,
    q: ArrayLike,
    quaternion: ArrayLike = (1.0, 0.0, 0.0, 0.0),
    velocity: ArrayLike | None = None,
    q_dot: ArrayLike | None = None,
) -> Array:
    """Assemble a state ``(..., 13 + 2 n)`` from its parts (velocities default to rest)."""
    q = np.asarray(q, dtype=float)
    position = np.asarray(position, dtype=float)
    batch = np.broadcast_shapes(position.shape[:-1], q.shape[:-1], np.shape(quaternion)[:-1])
    n = q.shape[-1]
    velocity = np.zeros(6) if velocity is None else np.asarray(velocity, dtype=float)
    q_dot = np.zeros(n) if q_dot is None else np.asarray(q_dot, dtype=float)
    parts = [position, quat_normalize(np.asarray(quaternion, dtype=float)), velocity, q, q_dot]
    sizes = (3, 4, 6, n, n)
    return np.concatenate([np.broadcast_to(x, (*batch, s)) for x, s in zip(parts, sizes, strict=True)], axis=-1)


def generalized_velocity(params: Any, state: Array) -> Array:
    """``zeta = [nu; q_dot]`` ``(..., 6 + n)``."""
    return UVMSState.of(params, state).zeta


class UVMSState:
    """Named view of a UVMS state array ``(..., 13 + 2 n)``: the one place that knows the layout.

    The parts are views into ``array`` (writing ``view.q[...] = ...`` or ``view.q = ...``
    changes the array); :attr:`zeta` is a new array. Frames and units as in the module
    docstring: ``position`` NED (m), ``quaternion`` vehicle -> NED (scalar first),
    ``velocity`` ``nu = [v; omega]`` in the vehicle body frame, ``q`` / ``q_dot`` joint
    angles (rad) and rates (rad/s).
    """

    __slots__ = ("_lay", "array", "n_links")

    def __init__(self, array: ArrayLike, n_links: int) -> None:
        a = np.asarray(array, dtype=float)
        if a.ndim < 1 or a.shape[-1] != state_size(n_links):
            raise ValueError(f"state: expected last axis {state_size(n_links)} ({n_links} links), got shape {a.shape}")
        self.array = a
        self.n_links = n_links
        self._lay = _layout(n_links)

    @classmethod
    def of(cls, params: Any, array: ArrayLike) -> UVMSState:
        """The view of ``array`` for the arm of ``params`` (anything with ``n_links``, e.g. ``UVMSParams``)."""
        return cls(array, params.n_links)

    @property
    def batch_shape(self) -> tuple[int, ...]:
        return self.array.shape[:-1]

    @property
    def data(self) -> Array:
        """The state array itself (the name :class:`~shoal.envs.physics.state.VehicleState` uses)."""
        return self.array

    def _get(self, part: str) -> Array:
        return self.array[..., self._lay[part]]

    def _set(self, part: str, value: ArrayLike) -> None:
        self.array[..., self._lay[part]] = value

    position = property(lambda s: s._get("position"), lambda s, v: s._set("position", v))
    quaternion = property(lambda s: s._get("quaternion"), lambda s, v: s._set("quaternion", v))
    velocity = property(lambda s: s._get("velocity"), lambda s, v: s._set("velocity", v))
    linear_velocity = property(lambda s: s._get("linear_velocity"), lambda s, v: s._set("linear_velocity", v))
    angular_velocity = property(lambda s: s._get("angular_velocity"), lambda s, v: s._set("angular_velocity", v))
    q = property(lambda s: s._get("q"), lambda s, v: s._set("q", v))
    q_dot = property(lambda s: s._get("q_dot"), lambda s, v: s._set("q_dot", v))

    @property
    def zeta(self) -> Array:
        """Generalised velocity ``[nu; q_dot]`` ``(..., 6 + n)`` (a new array)."""
        return np.concatenate((self.velocity, self.q_dot), axis=-1)

    def finite(self) -> NDArray[np.bool_]:
        """Per-state all-finite flag ``(...)``."""
        return np.all(np.isfinite(self.array), axis=-1)

    def copy(self) -> UVMSState:
        return UVMSState(self.array.copy(), self.n_links)


_LAYOUTS: dict[int, dict[str, slice]] = {}


def field_columns(n_links: int) -> dict[str, slice]:
    """The state columns of every named field of :class:`UVMSState` (:func:`STATE_LAYOUT` plus
    ``linear_velocity`` and ``angular_velocity``) for an arm of ``n_links``."""
    return dict(_layout(n_links))


def _layout(n_links: int) -> dict[str, slice]:
    """:func:`STATE_LAYOUT` plus the linear and angular halves of the velocity (cached per arm size)."""
    lay = _LAYOUTS.get(n_links)
    if lay is None:
        lay = dict(STATE_LAYOUT(n_links))
        lay["linear_velocity"] = slice(lay["velocity"].start, lay["velocity"].start + 3)
        lay["angular_velocity"] = slice(lay["velocity"].start + 3, lay["velocity"].stop)
        _LAYOUTS[n_links] = lay
    return lay
