"""Rendering: rgb_array frames, the human mode's refresh, GIF export."""

from __future__ import annotations

import os
import warnings

import numpy as np
import pytest

pytest.importorskip("matplotlib")
imageio = pytest.importorskip("imageio.v2")

from shoal.envs import union_boundary_v0  # noqa: E402
from shoal.envs.gym_envs import UnionBoundaryGymEnv  # noqa: E402
from shoal.envs.rendering import save_animation  # noqa: E402


def test_rgb_array_frames_and_gif(tmp_path):
    env = union_boundary_v0.parallel_env(render_mode="rgb_array", duration=1.0)
    env.reset(seed=0)
    frames = [env.render()]
    for _ in range(4):
        env.step({a: env.action_space(a).sample() for a in env.agents})
        frames.append(env.render())
    f = frames[-1]
    assert f.shape == (480, 480, 3) and f.dtype == np.uint8
    assert f.min() < f.max()  # something was drawn
    path = save_animation(frames, tmp_path / "episode.gif", fps=10)
    assert os.path.exists(path)
    assert os.listdir(tmp_path) == ["episode.gif"]  # no temporary file left behind
    assert len(imageio.mimread(path)) == len(frames)
    with pytest.raises(ValueError):
        save_animation([], tmp_path / "empty.gif")
    env.close()


def test_no_render_mode_returns_none():
    env = union_boundary_v0.parallel_env(duration=1.0)
    env.reset(seed=0)
    assert env.render() is None


def test_gym_env_rgb_array_and_render_check(monkeypatch):
    import gymnasium as gym
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from gymnasium.utils.env_checker import check_env

    monkeypatch.setattr(plt, "pause", lambda interval: None)  # the checker also tries "human"
    env = gym.make("shoal/UnionBoundary-v0", render_mode="rgb_array", duration=1.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (480, 480, 3) and frame.dtype == np.uint8
    frame = UnionBoundaryGymEnv(render_mode="rgb_array", duration=1.0)
    frame.reset(seed=0)
    assert frame.render().shape == (480, 480, 3)
    plt.close("all")


def test_human_mode_refreshes_window(monkeypatch):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    calls = []
    monkeypatch.setattr(plt, "pause", lambda interval: calls.append(interval))
    env = union_boundary_v0.parallel_env(render_mode="human", duration=1.0)
    env.reset(seed=0)
    env.step({a: np.zeros(6, np.float32) for a in env.agents})
    assert len(calls) == 2 and calls[0] == pytest.approx(1 / 20)
    env.close()


def test_pickle_with_renderer():
    import pickle

    env = union_boundary_v0.parallel_env(render_mode="rgb_array", duration=1.0)
    env.reset(seed=0)
    env.render()
    clone = pickle.loads(pickle.dumps(env))
    assert clone.render().shape == (480, 480, 3)
