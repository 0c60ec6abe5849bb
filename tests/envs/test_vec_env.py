"""SB3 VecEnv: exact equality with separate ParallelEnvs, SB3 API, SuperSuit path."""

from __future__ import annotations

import numpy as np
import pytest
from stable_baselines3.common.vec_env import VecEnv, VecMonitor

from shoal.envs import union_boundary_v0
from shoal.envs.vec_env import UnionBoundaryVecEnv

N = 4

#: (kwargs, action bias per env): the second and third configs end episodes of
#: different environments at different steps (partial auto-resets, sensor noise,
#: currents, model mismatch, adaptation, the residual controller).
CASES = {
    "truncation": ({"duration": 1.0}, 0.0),
    "partial-resets": ({"scenario": "ismail2012-disturbed", "duration": 3.0, "max_offset": 1.45}, 1.0),
    "partial-resets-residual": (
        {"scenario": "ismail2012-disturbed", "duration": 3.0, "max_offset": 1.45, "residual": True,
         "residual_scale": 1.0},
        1.0,
    ),
    "partial-resets-safety-links-obstacles": (
        {"scenario": "ismail2012-obstacles", "duration": 3.0, "max_offset": 1.45, "residual": True,
         "residual_scale": 1.0, "safety_filter": "cbf", "link_rate": 2.0, "link_latency": 0.5, "link_drop": 0.3,
         "sensor_noise": 1.0},
        1.0,
    ),
}  # fmt: skip


@pytest.mark.parametrize("case", list(CASES))
def test_equals_separate_parallel_envs(case):
    kwargs, bias_scale = CASES[case]
    B, seed, steps = 4, 10, 70
    venv = UnionBoundaryVecEnv(B, **kwargs)
    assert venv.seed(seed) == [seed + b for b in range(B) for _ in range(N)]
    obs = venv.reset()
    envs = [union_boundary_v0.parallel_env(**kwargs) for _ in range(B)]
    p_obs = [env.reset(seed=seed + b)[0] for b, env in enumerate(envs)]
    for b, env in enumerate(envs):
        assert np.array_equal(obs[b * N : (b + 1) * N], np.stack([p_obs[b][a] for a in env.possible_agents]))
    rng = np.random.default_rng(0)
    bias = bias_scale * np.repeat([0.0, 0.5, 1.0, 2.0], N)[:, None] * np.eye(6)[0]
    done_steps: dict[int, list[int]] = {b: [] for b in range(B)}
    for k in range(steps):
        act = np.clip(rng.uniform(-1.1, 1.1, (B * N, 6)) + bias, -1.1, 1.1).astype(np.float32)
        obs, rew, dones, infos = venv.step(act)
        for b, env in enumerate(envs):
            sl = slice(b * N, (b + 1) * N)
            o, r, term, trunc, inf = env.step({a: act[b * N + i] for i, a in enumerate(env.possible_agents)})
            done = not env.agents
            assert np.all(dones[sl] == done)
            for i, a in enumerate(env.possible_agents):
                slot = b * N + i
                assert rew[slot] == np.float32(r[a])
                vinfo = dict(infos[slot])
                if done:
                    assert np.array_equal(vinfo.pop("terminal_observation"), o[a])
                    assert vinfo.pop("TimeLimit.truncated") == (trunc[a] and not term[a])
                assert vinfo == inf[a]
            if done:
                done_steps[b].append(k)
                o, _ = env.reset()
            assert np.array_equal(obs[sl], np.stack([o[a] for a in env.possible_agents])), (k, b)
    assert all(done_steps.values())
    if case != "truncation":
        assert len({tuple(v) for v in done_steps.values()}) > 1, "expected resets at different steps"


