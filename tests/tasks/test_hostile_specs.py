"""Hostile values in the programmatic scenario, region-spec and controller APIs: a clear
``ValueError`` naming the field when the object is built, never a value read character by
character, silently dropped, or first failing (or NaN) when the world runs."""

from __future__ import annotations

import json

import numpy as np
import pytest

from shoal.controllers import ComputedTorqueController
from shoal.controllers.uvms import UVMSSubRegionController
from shoal.envs.physics import odin
from shoal.envs.physics.validation import finite_array, real_number
from shoal.envs.tasks.obstacles import ObstacleSpec
from shoal.envs.tasks.scenario_spec import BoundarySpec, Scenario
from shoal.envs.tasks.scenarios import get_scenario


def _with_boundary(boundary: dict) -> dict:
    data = json.loads(get_scenario("ismail2012").to_json())
    data["boundaries"] = [boundary]
    return data


@pytest.mark.parametrize(
    ("boundary", "message"),
    [
        ({"shape": "sphere", "size": "12", "thickness": 0.05}, r"boundary\.size: expected tuple"),  # not radius 1
        ({"shape": "sphere", "size": [0.5, 0.7], "thickness": 0.05}, "a sphere takes one radius"),  # 0.7 dropped
        ({"shape": "ellipsoid", "size": [0.5, 0.7], "thickness": 0.05}, "an ellipsoid takes three semi-axes"),
        ({"shape": "sphere", "size": [], "thickness": 0.05}, "a sphere takes one radius"),
        ({"shape": "cube", "size": [1.0], "thickness": 0.05}, r"boundary\.shape: expected one of"),
        ({"shape": "sphere", "size": [-1.0], "thickness": 0.05}, "radius: must be finite and > 0"),
        ({"shape": "sphere", "size": [0.5], "thickness": 2.0}, r"thickness must be in \[0, 1\)"),
        ({"shape": "sphere", "size": [0.5], "thickness": True}, r"boundary\.thickness: expected float"),
        ({"shape": "sphere", "size": [0.5], "thickness": 0.05, "center": [0, 0, "1"]}, r"boundary\.center"),
        ({"shape": "sphere", "size": [10**400], "thickness": 0.05}, r"boundary\.size: expected tuple"),
    ],
)
def test_a_bad_boundary_is_refused_when_the_scenario_is_built(boundary, message) -> None:
    with pytest.raises(ValueError, match=r"^scenario\.boundaries\[0\]: .*" + message):
        Scenario.from_dict(_with_boundary(boundary))


def test_a_boundary_given_with_lists_is_the_one_given_with_tuples() -> None:
    listed = BoundarySpec("ellipsoid", [0.5, 0.6, 0.7], 0.05, [0, 0, 1.0])
    assert listed == BoundarySpec("ellipsoid", (0.5, 0.6, 0.7), 0.05, (0, 0, 1.0))
    sc = Scenario.from_dict(_with_boundary({"shape": "sphere", "size": [12], "thickness": 0.05}))
    assert sc.build_task().union.boundaries[0].outer.radius == pytest.approx(12.025)


def test_obstacles_take_real_numbers_only() -> None:
    assert ObstacleSpec("sphere", 1.0, [0, 0, 5]).center == (0, 0, 5)
    bad = ((dict(radius=True), "radius"), (dict(radius="1"), "radius"), (dict(center=(0, 0, np.nan)), "center"))
    for kw, field in bad:
        with pytest.raises(ValueError, match=rf"^obstacle\.{field}: "):
            ObstacleSpec(**{"shape": "sphere", "radius": 1.0, "center": (0, 0, 0), **kw})


def test_two_vehicles_may_not_share_a_slot() -> None:  # MATH.md section 3: a slot of its own each
    with pytest.raises(ValueError, match=r"scenario\.slots: two vehicles share a slot"):
        get_scenario("ismail2012", slots=[[0.0, 0.0, 0.5]] * 4)


