"""One set of input validators (``shoal.envs.physics.validation``), used by every layer:
the same message for the same defect, raised before any work is done."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from shoal.envs.physics import ThrusterLayout, odin
from shoal.envs.physics.validation import finite_array, non_negative_number, positive_number, real_number
from shoal.envs.tasks.regions import Box, Sphere
from shoal.envs.union_boundary_v0 import parallel_env


@pytest.mark.parametrize("bad", ["x", None, True, float("nan"), float("inf")])
def test_real_number_rejects_non_numbers(bad):
    with pytest.raises(ValueError, match=r"^Owner\.field: must be"):
        real_number("Owner", "field", bad)


def test_sign_checks_and_arrays():
    assert positive_number("O", "f", "2.5") == 2.5 and non_negative_number("O", "f", 0) == 0.0
    with pytest.raises(ValueError, match=r"O\.f: must be finite and > 0, got 0"):
        positive_number("O", "f", 0)
    with pytest.raises(ValueError, match=r"O\.f: must be finite and >= 0, got -1"):
        non_negative_number("O", "f", -1)
    a = finite_array("O", "a", [[1, 2]], (1, None), readonly=True)
    assert a.shape == (1, 2) and not a.flags.writeable
    with pytest.raises(ValueError, match=r"O\.a: expected shape \(3\), got \(2,\)"):
        finite_array("O", "a", [1, 2], (3,))
    with pytest.raises(ValueError, match=r"O\.a: contains non-finite values"):
        finite_array("O", "a", [1, np.nan], (2,))


@pytest.mark.parametrize(
    ("build", "message"),
    [
        (lambda: dataclasses.replace(odin(), mass=-1.0), r"VehicleParams\.mass: must be finite and > 0"),
        (lambda: dataclasses.replace(odin(), r_g=(0, 0, np.nan)), r"VehicleParams\.r_g: contains non-finite"),
        (lambda: ThrusterLayout(np.full((6, 2), np.nan), (1.0, 1.0)), r"ThrusterLayout\.allocation: contains"),
        (lambda: Sphere(radius=-1.0), r"Sphere\.radius: must be finite and > 0"),
        (lambda: Box(half_widths=(1.0, 1.0)), r"Box\.half_widths: expected shape \(3\)"),
        (lambda: parallel_env(p0=-1.0), r"^p0: must be finite and > 0"),
        (lambda: parallel_env(effort_weight=float("nan")), r"^effort_weight: must be finite"),
    ],
    ids=["params-scalar", "params-array", "thrusters", "region-scalar", "region-array", "env-p0", "env-weight"],
)
def test_every_layer_uses_the_shared_messages(build, message):
    with pytest.raises(ValueError, match=message):
        build()
