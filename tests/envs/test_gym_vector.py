"""Gymnasium VectorEnvs over the batched cores: bit for bit what SyncVectorEnv of the single envs gives.

Every autoreset mode, both systems, partial resets (environments that end at different steps), infos
with their ``_key`` masks and dtypes, Gymnasium's vector wrappers, and bad input.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode, SyncVectorEnv
from gymnasium.wrappers import vector as vw

import shoal.envs
from shoal.envs.gym_envs import RegionTrackingGymEnv, UnionBoundaryGymEnv
from shoal.envs.gym_vector_env import RegionTrackingVectorEnv, UnionBoundaryVectorEnv
from shoal.envs.uvms_env import UVMSSubRegionEnv
from shoal.envs.uvms_vector_env import UVMSVectorEnv

MODES = list(AutoresetMode)
_AUV = {"scenario": "ismail2012-disturbed", "duration": 3.0, "max_offset": 1.45}
_UVMS = {"scenario": "uvms-robust-disturbed", "duration": 0.25, "residual_scale": [400.0] * 3 + [5.0] * 3 + [2.0] * 3,
         "max_vehicle_distance": 0.004, "offset_integral_time": 5.0, "disturbance_observer_time": 1.0}  # fmt: skip

#: (vector class, single class, kwargs, steps): each ends episodes of different environments at different steps.
CASES = {
    "auv": (UnionBoundaryVectorEnv, UnionBoundaryGymEnv, _AUV, 70),
    "auv-numeric-residual-filter": (UnionBoundaryVectorEnv, UnionBoundaryGymEnv,
                                    {**_AUV, "info_level": "numeric", "residual": True, "residual_scale": 20.0}, 70),
    "auv-links-obstacles-noise": (UnionBoundaryVectorEnv, UnionBoundaryGymEnv,
                                  {"scenario": "ismail2012-obstacles", "duration": 3.0, "max_offset": 1.45,
                                   "safety_filter": "cbf", "link_rate": 2.0, "link_latency": 0.5, "link_drop": 0.3,
                                   "sensor_noise": 1.0}, 70),
    "region-tracking": (RegionTrackingVectorEnv, RegionTrackingGymEnv, {**_AUV, "max_offset": 0.8}, 70),
    "uvms-residual-memory": (UVMSVectorEnv, UVMSSubRegionEnv, _UVMS, 14),
    "uvms-force-law-noise": (UVMSVectorEnv, UVMSSubRegionEnv,
                             {**_UVMS, "action_mode": "force", "force_scale": [400.0] * 3 + [5.0] * 3 + [2.0] * 3,
                              "scenario_options": {"law_sensor_noise": True, "law_estimate_time": 0.5}}, 14),
}  # fmt: skip


def assert_same(a, b, path="out"):
    """Equal values, types and dtypes, recursively (dicts, tuples, object arrays of ``final_obs``)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), (path, set(a) ^ set(b))
        for k in a:
            assert_same(a[k], b[k], f"{path}/{k}")
    elif isinstance(a, tuple):
        assert isinstance(b, tuple) and len(a) == len(b), path
        for j, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"{path}.{j}")
    elif isinstance(a, np.ndarray) and a.dtype == object:
        assert b.dtype == object and a.shape == b.shape, path
        for j, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same(x, y, f"{path}[{j}]")
    elif a is None or isinstance(a, str):
        assert a == b, path
    else:
        np.testing.assert_array_equal(a, b, err_msg=path)
        assert np.asarray(a).dtype == np.asarray(b).dtype, (path, np.asarray(a).dtype, np.asarray(b).dtype)


def _actions(space, k, rng):
    """Random actions, a little outside the box, pushing the environments apart (different episode ends)."""
    bias = np.linspace(0.0, 2.0, space.shape[0])[:, None] * (np.arange(space.shape[1]) % 6 == 0)
    return np.clip(rng.uniform(-1.1, 1.1, space.shape) + bias, -1.1, 1.1).astype(np.float32)


