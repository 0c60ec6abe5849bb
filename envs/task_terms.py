"""Task quantities of a batched vehicle state, made safe for non-finite environments.

A diverged environment (a non-finite state, which terminates) must not spread NaNs into
observations or rewards: :func:`sanitise` replaces it by a finite placeholder and
:func:`union_terms` reports ``P_T = BIG_POTENTIAL`` and a zero gradient for it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from .observation import BIG_POTENTIAL
from .physics.state import VehicleState
from .tasks.potentials import UnionPotential

Array = NDArray[np.float64]

#: Finite stand-in for a non-finite measured state (level, at rest, at the origin).
_PLACEHOLDER = np.array([0.0, 0.0, 0.0, 1.0, 0, 0, 0, 0, 0, 0, 0, 0, 0])


def finite_envs(state: VehicleState) -> NDArray[np.bool_]:
    """``(B,)``: environments whose every vehicle state is finite."""
    return state.finite.all(axis=-1)


def sanitise(state: VehicleState) -> VehicleState:
    """``state`` with every non-finite environment replaced by a finite placeholder."""
    finite = finite_envs(state)
    if finite.all():
        return state
    data = state.data.copy()
    data[~finite] = _PLACEHOLDER
    return VehicleState(data)


def union_terms(
    union: UnionPotential, state: VehicleState, reference_position: Array, task=None, t=None
) -> tuple[Array, Array, Array]:
    """Raw ``P_T (B, N)``, its position gradient ``(B, N, 3)`` and the factors
    ``P_l (B, N, L)`` at a state, relative to the common reference ``(B, 1, 3)`` (m,
    NED); a non-finite environment gets ``P_T = P_l = BIG_POTENTIAL`` and zero gradient,
    an overflowing ``P_T`` becomes ``BIG_POTENTIAL``. With ``task`` (a scaled
    :class:`~.tasks.task.UnionBoundaryTask`) and the times ``t (B,)`` the region is the
    task's scaled one (:meth:`~.tasks.task.UnionBoundaryTask.union_terms`)."""
    finite = finite_envs(state)
    d = sanitise(state).position - reference_position
    if task is not None:
        p_t, grad, _, per = task.union_terms(d, t)
    else:
        p_t, grad, _, per = union.evaluate(d, hessian=False)
    if not finite.all():
        p_t = np.where(finite[:, None], p_t, BIG_POTENTIAL)
        grad = np.where(finite[:, None, None], grad, 0.0)
        per = np.where(finite[:, None, None], per, BIG_POTENTIAL)
    if not np.isfinite(p_t).all():
        p_t = np.where(np.isfinite(p_t), p_t, BIG_POTENTIAL)
    return p_t, grad, per
