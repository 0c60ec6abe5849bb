"""The :class:`Region` base class, the region combinator :class:`Complement`, and the
argument checks every region shares (see :mod:`.regions` for the conventions: offsets
``d (..., 3)`` in metres, NED, ``value(d) <= 0`` inside)."""

from __future__ import annotations

from abc import ABC, abstractmethod
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..physics.validation import finite_array, positive_number, real_number

_EYE3 = np.eye(3)
# _AXIS_OUTER[k] = e_k e_k^T, the Hessian pattern of a function of d_k alone.
_AXIS_OUTER = np.einsum("ki,kj->kij", _EYE3, _EYE3)

# --------------------------------------------------------------------------- validation

#: The shared checks of :mod:`shoal.envs.physics.validation` under the names the regions use.
_real = real_number
_positive = positive_number


def _flag(owner: str, name: str, x: Any) -> bool:
    if not isinstance(x, (bool, np.bool_)):
        raise ValueError(f"{owner}.{name} must be a bool; got {x!r}")
    return bool(x)


def _array(owner: str, name: str, x: Any, shape: tuple[int | None, ...]) -> np.ndarray:
    """Finite float array with the given shape (``None`` = any size >= 1)."""
    return finite_array(owner, name, x, shape)


def _as_tuple(a: np.ndarray) -> Any:
    """Nested tuples of Python floats (hashable, serialisable dataclass fields)."""
    if a.ndim == 0:
        return float(a)
    return tuple(_as_tuple(row) for row in a)


def _axes_pair(owner: str, name: str, x: Any) -> tuple[int, int]:
    ints = isinstance(x, tuple | list) and all(isinstance(v, int | np.integer) and not isinstance(v, bool) for v in x)
    if not ints or len(x) != 2:  # 2.1 was truncated to 2, "02" read as (0, 2)
        raise ValueError(f"{owner}.{name} must be two integer axis indices; got {x!r}")
    i, j = int(x[0]), int(x[1])
    if i == j or not {i, j} <= {0, 1, 2}:
        raise ValueError(f"{owner}.{name} must be two distinct axes in {{0, 1, 2}}; got {x!r}")
    return (i, j)


def check_offset(d: Any, name: str = "d") -> np.ndarray:
    """Return ``d`` as a float array, raising ValueError unless its last axis has size 3."""
    d = np.asarray(d, dtype=float)
    if d.ndim < 1 or d.shape[-1] != 3:
        raise ValueError(f"{name} must have shape (..., 3) (an offset in metres); got shape {d.shape}")
    return d


def _const_matrix(m: np.ndarray, batch: tuple[int, ...]) -> np.ndarray:
    return np.broadcast_to(m, (*batch, *m.shape)).copy()



# --------------------------------------------------------------------------- base class


class Region(ABC):
    """A region ``{d : f(d) <= 0}`` given by a smooth function of the offset ``d``.

    Subclasses implement :meth:`value`, :meth:`grad` and :meth:`hessian`. All methods
    take ``d`` of shape ``(..., 3)`` in metres (NED frame, relative to the region's
    reference point).
    """

    @abstractmethod
    def value(self, d: np.ndarray) -> np.ndarray:
        """Region function ``f(d)`` ``(...)``; ``<= 0`` inside."""

    @abstractmethod
    def grad(self, d: np.ndarray) -> np.ndarray:
        """Gradient ``df/dd`` ``(..., 3)``."""

    @abstractmethod
    def hessian(self, d: np.ndarray) -> np.ndarray:
        """Hessian ``d2f/dd2`` ``(..., 3, 3)``."""

    def value_and_grad(self, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(value(d), grad(d))`` (regions whose two share work override this)."""
        return self.value(d), self.grad(d)

    def components(self, d: np.ndarray, hessian: bool = True) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """Vector-inequality form ``(f (..., m), grad (..., m, 3), hess (..., m, 3, 3))``.

        Inside iff every component is ``<= 0``. Scalar regions return ``m = 1``. With
        ``hessian=False`` the Hessian is not computed (``None``).
        """
        f, g = self.value(d), self.grad(d)
        h = self.hessian(d)[..., None, :, :] if hessian else None
        return f[..., None], g[..., None, :], h

    def contains(self, d: np.ndarray) -> np.ndarray:
        """Boolean ``(...)``: ``value(d) <= 0``."""
        return self.value(d) <= 0.0


@dataclass(frozen=True)
class Complement(Region):
    """Closure of the outside of ``region``: ``f = -region.value(d)``.

    Inside the complement iff ``region.value(d) >= 0``: the inner sub-region
    ``f_IN >= 0`` of [A 5] is ``Complement(inner ball)``, so a thin shell is "inside
    the outer ball AND inside the complement of the inner ball". For a :class:`Box`
    the complement is scalar (``-max_k f_k``), not per-axis.
    """

    region: Region

    def __post_init__(self) -> None:
        if not isinstance(self.region, Region):
            raise ValueError(f"Complement.region must be a Region; got {self.region!r}")

    @property
    def normalized(self) -> bool:
        """Inherited from the wrapped region."""
        return bool(getattr(self.region, "normalized", True))

    def value(self, d: np.ndarray) -> np.ndarray:
        return -self.region.value(d)

    def grad(self, d: np.ndarray) -> np.ndarray:
        return -self.region.grad(d)

    def hessian(self, d: np.ndarray) -> np.ndarray:
        return -self.region.hessian(d)
