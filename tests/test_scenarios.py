"""Scenario registry, overrides and serialisation."""

from __future__ import annotations

import json

import pytest

from shoal.envs.tasks.scenarios import Scenario, get_scenario, list_scenarios


def test_registry_and_unknown_names():
    assert "ismail2012" in list_scenarios() and "pipeline-inspection" in list_scenarios()
    with pytest.raises(ValueError, match="known scenarios"):
        get_scenario("atlantis")
    with pytest.raises(ValueError, match="valid fields"):
        get_scenario("ismail2012", speed_of_light=1)


def test_overrides_are_parsed_and_validated():
    sc = get_scenario("ismail2012", duration="12.5", saturation="true", k_v="[1,1,1,1,1,1]")
    assert sc.duration == 12.5 and sc.saturation is True and sc.k_v == (1, 1, 1, 1, 1, 1)
    with pytest.raises(ValueError, match="current"):
        get_scenario("ismail2012", current="tsunami")
    with pytest.raises(ValueError, match="model_mismatch"):
        get_scenario("ismail2012", model_mismatch=1.5)


def test_round_trip_json():
    for name in list_scenarios("multi-auv"):
        sc = get_scenario(name)
        again = Scenario.from_dict(json.loads(sc.to_json()))
        assert again == sc


def test_paper_slots_on_one_vertical_line_and_on_their_boundaries():
    sc = get_scenario("ismail2012")
    task = sc.build_task()
    import numpy as np

    slots = np.array(sc.slots)
    assert np.allclose(slots[:, :2], 0.0)  # vertical line through the reference
    p_t, _, _ = task.union.potential(slots[None])
    assert np.all(p_t == 0.0)  # each slot centre satisfies its boundary