def test_integers_beyond_the_float_range_are_value_errors_naming_the_field() -> None:
    with pytest.raises(ValueError, match=r"^scenario\.dt: "):
        get_scenario("ismail2012", dt=10**400)
    with pytest.raises(ValueError, match=r"^o\.n: must be finite, got an integer of 401 digits$"):
        real_number("o", "n", 10**400)
    with pytest.raises(ValueError, match=r"^o\.n: contains non-finite values"):
        finite_array("o", "n", [1.0, 10**400], (2,))
    with pytest.raises(ValueError, match=r"^--set duration: must be finite"):
        get_scenario("uvms-sim1", duration=10**400)


@pytest.mark.parametrize("bad", ["1", b"1", True, ["1", "2"], [True, False], [[1.0], [2.0, 3.0]]])
def test_numbers_are_not_parsed_from_strings_or_booleans(bad) -> None:
    with pytest.raises(ValueError, match=r"^o\.n: must be a (real number|numeric array)"):
        if isinstance(bad, list):
            finite_array("o", "n", bad, (None,))
        else:
            real_number("o", "n", bad)


def test_uvms_set_values_are_still_parsed_from_strings() -> None:
    assert get_scenario("uvms-robust", rho="5").controller_overrides["rho"] == 5.0
    with pytest.raises(ValueError, match=r"^--set rho: cannot parse 'abc' \(a number\)$"):
        get_scenario("uvms-robust", rho="abc")


@pytest.mark.parametrize(
    ("override", "message"),
    [
        (dict(q0=(np.nan, 0.0, 0.0)), r"q0: contains non-finite values"),
        (dict(q0=(0.5, -1.0)), r"q0: expected shape \(3\)"),
        (dict(p0=(1.0, 2.0)), r"p0: expected shape \(3\)"),
        (dict(p0="abc"), r"p0: must be a numeric array"),
        (dict(attitude0=(0.0, 0.0, 0.0, 0.0)), r"attitude0: expected a unit quaternion"),
        (dict(attitude_d=(5.0, 0.0, 0.0, 0.0)), r"attitude_d: expected a unit quaternion"),
        (dict(law="bogus"), r"law: expected one of \('adaptive', 'robust'\)"),
        (dict(regressor="exact"), r"regressor: expected one of"),
        (dict(params=None), r"params: expected UVMSParams, got NoneType"),
    ],
)
def test_a_built_uvms_scenario_checks_its_overrides(override, message) -> None:
    with pytest.raises(ValueError, match=r"^UVMSScenario\." + message):
        get_scenario(get_scenario("uvms-sim1"), **override)


def test_uvms_start_fields_are_plain_floats() -> None:
    sc = get_scenario("uvms-sim1")
    assert all(type(v) is float for v in (*sc.p0, *sc.q0, *sc.attitude0, *sc.attitude_d))


@pytest.mark.parametrize("tau_max", [-5.0, np.nan, 0.0, np.full(9, -1.0), np.ones(3), np.ones((2, 9)), "5"])
def test_the_uvms_law_refuses_a_bad_force_bound(tau_max) -> None:
    sc = get_scenario("uvms-sim1")
    with pytest.raises(ValueError, match=r"^UVMSSubRegionController\.tau_max: "):
        UVMSSubRegionController.from_scenario(sc, tau_max=tau_max)


def test_the_uvms_law_takes_one_bound_or_one_per_axis() -> None:
    sc = get_scenario("uvms-sim1")
    for tau_max in (5.0, np.full(9, 5.0), np.r_[np.full(6, 40.0), np.full(3, np.inf)]):
        UVMSSubRegionController.from_scenario(sc, tau_max=tau_max)


