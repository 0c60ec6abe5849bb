"""Planar arm kinematics and the sub-task criteria of the UVMS (``MATH.md`` section 6).

Frames (vehicle frame: x forward, y starboard, z down; arm base at ``base_position``):
link ``i`` (0-based) has the cumulative angle ``theta_i = q_0 + ... + q_i``, axis
``u_i = [cos theta_i, 0, sin theta_i]`` and normal ``w_i = [-sin theta_i, 0, cos theta_i]``.
Its body frame is centred on the link's centre (centre of gravity and of buoyancy of a
uniform cylinder) with axes ``[u_i, e_y, w_i]``, i.e. the rotation ``R_i = R_y(-theta_i)``
relative to the vehicle; its angular velocity relative to the vehicle is
``-theta_dot_i e_y``. Joint ``i`` sits at ``o_i = base + L sum_{k<i} u_k``; the
end-effector is ``o_n``. Positive ``q`` turns the links from x towards z (down). The
reading ``MATH.md`` section 7 confirms: the printed ``q(0)`` puts the end-effector at the
circle centre ``(0.692, -0.052)`` m.

End-effector task: position in the vehicle's x-z plane, ``J_M`` is ``2 x n`` (rows x, z)
so a 3-link arm has one redundant degree of freedom (``task="position"``, default);
``task="pose"`` appends the planar orientation ``theta_{n-1}`` (row of ones, ``3 x n``).
Right pseudo-inverse ``J^+ = J^T (J J^T)^-1`` [B 12], null-space projector
``I - J^+ J`` [B 11]. Criteria with analytic gradients: manipulability ``det(J J^T)``
[B 91] and ``sqrt(det(J J^T))`` [B 86] (to maximise), joint-limit criterion ``H_jl``
[B 87] (to minimise).

Units: SI (m, rad). Every function is batched over leading axes.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike, NDArray

from . import arm_kernels as K
from .kernel_arrays import kernel_array
from .rotations import quat_to_rot
from .uvms_params import UVMSParams, UVMSState

Array = NDArray[np.float64]

__all__ = [
    "ArmKinematics",
    "arm_jacobian",
    "arm_jacobian_dot",
    "arm_kinematics",
    "end_effector_inertial",
    "end_effector_position",
    "joint_limit_criterion",
    "joint_limit_gradient",
    "joint_limit_hessian",
    "manipulability",
    "manipulability_gradient",
    "null_space_projector",
    "pseudo_inverse",
    "subtask_terms",
]


class ArmKinematics(NamedTuple):
    """Planar arm geometry in the vehicle frame (shapes for a batch ``(...)``)."""

    angles: Array  # (..., n) cumulative link angles theta_i (rad)
    axes: Array  # (..., n, 3) u_i
    normals: Array  # (..., n, 3) w_i = du_i/dtheta_i
    joints: Array  # (..., n + 1, 3) joint positions; joints[..., n, :] is the end-effector (m)
    centres: Array  # (..., n, 3) link centres (m)
    rotations: Array  # (..., n, 3, 3) link frame -> vehicle frame, columns [u_i, e_y, w_i]


def arm_kinematics(params: UVMSParams, q: ArrayLike) -> ArmKinematics:
    """Forward kinematics of the planar arm (see the module docstring)."""
    q = np.asarray(q, dtype=float)
    if q.shape[-1] != params.n_links:
        raise ValueError(f"q: expected last axis {params.n_links}, got shape {q.shape}")
    length = params.link_length
    th = np.cumsum(q, axis=-1)
    c, s = np.cos(th), np.sin(th)
    z = np.zeros_like(th)
    u = np.stack((c, z, s), axis=-1)
    w = np.stack((-s, z, c), axis=-1)
    base = np.asarray(params.base_position)
    steps = np.cumsum(length * u, axis=-2)
    joints = np.concatenate((np.broadcast_to(base, (*q.shape[:-1], 1, 3)), base + steps), axis=-2)
    centres = joints[..., :-1, :] + 0.5 * length * u
    ey = np.broadcast_to(np.array([0.0, 1.0, 0.0]), u.shape)
    rot = np.stack((u, ey, w), axis=-1)
    return ArmKinematics(th, u, w, joints, centres, rot)


def _rows(params: UVMSParams, q: ArrayLike, name: str = "q") -> tuple[Array, tuple[int, ...]]:
    """``q (..., n)`` as C-contiguous float64 rows ``(B, n)`` and the batch shape."""
    q = np.asarray(q, dtype=float)
    if q.ndim < 1 or q.shape[-1] != params.n_links:
        raise ValueError(f"{name}: expected last axis {params.n_links}, got shape {q.shape}")
    return kernel_array(q).reshape(-1, params.n_links), q.shape[:-1]


def end_effector_position(params: UVMSParams, q: ArrayLike) -> Array:
    """End-effector position in the vehicle frame ``(..., 3)`` (m): ``base + L sum_i u_i``
    (:func:`.arm_kernels.end_effector_xz`)."""
    rows, batch = _rows(params, q)
    out = np.empty((rows.shape[0], 3))
    K.end_effector_batch(rows, float(params.link_length), kernel_array(params.base_position), out)
    return out.reshape(*batch, 3)


def end_effector_inertial(params: UVMSParams, state: Array) -> Array:
    """End-effector position in NED ``p_v + R(e) p_ee`` ``(..., 3)`` (m)."""
    s = UVMSState.of(params, state)
    return s.position + (quat_to_rot(s.quaternion) @ end_effector_position(params, s.q)[..., None])[..., 0]


_TASK_ROWS = {"position": 2, "pose": 3}


def _check_task(task: str) -> int:
    if task not in _TASK_ROWS:
        raise ValueError(f"task: expected one of {tuple(_TASK_ROWS)}, got {task!r}")
    return _TASK_ROWS[task]


def _jacobians(params: UVMSParams, q: ArrayLike, q_dot: ArrayLike | None, task: str) -> tuple[Array, Array]:
    rows = _check_task(task)
    qs, batch = _rows(params, q)
    qds = qs if q_dot is None else _rows(params, np.broadcast_to(np.asarray(q_dot, dtype=float), (*batch, qs.shape[1])),
                                         "q_dot")[0]  # fmt: skip
    n = qs.shape[1]
    jac, jd = np.empty((qs.shape[0], 2, n)), np.zeros((qs.shape[0], 2, n))
    K.task_jacobian_batch(qs, qds, float(params.link_length), q_dot is not None, jac, jd)
    jac, jd = jac.reshape(*batch, 2, n), jd.reshape(*batch, 2, n)
    if rows == 3:  # planar orientation theta_{n-1}: a row of ones, constant
        jac = np.concatenate((jac, np.ones_like(jac[..., :1, :])), axis=-2)
        jd = np.concatenate((jd, np.zeros_like(jd[..., :1, :])), axis=-2)
    return jac, jd


def arm_jacobian(params: UVMSParams, q: ArrayLike, task: str = "position") -> Array:
    """``J_M(q)`` ``(..., m, n)`` [B 8]-[B 10] of the task in the vehicle frame
    (:func:`.arm_kernels.task_jacobian`).

    ``task="position"``: rows ``(x, z)`` of the end-effector in the vehicle's x-z plane
    (``m = 2``); column ``j`` is ``L sum_{k >= j} w_k`` restricted to (x, z).
    ``task="pose"``: plus the planar orientation ``theta_{n-1}`` (a row of ones, ``m = 3``).
    """
    return _jacobians(params, q, None, task)[0]


def arm_jacobian_dot(params: UVMSParams, q: ArrayLike, q_dot: ArrayLike, task: str = "position") -> Array:
    """``J_M_dot = sum_k dJ_M/dq_k q_dot_k`` ``(..., m, n)`` (:func:`.arm_kernels.task_jacobian_dot`).

    Column ``j``: ``-L sum_{k >= j} theta_dot_k [cos theta_k, sin theta_k]`` (orientation row 0).
    """
    return _jacobians(params, q, q_dot, task)[1]


def pseudo_inverse(jac: ArrayLike) -> Array:
    """Right pseudo-inverse ``J^+ = J^T (J J^T)^-1`` [B 12] ``(..., n, m)`` (full row rank needed)."""
    jac = np.asarray(jac, dtype=float)
    jt = np.swapaxes(jac, -1, -2)
    try:
        return jt @ np.linalg.inv(jac @ jt)
    except np.linalg.LinAlgError:  # a singular arm, e.g. a straight one
        raise ValueError("pseudo_inverse: J J^T is singular; [B 12] needs J of full row rank (a singular arm "
                         "configuration, e.g. a straight arm)") from None


def null_space_projector(jac: ArrayLike) -> Array:
    """``I - J^+ J`` [B 11] ``(..., n, n)``: symmetric, idempotent, ``J (I - J^+ J) = 0``."""
    jac = np.asarray(jac, dtype=float)
    n = jac.shape[-1]
    return np.eye(n) - pseudo_inverse(jac) @ jac


def manipulability(params: UVMSParams, q: ArrayLike, sqrt: bool = False, task: str = "position") -> Array:
    """``det(J_M J_M^T)`` [B 91], or ``sqrt(det(J J^T))`` [B 86] with ``sqrt=True``; ``(...)``."""
    jac = arm_jacobian(params, q, task)
    det = np.linalg.det(jac @ np.swapaxes(jac, -1, -2))
    return np.sqrt(np.maximum(det, 0.0)) if sqrt else det


def manipulability_gradient(params: UVMSParams, q: ArrayLike, sqrt: bool = False) -> Array:
    """Analytic ``dH/dq`` ``(..., n)`` of :func:`manipulability` for the position task
    (:func:`.arm_kernels.manipulability_gradient`):
    ``d det(A)/dq_k = 2 det(A) tr(A^-1 dJ/dq_k J^T)`` with ``A = J J^T``; the square-root
    form divides by ``2 sqrt(det A)``.
    """
    return subtask_terms(params, q, np.zeros_like(np.asarray(q, dtype=float)), 1.0, 0.0, sqrt)[0]


def subtask_terms(
    params: UVMSParams,
    q: ArrayLike,
    q_dot: ArrayLike,
    manipulability_weight: float,
    joint_limit_weight: float,
    sqrt: bool = False,
    q_min: ArrayLike = -np.inf,
    q_max: ArrayLike = np.inf,
    c: ArrayLike = 1.0,
    k: float = 1.0,
) -> tuple[Array, Array]:
    """``(k grad H, k (d^2 H/dq^2) q_dot)`` ``(..., n)`` for ``H = a_man H_man - a_jl H_jl`` [B 13],
    [B 85]-[B 87], [B 91] (:func:`.arm_kernels.subtask_velocity`, the function the compiled law calls)."""
    qs, batch = _rows(params, q)
    qds = _rows(params, np.broadcast_to(np.asarray(q_dot, dtype=float), (*batch, qs.shape[1])), "q_dot")[0]
    n = qs.shape[1]
    lims = [kernel_array(v, (n,)) for v in (q_min, q_max, c)]
    if joint_limit_weight > 0:
        _limits(qs, *lims)
    z, z_dot = np.empty_like(qs), np.empty_like(qs)
    K.subtask_batch(qs, qds, float(params.link_length), float(manipulability_weight), float(joint_limit_weight),
                    bool(sqrt), *lims, float(k), z, z_dot)  # fmt: skip
    return z.reshape(*batch, n), z_dot.reshape(*batch, n)


def _limits(q: Array, q_min: ArrayLike, q_max: ArrayLike, c: ArrayLike) -> tuple[Array, Array, Array]:
    q_min = np.broadcast_to(np.asarray(q_min, dtype=float), q.shape)
    q_max = np.broadcast_to(np.asarray(q_max, dtype=float), q.shape)
    c = np.broadcast_to(np.asarray(c, dtype=float), q.shape)
    if np.any(q_max <= q_min):
        raise ValueError("joint limits: need q_max > q_min")
    if np.any(c <= 0):
        raise ValueError("joint limits: weights C must be positive")
    return q_min, q_max, c


def joint_limit_criterion(q: ArrayLike, q_min: ArrayLike, q_max: ArrayLike, c: ArrayLike = 1.0) -> Array:
    """``H_jl = sum_i (1/4)(q_max,i - q_min,i)^2 / (C_i (q_max,i - q_i)(q_i - q_min,i))`` [B 87].

    Each term equals ``1 / C_i`` at mid-range and tends to infinity at a limit (outside the
    limits the formula is negative: the criterion is only meaningful inside them). To be
    **minimised** (``MATH.md`` section 6).
    """
    q = np.asarray(q, dtype=float)
    q_min, q_max, c = _limits(q, q_min, q_max, c)
    g = (q_max - q) * (q - q_min)
    return np.sum(0.25 * (q_max - q_min) ** 2 / (c * g), axis=-1)


def joint_limit_gradient(q: ArrayLike, q_min: ArrayLike, q_max: ArrayLike, c: ArrayLike = 1.0) -> Array:
    """``dH_jl/dq_i = (1/4)(q_max - q_min)^2 (2 q_i - q_max - q_min) / (C_i g_i^2)``, with
    ``g_i = (q_max - q_i)(q_i - q_min)`` (:func:`.arm_kernels.joint_limit_gradient_hessian`)."""
    return _joint_limit(q, q_min, q_max, c)[0]


def joint_limit_hessian(q: ArrayLike, q_min: ArrayLike, q_max: ArrayLike, c: ArrayLike = 1.0) -> Array:
    """Diagonal of the Hessian of :func:`joint_limit_criterion` ``(..., n)``: ``k (2/g^2 + 2 g'^2/g^3)``."""
    return _joint_limit(q, q_min, q_max, c)[1]


def _joint_limit(q: ArrayLike, q_min: ArrayLike, q_max: ArrayLike, c: ArrayLike) -> tuple[Array, Array]:
    q = np.asarray(q, dtype=float)
    n = q.shape[-1]
    q_min, q_max, c = (kernel_array(v, (n,)) for v in (q_min, q_max, c))
    _limits(q, q_min, q_max, c)
    rows = kernel_array(q).reshape(-1, n)
    grad, hess = np.empty_like(rows), np.empty_like(rows)
    K.joint_limit_batch(rows, q_min, q_max, c, grad, hess)
    return grad.reshape(q.shape), hess.reshape(q.shape)
