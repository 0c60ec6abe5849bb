"""Rotations: skew matrices, unit quaternions and Euler angles, batched.

Conventions (``MATH.md`` section 1):

* Inertial frame NED (x north, y east, z down); body frame x forward, y starboard,
  z down.
* Unit quaternion ``e = [e0, e1, e2, e3]`` with the scalar part **first** [B 1].
  Rotation body -> inertial (Hamilton/Fossen convention, consistent with [B 4])::

      R(e) = I3 + 2 e0 S(e_v) + 2 S(e_v)^2,       e_v = [e1, e2, e3]

* Quaternion kinematics ``e_dot = 1/2 E(e) omega`` with
  ``E(e) = [-e_v^T; e0 I3 + S(e_v)]`` [B 4], so ``E^T E = I3``, ``E^T e = 0`` [B 5],
  and ``R_dot = R S(omega)`` with ``omega`` the body angular velocity.
* Euler angles ``[phi, theta, psi]`` (roll, pitch, yaw), ZYX: ``R = Rz(psi) Ry(theta) Rx(phi)``.

Every function takes arrays with arbitrary leading batch axes ``(...)``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

Array = NDArray[np.float64]


def skew(a: ArrayLike) -> Array:
    """Skew-symmetric matrix ``S(a)`` with ``S(a) b = a x b``; ``(..., 3) -> (..., 3, 3)``."""
    a = np.asarray(a, dtype=float)
    if a.ndim == 0 or a.shape[-1] != 3:
        raise ValueError(f"skew: expected vectors of shape (..., 3), got shape {a.shape}")
    out = np.zeros((*a.shape[:-1], 3, 3))
    out[..., 0, 1] = -a[..., 2]
    out[..., 0, 2] = a[..., 1]
    out[..., 1, 0] = a[..., 2]
    out[..., 1, 2] = -a[..., 0]
    out[..., 2, 0] = -a[..., 1]
    out[..., 2, 1] = a[..., 0]
    return out


def cross_cf(a: Array, b: Array) -> Array:
    """Cross product of component-first arrays ``(3, ...)``."""
    a0, a1, a2 = a[0], a[1], a[2]
    b0, b1, b2 = b[0], b[1], b[2]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[0] = a1 * b2 - a2 * b1
    out[1] = a2 * b0 - a0 * b2
    out[2] = a0 * b1 - a1 * b0
    return out


def cross(a: Array, b: Array) -> Array:
    """Cross product over the last axis, broadcasting (``np.cross`` without its axis
    handling, which costs more than the product for small batches)."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a1 * b2 - a2 * b1
    out[..., 1] = a2 * b0 - a0 * b2
    out[..., 2] = a0 * b1 - a1 * b0
    return out


def fill_rotation(w, x, y, z, out):
    """Write ``R(e)`` of the quaternion ``e = (w, x, y, z)`` (scalar first, unit) into ``out[i, j]`` and return it.

    ``R = I3 + 2 e0 S(e_v) + 2 S(e_v)^2`` entry by entry. The components may be arrays (``out``
    ``(3, 3, ...)``, as in :func:`rot_cf`) or floats (``out (3, 3)``; the compiled UVMS kernels
    use this function through numba): the one place the formula is written.
    """
    x2, y2, z2 = x + x, y + y, z + z
    xx, yy, zz = x * x2, y * y2, z * z2
    xy, xz, yz = x * y2, x * z2, y * z2
    wx, wy, wz = w * x2, w * y2, w * z2
    out[0, 0] = 1.0 - (yy + zz)
    out[0, 1] = xy - wz
    out[0, 2] = xz + wy
    out[1, 0] = xy + wz
    out[1, 1] = 1.0 - (xx + zz)
    out[1, 2] = yz - wx
    out[2, 0] = xz - wy
    out[2, 1] = yz + wx
    out[2, 2] = 1.0 - (xx + yy)
    return out


def rot_cf(e: Array) -> Array:
    """``R(e)`` for component-first quaternions ``(4, ...)`` -> ``(3, 3, ...)`` (:func:`fill_rotation`)."""
    w, x, y, z = e[0], e[1], e[2], e[3]
    return fill_rotation(w, x, y, z, np.empty((3, 3, *w.shape)))


def down_axis_cf(e: Array) -> Array:
    """Third row of ``R(e)`` (the NED down axis in the body frame), component-first."""
    return rot_cf(e)[2]