@pytest.mark.parametrize("speed", [0.0, -0.3, np.nan, True])
def test_computed_torque_refuses_a_bad_reference_speed_bound(speed) -> None:
    with pytest.raises(ValueError, match=r"ComputedTorqueController\.max_reference_speed: must be > 0"):
        ComputedTorqueController(odin(), get_scenario("ismail2012").slots, max_reference_speed=speed)


def test_regions_take_numbers_and_integer_axes_only() -> None:
    from shoal.envs.physics.rotations import quat_to_rot, skew
    from shoal.envs.tasks.potentials import Boundary
    from shoal.envs.tasks.regions import Ellipsoid, PlanarCircle, Sphere

    cases = [
        (lambda: Sphere("1"), r"Sphere\.radius: must be a real number"),
        (lambda: Ellipsoid((True, 1, 1)), r"Ellipsoid\.semi_axes: must be a numeric array"),
        (lambda: PlanarCircle(1.0, (0.9, 2.1)), "two integer axis indices"),  # was truncated to (0, 2)
        (lambda: PlanarCircle(1.0, "02"), "two integer axis indices"),
        (lambda: PlanarCircle(1.0, (True, 2)), "two integer axis indices"),
        (lambda: Boundary.sphere_shell(1.0, True, 1.0, 1.0), r"thickness: must be a real number"),  # was 1 m
        (lambda: skew([1.0, 2.0, 3.0, 4.0]), r"skew: expected vectors of shape \(\.\.\., 3\)"),
        (lambda: quat_to_rot(np.zeros(3)), r"quat_to_rot: expected quaternions of shape \(\.\.\., 4\)"),
    ]
    for build, message in cases:
        with pytest.raises(ValueError, match=message):
            build()
    assert PlanarCircle(1.0, [np.int64(0), 1]).plane_axes == (0, 1)


def test_controllers_name_what_does_not_fit() -> None:
    from shoal.controllers import AdaptiveBoundaryController, PDController, make_controller

    sc = get_scenario("ismail2012")
    with pytest.raises(ValueError, match=r"PDController\.reset: batch_shape \(1, 4\) must end in the 3 vehicles"):
        PDController(odin(), sc.slots[:3]).reset((1, 4))
    with pytest.raises(ValueError, match=r"batch_shape \(1, 1\) must end in the 4 vehicles of the task's slots"):
        AdaptiveBoundaryController.from_scenario(sc, odin()).reset((1, 1))
    with pytest.raises(ValueError, match="make_controller: expected a multi-AUV Scenario, got UVMSScenario"):
        make_controller("adaptive", get_scenario("uvms-sim1"))
    with pytest.raises(ValueError, match=r"UVMSSubRegionController\.sigma_r: must be a real number"):
        UVMSSubRegionController.from_scenario(get_scenario("uvms-sim1"), sigma_r="1")


def test_regions_whose_derived_values_would_overflow_or_be_empty() -> None:
    from shoal.envs.tasks.potentials import Boundary
    from shoal.envs.tasks.regions import Ellipsoid, HalfSpace, Slab, Sphere

    assert HalfSpace((1e308, 1e308, 0.0)).normal == pytest.approx((2**-0.5, 2**-0.5, 0.0))  # was (0, 0, 0)
    with pytest.raises(ValueError, match="Slab: upper - lower overflows"):
        Slab((0, 0, 1), -1e308, 1e308)  # every value was NaN
    with pytest.raises(ValueError, match=r"the inner sphere .* must not be larger than the outer"):
        Boundary(Sphere(1.0), Sphere(1.5), 1.0, 1.0)  # an empty shell: P_T never reaches 0
    with pytest.raises(ValueError, match=r"the inner ellipsoid .* must lie inside the outer"):
        Boundary(Ellipsoid((1.0, 1.0, 2.0)), Ellipsoid((0.5, 1.2, 1.0)), 1.0, 1.0)
    assert Boundary.sphere_shell(1.0, 0.0, 1.0, 1.0).inner.radius == 1.0  # zero thickness: the surface itself