@pytest.mark.parametrize("mode", MODES, ids=lambda m: m.value)
@pytest.mark.parametrize("case", list(CASES))
def test_equals_sync_vector_env_of_single_envs(case, mode):
    vector_cls, single_cls, kwargs, steps = CASES[case]
    n = 3 if vector_cls is not UVMSVectorEnv else 2
    venv = vector_cls(n, autoreset_mode=mode, **kwargs)
    sync = SyncVectorEnv([lambda: single_cls(**kwargs) for _ in range(n)], autoreset_mode=mode)
    assert venv.metadata["autoreset_mode"] == mode
    assert venv.single_observation_space == sync.single_observation_space
    assert venv.single_action_space == sync.single_action_space
    assert venv.observation_space == sync.observation_space and venv.action_space == sync.action_space
    assert_same(venv.reset(seed=10), sync.reset(seed=10), "reset")
    rng = np.random.default_rng(0)
    ends = []
    restarting = np.zeros(n, dtype=bool)
    for k in range(steps):
        a = _actions(venv.action_space, k, rng)
        if mode == AutoresetMode.NEXT_STEP and restarting.any():
            if not restarting.all():  # a call rejected while some restart leaves no trace (their draws too)
                bad = a.copy()
                bad[np.flatnonzero(~restarting)[0]] = np.nan
                with pytest.raises(ValueError, match=r"non-finite|NaN"):
                    venv.step(bad)
            a[restarting] = np.nan  # a restarting environment's action is ignored, as SyncVectorEnv does
        out = venv.step(a)
        assert_same(out, sync.step(a), f"step {k}")
        done = out[2] | out[3]
        ends.append(done)
        restarting = done
        if mode == AutoresetMode.DISABLED and done.any():
            assert_same(venv.reset(options={"reset_mask": done}), sync.reset(options={"reset_mask": done}), "mask")
    ends = np.array(ends)
    assert ends.any(axis=0).all(), "every environment ends an episode"
    assert any(row.any() and not row.all() for row in ends), "some episodes end while others go on"
    assert_same(venv.reset(seed=[3, None, 5][:n]), sync.reset(seed=[3, None, 5][:n]), "reseed")


def _limited_pair(env_id, cls, steps, kwargs):
    """The batched VectorEnv and SyncVectorEnv of ``gym.make`` with ``max_episode_steps=steps``, reset alike."""
    limited = cls(2, max_episode_steps=steps, **kwargs)
    sync = SyncVectorEnv([lambda: gym.make(env_id, max_episode_steps=steps, **kwargs) for _ in range(2)])
    assert_same(limited.reset(seed=1), sync.reset(seed=1))
    return limited, sync, np.zeros(limited.action_space.shape, np.float32)


@pytest.mark.parametrize(
    "env_id, cls, kwargs",
    [("shoal/UVMSSubRegionResidual-v0", UVMSVectorEnv, {"duration": 0.3}),
     ("shoal/UnionBoundary-v0", UnionBoundaryVectorEnv, {"duration": 1.0})],
)  # fmt: skip
def test_max_episode_steps_is_what_gym_makes_time_limit_does(env_id, cls, kwargs):
    limited, sync, zero = _limited_pair(env_id, cls, 4, kwargs)
    truncs = []
    for k in range(10):
        out = limited.step(zero)
        assert_same(out, sync.step(zero), f"step {k}")
        truncs.append(bool(out[3].all()))
    assert truncs == [False, False, False, True, False] * 2  # the fifth call is the restart


@pytest.mark.parametrize(
    "env_id, cls, kwargs",
    [("shoal/UVMSSubRegionResidual-v0", UVMSVectorEnv, {"max_vehicle_distance": 1e-9}),
     ("shoal/UnionBoundary-v0", UnionBoundaryVectorEnv, {"max_offset": 0.05})],
)  # fmt: skip
def test_a_termination_on_the_last_allowed_step_is_also_a_truncation(env_id, cls, kwargs):
    """``TimeLimit`` sets ``truncated`` whenever the step count reaches the limit, terminated or not."""
    limited, sync, zero = _limited_pair(env_id, cls, 1, kwargs)
    out = limited.step(zero)
    assert out[2].all() and out[3].all()
    assert_same(out, sync.step(zero))


