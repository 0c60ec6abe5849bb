"""Potentials on regions: boundaries, edge slots, union, intersection, attitude, scaling.

Every ``potential(d)`` returns ``(P, grad, hess)``: the potential ``(...)``, its
gradient ``dP/dd`` ``(..., 3)`` and Hessian ``(..., 3, 3)`` with respect to the offset
``d`` (m, NED frame, ``d = eta1 - eta_d1(t)`` [A 4]); the union and the slots take
``d`` of shape ``(..., N, 3)`` with the vehicle axis second to last. Potentials have
units of gain times (region-function units)^2; with normalized regions that is
gain times m^2. The Hessian is what ``Delta_xi_dot`` [A 23] needs:
``d/dt grad = hess (eta1_dot - eta_d1_dot)`` (plus the explicit time term of a
scaled potential, :class:`ScaledPotential`).

The squared hinge ``k/2 max(0, f)^2`` is ``C^1``: its Hessian
``k [1_{f > 0} grad f grad f^T + max(0, f) hess f]`` jumps where ``f = 0``.
"""

from __future__ import annotations

from .attitude import AttitudeRegion, wrap_angle
from .boundaries import Boundary, EdgeSlots
from .hinges import squared_hinge
from .scaling import ConstantScale, ScaledEvaluation, ScaledPotential, SmoothScale, scaled
from .unions import IntersectionPotential, UnionPotential

__all__ = [
    "AttitudeRegion",
    "Boundary",
    "ConstantScale",
    "EdgeSlots",
    "IntersectionPotential",
    "ScaledEvaluation",
    "ScaledPotential",
    "SmoothScale",
    "UnionPotential",
    "scaled",
    "squared_hinge",
    "wrap_angle",
]