def test_sb3_vec_env_api():
    venv = UnionBoundaryVecEnv(3, duration=1.0, residual=True)
    assert isinstance(venv, VecEnv)
    assert venv.num_envs == 12
    assert venv.observation_space.shape == (40,) and venv.action_space.shape == (6,)
    venv.seed(0)
    obs = venv.reset()
    assert obs.shape == (12, 40) and obs.dtype == np.float32
    assert len(venv.reset_infos) == 12
    assert venv.get_attr("render_mode") == [None] * 12
    assert venv.get_attr("n_vehicles", indices=[0, 5]) == [4, 4]
    assert venv.get_attr("duration", indices=0) == [1.0]  # scenario fields too
    assert venv.has_attr("residual_scale") and not venv.has_attr("nope")
    with pytest.raises(AttributeError):
        venv.get_attr("nope")
    venv.set_attr("residual_scale", 0.1)
    assert venv.get_attr("residual_scale") == [0.1] * 12
    with pytest.raises(ValueError):
        venv.set_attr("residual_scale", 0.2, indices=[0])
    assert venv.env_method("state", 1, indices=[0, 1])[0].shape == (160,)
    assert venv.env_is_wrapped(object) == [False] * 12
    venv.step_async(np.zeros((12, 6), np.float32))
    obs, rew, dones, infos = venv.step_wait()
    assert obs.shape == (12, 40) and rew.shape == (12,) and dones.shape == (12,) and len(infos) == 12
    with pytest.raises(ValueError):
        venv.step(np.zeros((11, 6)))
    venv.close()


def test_vec_monitor_and_minimal_infos():
    venv = VecMonitor(UnionBoundaryVecEnv(2, duration=0.5, info_level="minimal"))
    venv.seed(1)
    venv.reset()
    episodes = 0
    for _ in range(12):
        _, _, dones, infos = venv.step(np.zeros((8, 6), np.float32))
        for done, info in zip(dones, infos, strict=True):
            if done:
                assert "episode" in info and "terminal_observation" in info
                episodes += 1
            else:
                assert info == {}
    assert episodes == 8
    with pytest.raises(ValueError):
        UnionBoundaryVecEnv(1, info_level="verbose")


def test_ppo_runs_on_vec_env():
    from stable_baselines3 import PPO

    venv = UnionBoundaryVecEnv(2, duration=0.5, info_level="minimal")
    venv.seed(0)
    model = PPO("MlpPolicy", venv, n_steps=8, batch_size=32, n_epochs=1, seed=0, device="cpu")
    before = {k: v.clone() for k, v in model.policy.state_dict().items()}
    model.learn(total_timesteps=128)
    # 2 envs x 4 vehicles = 8 slots; two rollouts of 8 steps each: 128 agent-steps
    assert model.n_envs == 8 and model.num_timesteps == 128
    after = model.policy.state_dict()
    assert any(not (before[k] == after[k]).all() for k in before), "PPO did not update the policy"
    # the rollout saw the env's real rewards (finite, not all equal) and episode ends (10-step horizon)
    rewards = model.rollout_buffer.rewards
    assert rewards.shape == (8, 8) and np.all(np.isfinite(rewards)) and np.ptp(rewards) > 0
    assert model.rollout_buffer.episode_starts.sum() >= 8
    obs = venv.reset()
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (8, 6) and np.all(np.isfinite(action))


def test_supersuit_vector_path():
    import supersuit as ss

    env = union_boundary_v0.parallel_env(duration=0.5)
    vec = ss.pettingzoo_env_to_vec_env_v1(env)
    vec = ss.concat_vec_envs_v1(vec, 2, num_cpus=0, base_class="stable_baselines3")
    obs = vec.reset()  # (SuperSuit's ConcatVecEnv has no seed())
    assert obs.shape == (8, 34)
    rng = np.random.default_rng(0)
    n_done = 0
    for _ in range(15):  # crosses the 10-step horizon: auto-reset
        obs, rew, dones, _infos = vec.step(rng.uniform(-1, 1, (8, 6)).astype(np.float32))
        assert obs.shape == (8, 34) and np.all(np.isfinite(rew))
        n_done += int(dones.sum())
    assert n_done == 8
    vec.close()