SMALL = {"uvms": lambda: UVMSVectorEnv(2, duration=0.3), "auv": lambda: UnionBoundaryVectorEnv(2, duration=1.0)}


@pytest.mark.parametrize("venv", list(SMALL.values()), ids=list(SMALL))
def test_gymnasium_vector_wrappers(venv):
    env = venv()
    env = vw.RecordEpisodeStatistics(vw.NormalizeObservation(vw.ClipAction(vw.RescaleAction(env, -2.0, 2.0))))
    obs, _ = env.reset(seed=0)
    assert obs.shape == env.observation_space.shape
    episodes = 0
    for _ in range(25):
        obs, reward, _, _, info = env.step(env.action_space.sample())
        assert np.all(np.isfinite(obs)) and reward.dtype == np.float64
        if "episode" in info:
            episodes += int(info["_episode"].sum())
    assert episodes >= 2  # the episode statistics see both environments end (and restart)


def test_render_gives_one_frame_per_environment():
    for venv in (UVMSVectorEnv(2, duration=0.2, render_mode="rgb_array"),
                 UnionBoundaryVectorEnv(2, duration=0.5, render_mode="rgb_array")):  # fmt: skip
        assert venv.render() is None  # before reset
        venv.reset(seed=0)
        venv.step(np.zeros(venv.action_space.shape, np.float32))
        frames = venv.render()
        assert len(frames) == 2 and all(f.ndim == 3 and f.shape[-1] == 3 and f.dtype == np.uint8 for f in frames)
        venv.close()
    assert UVMSVectorEnv(1).render() is None  # no render_mode


@pytest.mark.parametrize("cls", [UVMSVectorEnv, UnionBoundaryVectorEnv])
def test_bad_input_names_what_is_wrong(cls):
    kw = {"duration": 0.3} if cls is UVMSVectorEnv else {"duration": 1.0}
    for bad in ({"num_envs": 0}, {"num_envs": True}, {"autoreset_mode": "sometimes"}, {"max_episode_steps": 0},
                {"render_mode": "human"}):  # fmt: skip
        with pytest.raises(ValueError, match=next(iter(bad))):
            cls(**{"num_envs": 2, **kw, **bad})
    with pytest.raises(TypeError):
        cls(2, no_such_option=1, **kw)
    venv = cls(2, autoreset_mode="Disabled", max_episode_steps=2, **kw)
    shape = venv.action_space.shape
    with pytest.raises(RuntimeError, match=r"before reset\(\)"):
        venv.step(np.zeros(shape))
    with pytest.raises(RuntimeError, match="reset_mask before the first"):
        venv.reset(options={"reset_mask": np.array([True, False])})
    venv.reset(seed=0)
    for actions in (np.zeros(shape[1]), np.full(shape, np.nan), np.full(shape, 0.1 + 1j), None):
        with pytest.raises(ValueError, match="action"):
            venv.step(actions)
    for seed in ([1], [1, "2"], 1.5, True, -1, [0, -3]):
        with pytest.raises(ValueError, match="seed"):
            venv.reset(seed=seed)
    for mask in (np.array([1, 0]), np.array([False, False]), np.array([True])):
        with pytest.raises(ValueError, match="reset_mask"):
            venv.reset(options={"reset_mask": mask})
    with pytest.raises(TypeError, match="options"):
        venv.reset(options=[1])
    venv.step(np.zeros(shape))
    assert venv.step(np.zeros(shape))[3].all()  # max_episode_steps
    with pytest.raises(RuntimeError, match="reset"):  # DISABLED: an ended environment waits for its reset
        venv.step(np.zeros(shape))
    venv.reset(options={"reset_mask": np.array([True, True])})
    venv.step(np.zeros(shape))


