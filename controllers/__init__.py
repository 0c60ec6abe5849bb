"""Analytic control laws (the papers' and classic ones). No RL imports here."""

from .adaptive_boundary import AdaptiveBoundaryController, lyapunov_value
from .base import Controller
from .classic import ComputedTorqueController, PDController
from .registry import CONTROLLERS, make_controller
from .uvms import UVMSSubRegionController

__all__ = [
    "CONTROLLERS",
    "AdaptiveBoundaryController",
    "ComputedTorqueController",
    "Controller",
    "PDController",
    "UVMSSubRegionController",
    "lyapunov_value",
    "make_controller",
]
