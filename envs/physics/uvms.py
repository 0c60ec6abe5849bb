"""Underwater vehicle-manipulator system (UVMS) of [B section 7]: the public namespace of its physics.

The UVMS physics lives in one module per concept (``DESIGN.md`` "Two systems, one structure"),
mirroring the multi-AUV side:

* :mod:`.uvms_params`: :class:`UVMSParams` (vehicle plus planar ``n``-link arm), the
  ellipsoid vehicle, the stacked per-body parameter vector ``theta``;
* :mod:`.uvms_state`: the state layout and its named view :class:`UVMSState`;
* :mod:`.arm`: arm kinematics, ``J_M``, pseudo-inverse and null-space projector
  [B 8]-[B 12], sub-task criteria [B 86], [B 87], [B 91];
* :mod:`.uvms_jacobians`: body-frame Jacobians of the vehicle and the links;
* :mod:`.uvms_dynamics`: the coupled model written once (``lhs``) and the regressor derived
  from it, mass matrix, forward dynamics;
* :mod:`.uvms_plant`: state derivative and RK4 step.

``from shoal.envs.physics import uvms as U`` gives all of them under one name.
"""

from __future__ import annotations

from .arm import (
    ArmKinematics,
    arm_jacobian,
    arm_jacobian_dot,
    arm_kinematics,
    end_effector_inertial,
    end_effector_position,
    joint_limit_criterion,
    joint_limit_gradient,
    joint_limit_hessian,
    manipulability,
    manipulability_gradient,
    null_space_projector,
    pseudo_inverse,
)
from .uvms_dynamics import coriolis_matrix, forward_dynamics, lhs, mass_matrix, regressor, regressor_blockdiag
from .uvms_jacobians import body_jacobians
from .uvms_params import UVMSParams, ellipsoid_vehicle, lamb_k_factors, theta_from_params, theta_size
from .uvms_plant import kinetic_energy, rk4_step, state_derivative
from .uvms_state import STATE_LAYOUT, UVMSState, generalized_velocity, make_state, state_size

__all__ = [
    "STATE_LAYOUT",
    "ArmKinematics",
    "UVMSParams",
    "UVMSState",
    "arm_jacobian",
    "arm_jacobian_dot",
    "arm_kinematics",
    "body_jacobians",
    "coriolis_matrix",
    "ellipsoid_vehicle",
    "end_effector_inertial",
    "end_effector_position",
    "forward_dynamics",
    "generalized_velocity",
    "joint_limit_criterion",
    "joint_limit_gradient",
    "joint_limit_hessian",
    "kinetic_energy",
    "lamb_k_factors",
    "lhs",
    "make_state",
    "manipulability",
    "manipulability_gradient",
    "mass_matrix",
    "null_space_projector",
    "pseudo_inverse",
    "regressor",
    "regressor_blockdiag",
    "rk4_step",
    "state_derivative",
    "state_size",
    "theta_from_params",
    "theta_size",
]