def test_make_vector_env_takes_max_episode_steps_as_gym_make_does():
    from shoal.envs.registration import make_vector_env

    registered = gym.spec("shoal/RegionTracking-v0").max_episode_steps
    for given, limit in ((None, registered), (-1, None), (3, 3)):
        made = gym.make("shoal/RegionTracking-v0", max_episode_steps=given)
        assert getattr(made, "_max_episode_steps", None) == limit
        assert make_vector_env("shoal/RegionTracking-v0", 2, max_episode_steps=given).max_episode_steps == limit
    assert make_vector_env("shoal/RegionTracking-v0", 2).max_episode_steps == registered


def test_make_vec_keeps_its_sync_default():
    venv = gym.make_vec("shoal/UVMSSubRegion-v0", num_envs=2, duration=0.2)
    assert isinstance(venv.unwrapped, SyncVectorEnv)


@pytest.mark.parametrize("env_id", shoal.envs.register_envs())
def test_make_vector_env_is_make_vec_sync_of_every_id(env_id):
    from shoal.envs.registration import make_vector_env

    kwargs = {"duration": 0.3 if "UVMS" in env_id else 0.5}
    venv = make_vector_env(env_id, 2, **kwargs)
    sync = gym.make_vec(env_id, num_envs=2, vectorization_mode="sync", **kwargs)
    assert venv.single_observation_space == sync.single_observation_space
    assert venv.single_action_space == sync.single_action_space
    assert venv.spec == sync.spec and venv.spec.max_episode_steps == gym.spec(env_id).max_episode_steps
    assert type(gym.make_vec(venv.spec.id, **venv.spec.kwargs)) is gym.vector.SyncVectorEnv  # the spec remakes it
    assert_same(venv.reset(seed=4), sync.reset(seed=4))
    rng = np.random.default_rng(1)
    for k in range(13):  # through an episode end and the restart
        a = rng.uniform(-1, 1, venv.action_space.shape).astype(np.float32)
        assert_same(venv.step(a), sync.step(a), f"step {k}")
    with pytest.raises(ValueError, match="not a shoal id"):
        make_vector_env("CartPole-v1", 2)


@pytest.mark.parametrize("mode", MODES, ids=lambda m: m.value)
@pytest.mark.parametrize("system", ["uvms", "auv"])
def test_minimal_info_level_keeps_everything_but_the_infos(system, mode):
    make = (lambda level: UVMSVectorEnv(2, autoreset_mode=mode, info_level=level, **_UVMS)) if system == "uvms" else (
        lambda level: UnionBoundaryVectorEnv(2, autoreset_mode=mode, info_level=level, **_AUV))  # fmt: skip
    full, minimal = make("full"), make("minimal")
    o_full, _ = full.reset(seed=3)
    o_min, info = minimal.reset(seed=3)
    np.testing.assert_array_equal(o_full, o_min)
    assert info == {}
    rng = np.random.default_rng(2)
    restarted = False
    for _ in range(14 if system == "uvms" else 70):
        a = _actions(full.action_space, 0, rng)
        f, m = full.step(a), minimal.step(a)
        for x, y in zip(f[:4], m[:4], strict=True):
            np.testing.assert_array_equal(x, y)
        keys = set(m[4])
        assert keys <= {"final_obs", "_final_obs", "final_info", "_final_info"}
        if "final_obs" in m[4]:
            restarted = True
            assert mode == AutoresetMode.SAME_STEP
            for b in np.flatnonzero(m[4]["_final_obs"]):
                np.testing.assert_array_equal(m[4]["final_obs"][b], f[4]["final_obs"][b])
        done = f[2] | f[3]
        if mode == AutoresetMode.DISABLED and done.any():
            full.reset(options={"reset_mask": done})
            minimal.reset(options={"reset_mask": done})
    assert restarted == (mode == AutoresetMode.SAME_STEP)
    with pytest.raises(ValueError, match="info_level"):
        make("compact")
