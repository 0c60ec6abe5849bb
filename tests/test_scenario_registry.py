"""The one scenario registry: multi-AUV and vehicle-manipulator scenarios behind ``get_scenario``."""

from __future__ import annotations

import json

import gymnasium as gym
import pytest

import shoal.envs  # noqa: F401  (registers the ids)
from shoal.envs.physics.validation import UnknownKeywordError
from shoal.envs.tasks.scenarios import (
    SYSTEMS,
    Scenario,
    auv_scenario,
    get_scenario,
    list_scenarios,
    scenario_system,
    uvms_scenario,
)
from shoal.envs.tasks.uvms_scenarios import UVMSScenario
from shoal.envs.uvms_core import UVMSCore


def test_one_list_of_both_systems():
    auv, uvms = list_scenarios("multi-auv"), list_scenarios("uvms")
    assert "ismail2012" in auv and "uvms-sim1" in uvms and "uvms-sim1-nosubtask" in uvms
    assert sorted(auv + uvms) == list_scenarios() and not set(auv) & set(uvms)
    assert SYSTEMS == ("multi-auv", "uvms")
    with pytest.raises(ValueError, match="unknown system"):
        list_scenarios("submarine")
    for name in list_scenarios():
        sc = get_scenario(name)
        assert sc.name == name
        assert isinstance(sc, Scenario if scenario_system(name) == "multi-auv" else UVMSScenario)
        json.dumps(sc.to_dict())  # every scenario serialises for results.json


def test_uvms_overrides_are_validated_like_the_auv_ones():
    sc = get_scenario("uvms-robust", duration="12.5", rho=5, model_mismatch="0.1")
    assert sc.duration == 12.5 and sc.controller_overrides == {"rho": 5.0} and sc.model_mismatch == 0.1
    for name in ("ismail2012", "uvms-sim1"):
        with pytest.raises(UnknownKeywordError, match="unexpected keyword argument 'warp'"):
            get_scenario(name, warp=1)
    with pytest.raises(TypeError):
        get_scenario("uvms-sim1", rho=5)  # a robust-law key on a scenario without it
    with pytest.raises(ValueError, match="duration"):
        get_scenario("uvms-sim1", duration=-1)
    with pytest.raises(ValueError, match="robust_sign"):
        get_scenario("uvms-robust", robust_sign=2)
    with pytest.raises(ValueError, match="model_mismatch"):
        get_scenario("uvms-sim1", model_mismatch=1.5)
    with pytest.raises(ValueError, match="known scenarios"):
        get_scenario("uvms-sim9")


def test_built_uvms_scenarios_take_field_overrides():
    sc = get_scenario("uvms-sim1")
    assert get_scenario(sc) is sc
    assert get_scenario(sc, duration=3.0).duration == 3.0
    with pytest.raises(UnknownKeywordError, match="valid fields"):
        get_scenario(sc, manipulability=False)  # a registry key, not a field: use the name
    with pytest.raises(ValueError, match="model_mismatch"):
        get_scenario(sc, model_mismatch=-0.1)


def test_each_consumer_names_the_other_system():
    with pytest.raises(ValueError, match="UVMSSubRegion-v0"):
        auv_scenario("uvms-sim1")
    with pytest.raises(ValueError, match="UnionBoundary-v0"):
        uvms_scenario("ismail2012")
    with pytest.raises(ValueError, match="UVMSSubRegion-v0"):
        gym.make("shoal/UnionBoundary-v0", scenario="uvms-robust")
    with pytest.raises(ValueError, match="UnionBoundary-v0"):
        UVMSCore("ismail2012", 1)
    assert scenario_system(get_scenario("uvms-sim2")) == "uvms"
    with pytest.raises(ValueError, match="known scenarios"):
        scenario_system("atlantis")


def test_uvms_envs_take_every_registered_name_and_refuse_a_drawn_plant():
    core = UVMSCore("uvms-sim1-nosubtask", 1, duration=0.1, scenario_options={"env_dt": 0.005})
    assert core.scenario.name == "uvms-sim1-nosubtask" and not core.scenario.subtask.active
    with pytest.raises(ValueError, match="model_mismatch"):
        UVMSCore("uvms-sim1", 1, scenario_options={"model_mismatch": 0.2})


@pytest.mark.parametrize("name", ["uvms-sim1", "uvms-robust", "uvms-robust-disturbed"])
def test_uvms_start_position_override_moves_the_start_and_nothing_else(name):
    base, moved = get_scenario(name), get_scenario(name, p0="[2.7, 0.1, -1.5]")
    assert moved.p0 == (2.7, 0.1, -1.5) and list(moved.initial_state()[:3]) == [2.7, 0.1, -1.5]
    assert (moved.initial_state()[3:] == base.initial_state()[3:]).all()
    assert moved.vehicle_centre == base.vehicle_centre and moved.name == base.name


@pytest.mark.parametrize("bad, match", [("[1, 2]", "three numbers"), ("north", "cannot parse"),
                                        ('[1, 2, "nan"]', r"p0\[2\]"), (True, "three numbers")])  # fmt: skip
def test_bad_start_positions_name_the_key(bad, match):
    with pytest.raises(ValueError, match=match):
        get_scenario("uvms-robust", p0=bad)


@pytest.mark.parametrize(
    "name, overrides",
    [("ismail2012", {"dt": 1e-300}), ("ismail2012", {"n_substeps": 10**9}), ("uvms-sim1", {"control_dt": 1e-300}),
     ("uvms-sim1", {"duration": 1e12})],
)  # fmt: skip
def test_an_episode_that_would_never_end_is_refused(name, overrides):
    """A bound on the steps per episode (``MAX_EPISODE_STEPS``) instead of a run that spins for ever."""
    from shoal.envs.tasks.scenarios import get_scenario

    with pytest.raises(ValueError, match="steps per episode"):
        get_scenario(name, **overrides)


def test_uvms_env_dt_below_the_control_period_and_a_name_override_are_clear_errors():
    from shoal.envs.physics.validation import UnknownKeywordError
    from shoal.envs.tasks.scenarios import uvms_scenario

    with pytest.raises(ValueError, match="env_dt: must be an integer multiple"):
        uvms_scenario("uvms-sim1", env_dt=1e-300)
    with pytest.raises(UnknownKeywordError, match="'name'"):  # not "got multiple values for argument 'name'"
        uvms_scenario("uvms-sim1", name="x")


@pytest.mark.parametrize(
    "overrides, field",
    [({"potential_scale": float("nan")}, "potential_scale"), ({"potential_scale": -1.0}, "potential_scale"),
     ({"slot_tolerance": (-1.0, 0.1, 0.1)}, "slot_tolerance"), ({"attitude_tolerance": (0.1, 0.0, 0.1)},
     "attitude_tolerance"), ({"band_form": "nope"}, "band_form")],
)  # fmt: skip
def test_region_fields_are_checked_with_the_scenario_not_when_the_world_is_built(overrides, field):
    from shoal.envs.tasks.scenarios import auv_scenario

    with pytest.raises(ValueError, match=f"scenario.{field}"):
        auv_scenario("ismail2012", **overrides)
