"""The UVMS sub-region task as plain data: desired signals, gains, null-space sub-task [B section 7].

What a UVMS scenario (:mod:`shoal.envs.tasks.uvms_scenarios`) hands to its controller
(:class:`shoal.controllers.uvms.UVMSSubRegionController`, built by its ``from_scenario``):

* :class:`UVMSReference`: the desired signals at time ``t`` (NED / vehicle frame);
* :class:`UVMSGains`: ``Kp``, ``K_r`` of [B 30] and the unprinted ``lambda``, ``k``,
  ``Gamma^-1`` [choice]; :data:`PAPER_GAINS_SIM`, :data:`PAPER_GAINS_ROBUST`;
* :class:`SubTask`: the criterion ``H`` climbed in the null space [B 13], [B 85]-[B 87], [B 91].

Units: SI (m, rad, s, N, N m).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import numpy as np
from numpy.typing import NDArray

from shoal.envs.physics import arm
from shoal.envs.physics.uvms_params import UVMSParams

Array = NDArray[np.float64]

__all__ = ["PAPER_GAINS_ROBUST", "PAPER_GAINS_SIM", "SubTask", "UVMSGains", "UVMSReference"]


class UVMSReference(NamedTuple):
    """Desired signals at time ``t`` (batch ``(...)``).

    ``p_v, p_v_dot, p_v_ddot (..., 3)``: vehicle sub-region reference point (NED, m);
    ``e_v (..., 4)``: desired vehicle attitude quaternion; ``w_v, w_v_dot (..., 3)``: desired
    angular velocity and acceleration (desired body frame, rad/s); ``p_m, p_m_dot, p_m_ddot
    (..., 3)``: end-effector sub-region reference point in the vehicle frame (m; only x, z used).
    """

    p_v: Array
    p_v_dot: Array
    p_v_ddot: Array
    e_v: Array
    w_v: Array
    w_v_dot: Array
    p_m: Array
    p_m_dot: Array
    p_m_ddot: Array


def _vec(owner: str, name: str, x: Any, size: int | None = None, positive: bool = False) -> Array:
    a = np.atleast_1d(np.asarray(x, dtype=float)).copy()
    if size is not None and a.shape != (size,):
        raise ValueError(f"{owner}.{name}: expected {size} values, got {x!r}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{owner}.{name}: must be finite, got {x!r}")
    if positive and np.any(a <= 0):
        raise ValueError(f"{owner}.{name}: must be positive, got {x!r}")
    if not positive and np.any(a < 0):
        raise ValueError(f"{owner}.{name}: must be non-negative, got {x!r}")
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class UVMSGains:
    """Gains of [B 30] (``Kp``, ``Kr``, the paper's), plus the unprinted ones [choice].

    Attributes:
        kp: ``Kp`` diagonal, 9 entries ``[k_v1 (3), k_v2 (3), k_m1 (3)]`` (see module docstring).
        kr: ``K_r`` diagonal, ``6 + n`` entries.
        lambda_v1: ``lambda_v1`` of [B 21] (1/s) [choice 1.0].
        lambda_v2: ``lambda_v2`` of [B 25] (1/s) [choice 1.0].
        lambda_m1: ``lambda_m1`` of [B 22] (1/s) [choice 1.0].
        k_sub: ``k`` of ``z = k grad H`` [B 13] [choice 1.0].
        gamma_inv: ``Gamma^-1`` of [B 31], scalar or per-parameter [choice 0.0: no adaptation].
    """

    kp: tuple[float, ...] = (208.0, 208.0, 208.0, 33.0, 99.0, 99.0, 42.5, 42.5, 42.5)
    kr: tuple[float, ...] = (100.0, 100.0, 100.0, 30.0, 90.0, 90.0, 85.0, 85.0, 85.0)
    lambda_v1: float = 1.0
    lambda_v2: float = 1.0
    lambda_m1: float = 1.0
    k_sub: float = 1.0
    gamma_inv: Any = 0.0

    def __post_init__(self) -> None:
        o = "UVMSGains"
        object.__setattr__(self, "kp", tuple(_vec(o, "kp", self.kp, 9, positive=True)))
        object.__setattr__(self, "kr", tuple(_vec(o, "kr", self.kr, None, positive=True)))
        for name in ("lambda_v1", "lambda_v2", "lambda_m1"):
            object.__setattr__(self, name, float(_vec(o, name, getattr(self, name), 1, positive=True)[0]))
        object.__setattr__(self, "k_sub", float(_vec(o, "k_sub", self.k_sub, 1)[0]))
        object.__setattr__(self, "gamma_inv", _vec(o, "gamma_inv", self.gamma_inv))


#: The UVMS laws: ``"adaptive"`` [B 30]-[B 31] and ``"robust"`` [B 49]-[B 56]; and their regressors:
#: the paper's block-diagonal one [B 89] and the exact coupled one.
UVMS_LAWS = ("adaptive", "robust")
UVMS_REGRESSORS = ("blockdiag", "coupled")

#: Gains of simulations 1 and 2 [B section 7].
PAPER_GAINS_SIM = UVMSGains()
#: Gains of the robust simulation [B section 7].
PAPER_GAINS_ROBUST = UVMSGains(
    kp=(200.0, 200.0, 200.0, 40.0, 90.0, 90.0, 55.0, 55.0, 55.0),
    kr=(2.0, 2.0, 2.0, 1.33, 1.0, 1.0, 0.64, 0.64, 0.64),
)


@dataclass(frozen=True)
class SubTask:
    """Null-space criterion ``H = a_man H_man - a_jl H_jl`` climbed by ``z = k grad H`` [B 13], [B 85].

    ``H_man`` is ``det(J J^T)`` [B 91] (``sqrt_manipulability=False``) or
    ``sqrt(det(J J^T))`` [B 86]; ``H_jl`` the joint-limit criterion [B 87], entered with a
    minus sign because it is to be minimised (``MATH.md`` section 6: the paper's
    ``0.5 det + 0.5 H_jl`` [B 99] read as "climb the first, descend the second").
    ``SubTask()`` (both weights 0) is the "no sub-task" case (``z = 0``).
    """

    manipulability_weight: float = 0.0
    joint_limit_weight: float = 0.0
    sqrt_manipulability: bool = False
    q_min: float | tuple[float, ...] = -2.10
    q_max: float | tuple[float, ...] = 2.10
    c: float | tuple[float, ...] = 1.0

    def __post_init__(self) -> None:
        for name in ("manipulability_weight", "joint_limit_weight"):
            v = float(getattr(self, name))
            if not np.isfinite(v) or v < 0:
                raise ValueError(f"SubTask.{name}: must be finite and >= 0, got {v}")
            object.__setattr__(self, name, v)
        if np.any(np.asarray(self.q_max, dtype=float) <= np.asarray(self.q_min, dtype=float)):
            raise ValueError("SubTask.q_max: must exceed q_min")
        if np.any(np.asarray(self.c, dtype=float) <= 0):
            raise ValueError("SubTask.c: weights must be positive")

    @property
    def active(self) -> bool:
        return self.manipulability_weight > 0 or self.joint_limit_weight > 0

    def value(self, params: UVMSParams, q: Array) -> Array:
        """``H(q)`` ``(...)`` (the signed combination that is climbed)."""
        h = np.zeros(q.shape[:-1])
        if self.manipulability_weight > 0:
            h = h + self.manipulability_weight * arm.manipulability(params, q, self.sqrt_manipulability)
        if self.joint_limit_weight > 0:
            h = h - self.joint_limit_weight * arm.joint_limit_criterion(q, self.q_min, self.q_max, self.c)
        return h

    def gradient_and_hessian_times(self, params: UVMSParams, q: Array, q_dot: Array) -> tuple[Array, Array]:
        """``(grad H, (d^2 H / dq^2) q_dot)`` ``(..., n)``: the manipulability part analytic, its Hessian
        by a central difference of the analytic gradient along ``q_dot``, the joint-limit part analytic
        (:func:`shoal.envs.physics.arm.subtask_terms`, the function the compiled law calls)."""
        return arm.subtask_terms(params, q, q_dot, self.manipulability_weight, self.joint_limit_weight,
                                 self.sqrt_manipulability, self.q_min, self.q_max, self.c)  # fmt: skip

    def gradient(self, params: UVMSParams, q: Array) -> Array:
        """``grad H`` ``(..., n)``."""
        return self.gradient_and_hessian_times(params, q, np.zeros_like(np.asarray(q, dtype=float)))[0]

    def hessian_times(self, params: UVMSParams, q: Array, q_dot: Array) -> Array:
        """``(d^2 H / dq^2) q_dot`` ``(..., n)``."""
        return self.gradient_and_hessian_times(params, q, q_dot)[1]
