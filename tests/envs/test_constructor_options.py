"""Hostile constructor options of both systems' front ends: a clear error naming the option when the env
is built, not a silent coercion, a NaN that diverges the first step, or an overflow at reset."""

from __future__ import annotations

import numpy as np
import pytest

from shoal.envs import union_boundary_v0
from shoal.envs.physics.validation import UnknownKeywordError
from shoal.envs.tasks.scenarios import get_scenario
from shoal.envs.uvms_env import UVMSSubRegionEnv
from shoal.envs.uvms_vec_env import UVMSVecEnv

SHORT = {"duration": 0.2}


@pytest.mark.parametrize(
    ("options", "message"),
    [
        ({"residual_scale": ["1"] * 9}, r"residual_scale: must be a numeric array"),  # was read as 1.0
        ({"residual_scale": [True] * 9}, r"residual_scale: must be a numeric array"),
        ({"residual_scale": np.full(9, 1 + 2j)}, r"residual_scale: expected real numbers, got complex"),
        ({"residual_scale": "abc"}, r"residual_scale: must be a numeric array"),
        ({"residual_scale": [10**400] * 9}, r"residual_scale: contains non-finite values"),
        ({"action_mode": "force", "force_scale": [True] * 9}, r"force_scale: must be a numeric array"),
        ({"residual_scale": [-1.0] * 9}, r"residual_scale: expected 9 finite non-negative entries"),
        ({"controller_overrides": "x"}, r"controller_overrides: expected a dict, got 'x'"),
        ({"duration": 0.07}, r"duration: must be a whole number of steps env_dt = 0\.05 s, got 0\.07 s"),
    ],
)
def test_uvms_env_options(options, message) -> None:
    kw = {**SHORT, **options}
    for build in (lambda: UVMSSubRegionEnv(**kw), lambda: UVMSVecEnv(1, **kw)):
        with pytest.raises((ValueError, TypeError), match=r"UVMSSubRegionEnv\." + message):
            build()


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"phi_lower": np.nan}, r"phi_lower: contains non-finite values"),  # diverged the first step
        ({"phi_lower": [np.inf] * 20}, r"phi_lower: contains non-finite values"),
        ({"phi_lower": [1.0, 2.0]}, r"phi_lower: expected one number or 20, got 2"),
        ({"tau_max": True}, r"tau_max: expected numbers"),  # was a 1 N limit
        ({"tau_max": [True] * 9}, r"tau_max: expected numbers"),
        ({"robust_sign": True}, r"robust_sign: expected -1 or \+1"),
        ({"gains": "x"}, r"gains: expected a UVMSGains, got 'x'"),
        ({"subtask": None}, r"subtask: expected a SubTask, got None"),
    ],
)
def test_uvms_controller_overrides(overrides, message) -> None:
    with pytest.raises(ValueError, match=r"UVMSSubRegionController\." + message):
        UVMSSubRegionEnv("uvms-robust", controller_overrides=overrides, **SHORT)


def test_an_unknown_controller_override_is_an_unknown_keyword() -> None:
    with pytest.raises(UnknownKeywordError, match=r"from_scenario\(\) got an unexpected keyword argument 'bogus'"):
        UVMSSubRegionEnv("uvms-robust", controller_overrides={"bogus": 1}, **SHORT)


@pytest.mark.parametrize(("field", "value"), [("current_speed", -1), ("thruster_limit", 5)])
def test_a_scalar_where_the_disturbance_takes_a_vector(field, value) -> None:
    with pytest.raises(ValueError, match=rf"UVMSDisturbance\.{field}: expected tuple"):
        UVMSSubRegionEnv("uvms-robust-disturbed", scenario_options={field: value}, **SHORT)


def test_auv_options_and_fields() -> None:
    with pytest.raises(ValueError, match=r"residual_scale: must be finite and >= 0"):
        union_boundary_v0.parallel_env(residual_scale=10**400, **SHORT)  # was an OverflowError
    with pytest.raises(ValueError, match=r"residual_controller: unknown 'no-such'"):
        union_boundary_v0.parallel_env(residual_controller="no-such", **SHORT)  # was accepted with residual off
    with pytest.raises(ValueError, match=r"scenario\.link_latency: 1e\+300 s is more than 10,000,000 steps"):
        union_boundary_v0.parallel_env(link_latency=1e300, **SHORT)  # was an OverflowError at reset
    with pytest.raises(ValueError, match=r"scenario\.link_rate: 1e-300 Hz is one message in more than"):
        union_boundary_v0.parallel_env(link_rate=1e-300, **SHORT)
    with pytest.raises(ValueError, match=r"scenario\.duration: must be a whole number of steps dt = 0\.05 s"):
        get_scenario("ismail2012", duration=0.07)  # was one step, 0.05 s


def test_numpy_numbers_are_numbers() -> None:
    sc = get_scenario("ismail2012", link_rate=np.float32(2.0), link_range=np.int64(5), link_drop=np.float32(0.25),
                      safety_margin=np.float32(0.1), k_v=np.array([50.0, 50, 50, 5, 5, 5]))  # fmt: skip
    assert sc.link_rate == 2.0 and sc.link_range == 5 and sc.k_v == (50.0, 50, 50, 5, 5, 5)
