"""Gymnasium UVMS environment (shoal.envs.uvms_env over shoal.envs.uvms_core); the registry-wide
conformance checks (Gymnasium check_env with warnings as errors, passive checker with rgb_array,
SB3 check_env) are in tests/envs/test_gym.py."""

from __future__ import annotations

import numpy as np
import pytest

from shoal.envs.rendering import save_animation
from shoal.envs.uvms_env import UVMSSubRegionEnv
from shoal.envs.uvms_sim import simulate_uvms

FAST = {"env_dt": 0.005}  # 10 substeps of 0.5 ms per env step, to keep the test short


def test_zero_residual_is_the_analytic_law():
    env = UVMSSubRegionEnv("uvms-sim1", duration=0.1, scenario_options=FAST)
    obs, _ = env.reset(seed=0)
    assert obs.shape == env.observation_space.shape == (23,)
    total = 0.0
    for _ in range(20):
        obs, r, term, trunc, info = env.step(np.zeros(9, dtype=np.float32))
        total += r
        assert not term
        assert sum(info["reward_terms"].values()) == r  # added up in the same order: exact
    assert trunc
    assert np.all(np.isfinite(obs))
    assert total <= 0.0


def test_zero_residual_reproduces_simulate_uvms_exactly():
    env = UVMSSubRegionEnv("uvms-sim1", duration=0.2)
    env.reset(seed=0)
    rec = simulate_uvms("uvms-sim1", duration=0.2)
    for k in range(4):
        assert np.array_equal(env.world.state[0, :3], rec["vehicle_position"][k])
        env.step(np.zeros(9, dtype=np.float32))
        assert np.array_equal(env.world.step_start[2][0], rec["tau"][k])
    assert np.array_equal(env.world.state[0, :3], rec["vehicle_position"][4])


def test_observation_bounds_are_finite_and_documented():
    env = UVMSSubRegionEnv("uvms-sim1", duration=0.1, scenario_options=FAST)
    space = env.observation_space
    assert np.all(np.isfinite(space.low)) and np.all(np.isfinite(space.high))
    assert space.low[-1] == 0.0 and space.high[-1] == 1.0  # progress
    assert space.high[0] == 5.0 and space.high[3] == 1.0


@pytest.mark.parametrize(
    ("action", "match"),
    [
        (np.full(9, np.nan), "NaN or inf"),
        (np.array([np.inf] + [0.0] * 8), "NaN or inf"),
        (np.zeros(8), "shape"),
        (np.zeros((1, 9)), "shape"),
    ],
)
def test_bad_actions_raise(action, match):
    env = UVMSSubRegionEnv("uvms-sim1", duration=0.1, scenario_options=FAST)
    env.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        env.step(action)


def test_out_of_box_action_is_clipped_and_counted():
    env = UVMSSubRegionEnv("uvms-sim1", duration=0.1, scenario_options=FAST)
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.array([3.0, -2.0] + [0.0] * 7))
    assert info["clipped_actions"] == 2
    assert info["reward_terms"]["effort"] == pytest.approx(-1e-3 * 2.0)


def test_inside_bonus_pays_each_body_inside_its_intersection():
    """Half the bonus per body inside (both at the start of uvms-sim1); none for a vehicle started
    outside; with the default 0 the term is 0 and the reward what it was."""
    kw = {"duration": 0.1, "scenario_options": FAST}
    rewards = {}
    for bonus in (0.0, 2.0):
        env = UVMSSubRegionEnv("uvms-sim1", inside_bonus=bonus, **kw)
        env.reset(seed=0)
        _, rewards[bonus], _, _, info = env.step(np.zeros(9))
        assert info["reward_terms"]["inside"] == bonus
    assert rewards[2.0] - rewards[0.0] == pytest.approx(2.0, abs=1e-12)
    env = UVMSSubRegionEnv("uvms-sim1", inside_bonus=2.0, init_noise=0.3, **kw)  # 0.3 m off a 0.05 m sphere
    env.reset(seed=0)
    _, _, _, _, info = env.step(np.zeros(9))
    assert info["reward_terms"]["inside"] == pytest.approx(1.0)
    with pytest.raises(ValueError, match="inside_bonus"):
        UVMSSubRegionEnv("uvms-sim1", inside_bonus=-1.0, **kw)


