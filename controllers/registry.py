"""Controllers by name, built for a scenario (used by envs' residual option and shoal-eval)."""

from __future__ import annotations

from collections.abc import Callable

from shoal.envs.physics.params import VehicleParams, get_vehicle
from shoal.envs.tasks.scenarios import Scenario

from .adaptive_boundary import AdaptiveBoundaryController
from .base import Controller
from .classic import ComputedTorqueController, PDController


def _adaptive(scenario: Scenario, nominal: VehicleParams) -> Controller:
    return AdaptiveBoundaryController.from_scenario(scenario, nominal)


def _pd(scenario: Scenario, nominal: VehicleParams) -> Controller:
    return PDController(nominal, scenario.slots)


def _oracle(scenario: Scenario, nominal: VehicleParams) -> Controller:
    # The oracle always gets the plant's true parameters, whatever the nominal model.
    return ComputedTorqueController(get_vehicle(scenario.vehicle), scenario.slots)


#: ``name -> factory(scenario, nominal) -> Controller``. The oracle ignores the nominal
#: model and uses the plant's true parameters.
CONTROLLERS: dict[str, Callable[[Scenario, VehicleParams], Controller]] = {
    "adaptive": _adaptive,
    "pd": _pd,
    "oracle": _oracle,
}


def make_controller(
    name: str, scenario: Scenario, nominal: VehicleParams | None = None
) -> Controller:
    """Build a registered controller for ``scenario``; unknown names list the known ones."""
    try:
        factory = CONTROLLERS[name]
    except KeyError:
        raise ValueError(f"unknown controller {name!r}; known: {sorted(CONTROLLERS)}") from None
    if not isinstance(scenario, Scenario):  # a UVMSScenario has its own law
        raise ValueError(f"make_controller: expected a multi-AUV Scenario, got {type(scenario).__name__}; the UVMS "
                         "law is UVMSSubRegionController.from_scenario(scenario)")  # fmt: skip
    return factory(scenario, nominal or get_vehicle(scenario.vehicle))