def matvec_cf(m: Array, v: Array) -> Array:
    """``m v`` for component-first ``m (3, 3, ...)`` and ``v (3, ...)``."""
    v0, v1, v2 = v[0], v[1], v[2]
    out = np.empty((3, *np.broadcast_shapes(m.shape[2:], v.shape[1:])))
    for i in range(3):
        out[i] = m[i, 0] * v0 + m[i, 1] * v1 + m[i, 2] * v2
    return out


def quat_derivative_cf(e: Array, omega: Array) -> Array:
    """``e_dot = 1/2 E(e) omega`` [B 4] for component-first ``e (4, ...)``, ``omega (3, ...)``."""
    w, x, y, z = e[0], e[1], e[2], e[3]
    p, q, r = 0.5 * omega[0], 0.5 * omega[1], 0.5 * omega[2]
    out = np.empty(np.broadcast_shapes(e.shape, (4, *omega.shape[1:])))
    out[0] = -(x * p + y * q + z * r)
    out[1] = w * p + y * r - z * q
    out[2] = w * q + z * p - x * r
    out[3] = w * r + x * q - y * p
    return out


def _last_to_first(a: ArrayLike) -> Array:
    return np.moveaxis(np.asarray(a, dtype=float), -1, 0)


def quat_to_rot(e: ArrayLike) -> Array:
    """Rotation matrix body -> inertial from a unit quaternion (scalar first); ``(...,4) -> (...,3,3)``."""
    e = np.asarray(e, dtype=float)
    if e.ndim == 0 or e.shape[-1] != 4:
        raise ValueError(f"quat_to_rot: expected quaternions of shape (..., 4), got shape {e.shape}")
    r = rot_cf(e.T)  # component-first with the batch axes reversed: (3, 3, *reversed batch)
    return r.transpose((*range(r.ndim - 1, 1, -1), 0, 1))


def gravity_direction_body(e: ArrayLike) -> Array:
    """Third row of ``R(e)``: the inertial down axis expressed in the body frame; ``(...,4)->(...,3)``.

    This is all the restoring forces ``g(eta)`` need (``VEHICLES.md``, standard formulas).
    """
    return np.moveaxis(down_axis_cf(_last_to_first(e)), 0, -1)


def rotate(e: Array, v: Array) -> Array:
    """``R(e) v``: a body-frame vector expressed in the inertial frame; ``(...,4),(...,3)->(...,3)``."""
    return (quat_to_rot(e) @ np.asarray(v, dtype=float)[..., None])[..., 0]


def rotate_inverse(e: Array, v: Array) -> Array:
    """``R(e)^T v``: an inertial vector expressed in the body frame."""
    return (np.asarray(v, dtype=float)[..., None, :] @ quat_to_rot(e))[..., 0, :]


def quat_derivative(e: Array, omega: Array) -> Array:
    """``e_dot = 1/2 E(e) omega`` [B 4]; ``(...,4),(...,3)->(...,4)``."""
    e, omega = np.asarray(e, dtype=float), np.asarray(omega, dtype=float)
    shape = np.broadcast_shapes(e.shape[:-1], omega.shape[:-1])
    e = np.broadcast_to(e, (*shape, 4))
    omega = np.broadcast_to(omega, (*shape, 3))
    return np.moveaxis(quat_derivative_cf(_last_to_first(e), _last_to_first(omega)), 0, -1)


def quat_rate_matrix(e: ArrayLike) -> Array:
    """``E(e) = [-e_v^T; e0 I3 + S(e_v)]`` of [B 4]; ``(...,4) -> (...,4,3)``."""
    e = np.asarray(e, dtype=float)
    out = np.empty((*e.shape[:-1], 4, 3))
    out[..., 0, :] = -e[..., 1:]
    out[..., 1:, :] = e[..., 0, None, None] * np.eye(3) + skew(e[..., 1:])
    return out


def quat_multiply(a: Array, b: Array) -> Array:
    """Hamilton product ``a * b`` (scalar first), so that ``R(a*b) = R(a) R(b)``."""
    a0, av = a[..., :1], a[..., 1:]
    b0, bv = b[..., :1], b[..., 1:]
    s = a0 * b0 - np.sum(av * bv, axis=-1, keepdims=True)
    v = a0 * bv + b0 * av + cross(av, bv)
    return np.concatenate((s, v), axis=-1)


def quat_conjugate(e: Array) -> Array:
    """Conjugate (inverse of a unit quaternion)."""
    return e * np.array([1.0, -1.0, -1.0, -1.0])


