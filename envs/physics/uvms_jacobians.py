"""Body-frame spatial-velocity Jacobians of the UVMS bodies (vehicle and links) and their rates.

``V_b = J_b(q) zeta`` for every body ``b`` (``J_vehicle = [I6 0]``; link ``i`` at its centre
in its own frame, frames as in :mod:`.arm`), and ``J_b_dot``: the kinematics every model
evaluation starts from, computed by the compiled :func:`.uvms_kernels.link_kinematics` (the
formulas are in its docstring). Units: SI.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import uvms_batch_kernels as K
from .kernel_arrays import kernel_array
from .uvms_dynamics import geometry
from .uvms_params import UVMSParams

Array = NDArray[np.float64]

__all__ = ["body_jacobians"]


def body_jacobians(params: UVMSParams, q: ArrayLike, q_dot: ArrayLike | None = None) -> tuple[Array, Array | None]:
    """Body-frame spatial-velocity Jacobians ``V_b = J_b(q) zeta`` and their derivatives.

    Returns ``J (..., 1 + n, 6, 6 + n)`` (body 0 the vehicle, ``[I6 0]``; body ``1 + i``
    link ``i`` at its centre in its own frame) and ``J_dot = sum_k dJ/dq_k q_dot_k`` (same
    shape, ``None`` without ``q_dot``). For link ``i`` with centre ``c_i`` and
    ``R_i^T`` (rows ``u_i, e_y, w_i``)::

        v_i = R_i^T (v + omega x c_i + dc_i/dq q_dot),   omega_i = R_i^T omega - theta_dot_i e_y.
    """
    q = np.asarray(q)
    n = params.n_links
    if q.ndim < 1 or q.shape[-1] != n:
        raise ValueError(f"q: expected last axis {n}, got shape {q.shape}")
    batch = q.shape[:-1]
    qs = kernel_array(q).reshape(-1, n)
    qds = np.zeros_like(qs) if q_dot is None else kernel_array(q_dot, q.shape).reshape(-1, n)
    shape = (qs.shape[0], 1 + n, 6, 6 + n)
    jac, jdot = np.empty(shape), np.empty(shape)
    K.jacobians_batch(qs, qds, geometry(params), jac, jdot)
    out_shape = (*batch, 1 + n, 6, 6 + n)
    return jac.reshape(out_shape), None if q_dot is None else jdot.reshape(out_shape)
