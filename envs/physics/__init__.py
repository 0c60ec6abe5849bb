"""Pure-numpy vehicle physics: rotations, parameters, the linear-in-parameters model,
RK4 integration, ocean currents and thrusters. No gymnasium import here."""

from .current import ConstantCurrent, Current, GaussMarkovCurrent, SinusoidalCurrent, SumCurrent
from .dynamics import (
    PAPER_THETA_SIZE,
    THETA_LAYOUT,
    THETA_SIZE,
    ModelTerms,
    coriolis_matrix,
    lhs,
    regressor,
    regressor_terms,
    unpack_theta,
)
from .integrator import (
    acceleration,
    kinetic_energy,
    mechanical_energy,
    potential_energy,
    rk4_step,
    state_derivative,
    step,
)
from .params import (
    VEHICLE_MODELS,
    VehicleParams,
    bluerov2_heavy,
    get_vehicle,
    odin,
    remus100,
    rexrov,
)
from .state import VehicleState
from .thrusters import ThrusterFault, ThrusterLayout

__all__ = [
    "PAPER_THETA_SIZE",
    "THETA_LAYOUT",
    "THETA_SIZE",
    "VEHICLE_MODELS",
    "ConstantCurrent",
    "Current",
    "GaussMarkovCurrent",
    "ModelTerms",
    "SinusoidalCurrent",
    "SumCurrent",
    "ThrusterFault",
    "ThrusterLayout",
    "VehicleParams",
    "VehicleState",
    "acceleration",
    "bluerov2_heavy",
    "coriolis_matrix",
    "get_vehicle",
    "kinetic_energy",
    "lhs",
    "mechanical_energy",
    "odin",
    "potential_energy",
    "regressor",
    "regressor_terms",
    "remus100",
    "rexrov",
    "rk4_step",
    "state_derivative",
    "step",
    "unpack_theta",
]
