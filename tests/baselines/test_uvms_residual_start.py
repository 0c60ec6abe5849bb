"""``residual_start``: a residual policy of ``shoal-eval`` acts only from that time on (the law alone
before it, bit for bit), the field is validated, and 0 (the default) changes nothing."""

from __future__ import annotations

import numpy as np
import pytest

from shoal.baselines import uvms_rollout as UR
from shoal.envs.tasks.scenarios import get_scenario
from shoal.envs.tasks.uvms_scenarios import UVMSScenario


def _positions(policy: str, **overrides: object) -> tuple[np.ndarray, np.ndarray]:
    (sc,), _ = UR.resolve("uvms-robust", policy, {"duration": "1.0", **overrides})
    _, rec = UR.evaluate_episode(sc, policy, 0, 3, record=True)
    return rec["t"], rec["vehicle_position"]


def test_before_residual_start_the_law_acts_alone_and_after_it_the_residual() -> None:
    t, law = _positions("uvms-robust")
    _, late = _positions("uvms-robust-pd", residual_start="0.5")
    _, early = _positions("uvms-robust-pd")
    before = t <= 0.5 + 1e-9
    np.testing.assert_array_equal(late[before], law[before])  # the residual is exactly 0 until 0.5 s
    assert not np.array_equal(late[~before], law[~before])  # then it acts
    assert not np.array_equal(early[before][1:], law[before][1:])  # from the start by default


def test_residual_start_zero_is_the_default() -> None:
    assert get_scenario("uvms-robust").residual_start == 0.0
    _, default = _positions("uvms-robust-pd")
    _, zero = _positions("uvms-robust-pd", residual_start="0")
    np.testing.assert_array_equal(zero, default)


@pytest.mark.parametrize("bad", ["-1", "nan", "inf", "soon"])
def test_a_bad_residual_start_is_named(bad: str) -> None:
    with pytest.raises(ValueError, match="residual_start"):
        get_scenario("uvms-robust-disturbed", residual_start=bad)


def test_the_scenario_field_is_validated_and_recorded() -> None:
    sc = get_scenario("uvms-sim1", residual_start=10)
    assert sc.residual_start == 10.0 and sc.to_dict()["residual_start"] == 10.0
    for bad in (-0.1, float("nan"), True, "10"):
        with pytest.raises(ValueError, match=r"UVMSScenario\.residual_start"):
            UVMSScenario(**{**sc.__dict__, "residual_start": bad})
