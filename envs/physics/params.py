"""Vehicle parameters and models (public names of :mod:`.vehicle_params` and
:mod:`.vehicle_models`).

:class:`VehicleParams` is the frozen, validated dataclass; ``odin()``, ``bluerov2_heavy()``,
``remus100()``, ``rexrov()`` and :func:`get_vehicle` build the models of ``VEHICLES.md``.
Units: SI throughout (kg, m, s, N, N m). Body frame: x forward, y starboard, z down,
origin at the vehicle's reference point (the centre of gravity need not coincide).

The parameter vector ``theta`` in which the dynamics are linear ([A 3], [B 15]) is
laid out in :mod:`shoal.envs.physics.dynamics` (``THETA_LAYOUT``).
"""

from __future__ import annotations

from .vehicle_models import VEHICLE_MODELS, bluerov2_heavy, get_vehicle, odin, remus100, rexrov
from .vehicle_params import GRAVITY, SEAWATER_DENSITY, VehicleParams

__all__ = [
    "GRAVITY",
    "SEAWATER_DENSITY",
    "VEHICLE_MODELS",
    "VehicleParams",
    "bluerov2_heavy",
    "get_vehicle",
    "odin",
    "remus100",
    "rexrov",
]