def quat_normalize(e: Array) -> Array:
    """Project onto the unit sphere (the renormalisation after each integration step)."""
    return e / np.linalg.norm(e, axis=-1, keepdims=True)


def euler_to_quat(euler: ArrayLike) -> Array:
    """ZYX Euler angles ``[phi, theta, psi]`` (rad) -> unit quaternion (scalar first)."""
    euler = np.asarray(euler, dtype=float)
    hp, ht, hs = 0.5 * euler[..., 0], 0.5 * euler[..., 1], 0.5 * euler[..., 2]
    cp, sp = np.cos(hp), np.sin(hp)
    ct, st = np.cos(ht), np.sin(ht)
    cs, ss = np.cos(hs), np.sin(hs)
    return np.stack(
        (
            cs * ct * cp + ss * st * sp,
            cs * ct * sp - ss * st * cp,
            cs * st * cp + ss * ct * sp,
            ss * ct * cp - cs * st * sp,
        ),
        axis=-1,
    )


def quat_to_euler(e: ArrayLike) -> Array:
    """Unit quaternion -> ZYX Euler angles ``[phi, theta, psi]`` (rad), ``theta`` in ``[-pi/2, pi/2]``."""
    return rot_to_euler(quat_to_rot(e))


def rot_to_euler(r: Array) -> Array:
    """Rotation matrices ``(..., 3, 3)`` -> ZYX Euler angles ``[phi, theta, psi]`` (rad)."""
    out = np.empty((*r.shape[:-2], 3))
    np.arctan2(r[..., 2, 1], r[..., 2, 2], out=out[..., 0])
    np.arcsin(np.minimum(np.maximum(r[..., 2, 0], -1.0), 1.0), out=out[..., 1])
    np.negative(out[..., 1], out=out[..., 1])
    np.arctan2(r[..., 1, 0], r[..., 0, 0], out=out[..., 2])
    return out


def euler_rate_matrix(euler: ArrayLike) -> Array:
    """``T_zyx(eta2)`` with ``eta2_dot = T omega`` [A 1] (``J2`` of MATH.md); singular at ``theta=±pi/2``."""
    euler = np.asarray(euler, dtype=float)
    sp, cp = np.sin(euler[..., 0]), np.cos(euler[..., 0])
    ct, tt = np.cos(euler[..., 1]), np.tan(euler[..., 1])
    out = np.zeros((*euler.shape[:-1], 3, 3))
    out[..., 0, 0] = 1.0
    out[..., 0, 1] = sp * tt
    out[..., 0, 2] = cp * tt
    out[..., 1, 1] = cp
    out[..., 1, 2] = -sp
    out[..., 2, 1] = sp / ct
    out[..., 2, 2] = cp / ct
    return out


def euler_rate_matrix_inverse(euler: ArrayLike) -> Array:
    """``T_zyx^-1`` with ``omega = T^-1 eta2_dot`` (regular everywhere)."""
    euler = np.asarray(euler, dtype=float)
    sp, cp = np.sin(euler[..., 0]), np.cos(euler[..., 0])
    st, ct = np.sin(euler[..., 1]), np.cos(euler[..., 1])
    out = np.zeros((*euler.shape[:-1], 3, 3))
    out[..., 0, 0] = 1.0
    out[..., 0, 2] = -st
    out[..., 1, 1] = cp
    out[..., 1, 2] = sp * ct
    out[..., 2, 1] = -sp
    out[..., 2, 2] = cp * ct
    return out


def euler_rate_matrix_inverse_dot(euler: ArrayLike, euler_dot: ArrayLike) -> Array:
    """Time derivative of ``T_zyx^-1`` along ``euler_dot`` (needed for ``d/dt J^-1`` in [A 23])."""
    euler = np.asarray(euler, dtype=float)
    euler_dot = np.asarray(euler_dot, dtype=float)
    sp, cp = np.sin(euler[..., 0]), np.cos(euler[..., 0])
    st, ct = np.sin(euler[..., 1]), np.cos(euler[..., 1])
    dp, dt = euler_dot[..., 0], euler_dot[..., 1]
    out = np.zeros((*euler.shape[:-1], 3, 3))
    out[..., 0, 2] = -ct * dt
    out[..., 1, 1] = -sp * dp
    out[..., 1, 2] = cp * ct * dp - sp * st * dt
    out[..., 2, 1] = -cp * dp
    out[..., 2, 2] = -sp * ct * dp - cp * st * dt
    return out