def test_margin_term_is_the_depth_missing_below_vehicle_margin():
    """uvms-sim1's vehicle region is one normalized 0.05 m sphere, f = (d^2 - r^2) / (2 r) (-0.025 m at
    the centre): the term is -w clip(f + m, 0, m), 0 when at least m deep, -w m outside; off by default."""
    kw = {"duration": 0.1, "scenario_options": FAST}
    r = 0.05
    for margin, weight, noise in ((0.01, 10.0, 0.0), (0.04, 10.0, 0.0), (0.04, 3.0, 0.3)):
        env = UVMSSubRegionEnv("uvms-sim1", vehicle_margin=margin, margin_weight=weight, init_noise=noise, **kw)
        env.reset(seed=0)
        _, reward, _, _, info = env.step(np.zeros(9))
        d = info["vehicle_distance"]
        f = (d * d - r * r) / (2 * r)
        assert info["reward_terms"]["margin"] == pytest.approx(-weight * min(max(f + margin, 0.0), margin), abs=1e-12)
        assert reward == pytest.approx(sum(info["reward_terms"].values()), abs=1e-12)
    assert noise and d > r and info["reward_terms"]["margin"] == pytest.approx(-3.0 * 0.04)  # outside: the cap
    env = UVMSSubRegionEnv("uvms-sim1", **kw)
    env.reset(seed=0)
    assert env.step(np.zeros(9))[4]["reward_terms"]["margin"] == 0.0
    for name in ("vehicle_margin", "margin_weight"):
        with pytest.raises(ValueError, match=name):
            UVMSSubRegionEnv("uvms-sim1", **{name: float("nan")}, **kw)


def test_step_before_reset_and_after_the_end_raise():
    env = UVMSSubRegionEnv("uvms-sim1", duration=0.01, scenario_options=FAST)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(9))
    env.reset(seed=0)
    env.step(np.zeros(9))
    _, _, term, trunc, _ = env.step(np.zeros(9))
    assert trunc and not term
    with pytest.raises(RuntimeError, match="reset"):
        env.step(np.zeros(9))
    env.reset()
    env.step(np.zeros(9))


def test_unknown_keyword_and_bad_options():
    with pytest.raises(TypeError):
        UVMSSubRegionEnv(not_an_option=1)
    with pytest.raises(ValueError, match="action_mode"):
        UVMSSubRegionEnv(action_mode="torque")
    with pytest.raises(ValueError, match="render_mode"):
        UVMSSubRegionEnv(render_mode="human")
    with pytest.raises(ValueError, match="reward_scale"):
        UVMSSubRegionEnv(reward_scale=float("nan"))


def test_rgb_array_frames_and_gif(tmp_path):
    env = UVMSSubRegionEnv("uvms-sim1", duration=0.02, render_mode="rgb_array", scenario_options=FAST)
    env.reset(seed=0)
    frames = [env.render()]
    for _ in range(3):
        env.step(np.zeros(9, dtype=np.float32))
        frames.append(env.render())
    assert frames[0].shape == (480, 480, 3) and frames[0].dtype == np.uint8
    assert frames[0].std() > 0  # something is drawn
    path = save_animation(frames, tmp_path / "uvms.gif")
    assert (tmp_path / "uvms.gif").stat().st_size > 0 and path.endswith("uvms.gif")


def test_init_noise_is_seeded():
    a = UVMSSubRegionEnv("uvms-sim1", duration=0.1, init_noise=0.01, scenario_options=FAST)
    b = UVMSSubRegionEnv("uvms-sim1", duration=0.1, init_noise=0.01, scenario_options=FAST)
    oa, _ = a.reset(seed=3)
    ob, _ = b.reset(seed=3)
    oc, _ = b.reset(seed=4)
    assert np.array_equal(oa, ob) and not np.array_equal(oa, oc)


def test_offset_integral_is_the_documented_leaky_integral_and_restarts_at_reset():
    T = 2.0
    env = UVMSSubRegionEnv("uvms-robust", duration=0.2, offset_integral_time=T, scenario_options=FAST)
    base = UVMSSubRegionEnv("uvms-robust", duration=0.2, scenario_options=FAST)
    assert env.observation_space.shape == (base.observation_space.shape[0] + 3,)
    np.testing.assert_array_equal(env.observation_space.high[-3:], 5.0 * T)
    obs, _ = env.reset(seed=0)
    np.testing.assert_array_equal(obs[-3:], 0.0)
    np.testing.assert_array_equal(obs[:-3], base.reset(seed=0)[0])  # the other entries unchanged
    integral = np.zeros(3)
    push = np.zeros(9, dtype=np.float32)
    push[1] = 1.0  # drive the vehicle sideways so the offset grows
    for _ in range(40):
        obs, *_ = env.step(push)
        integral += 0.005 * (obs[:3].astype(float) - integral / T)
        np.testing.assert_allclose(obs[-3:], integral, rtol=1e-5, atol=1e-9)
    assert abs(obs[-2]) > 1e-4  # it integrated something
    np.testing.assert_array_equal(env.reset(seed=1)[0][-3:], 0.0)
    with pytest.raises(ValueError, match="offset_integral_time"):
        UVMSSubRegionEnv("uvms-robust", offset_integral_time=-1.0)
