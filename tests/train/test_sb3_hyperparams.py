"""``lin_<x>`` hyper-parameter schedules (RL Zoo notation): parsing, validation, training, loading."""

from __future__ import annotations

import numpy as np
import pytest

from shoal.baselines.sb3_files import load_model
from shoal.baselines.sb3_hyperparams import parse_schedule, sb3_hyperparams
from shoal.train.cli import make_vec_env, train
from shoal.train.config import apply_overrides, load_config


def short_config() -> dict:
    overrides = ["scenario=ismail2012", "n_timesteps=1024", "n_envs=2", "checkpoint_freq=1024",
                 "eval.freq=100000000", "env_kwargs.duration=5.0", "hyperparams.n_steps=64",
                 "hyperparams.batch_size=128", "hyperparams.n_epochs=1",
                 "hyperparams.learning_rate=lin_0.001", "hyperparams.clip_range=lin_0.2"]  # fmt: skip
    return apply_overrides(load_config("ppo_union-boundary-residual"), overrides)


def test_linear_schedule_decays_from_its_start_to_zero():
    schedule = parse_schedule("f", "lin_0.0003")
    assert schedule(1.0) == pytest.approx(3e-4)
    assert schedule(0.5) == pytest.approx(1.5e-4)
    assert schedule(0.0) == 0.0
    converted = sb3_hyperparams({"learning_rate": "lin_1e-3", "clip_range": 0.2, "n_steps": 64})
    assert converted["clip_range"] == 0.2 and converted["n_steps"] == 64
    assert converted["learning_rate"](0.25) == pytest.approx(2.5e-4)


@pytest.mark.parametrize(
    ("override", "message"),
    [
        ("hyperparams.learning_rate=lin_abc", "learning_rate: 'lin_abc' is not lin_<number>"),
        ("hyperparams.learning_rate=lin_-1", "learning_rate: the start of 'lin_-1' must be a positive"),
        ("hyperparams.learning_rate=lin_inf", "must be a positive finite number"),
        ("hyperparams.learning_rate=cos_0.1", "learning_rate: expected a number or lin_<number>"),
        ("hyperparams.clip_range=lin_0", "clip_range: the start of 'lin_0' must be a positive"),
        ("hyperparams.batch_size=lin_64", "batch_size: expected a number"),
    ],
)
def test_bad_schedules_are_refused_naming_the_field(override, message):
    cfg = load_config("ppo_union-boundary")
    with pytest.raises(ValueError, match=message):
        apply_overrides(cfg, [override])


def test_training_decays_the_learning_rate_and_the_loaded_model_keeps_the_schedule(tmp_path):
    cfg = short_config()
    summary = train(cfg, tmp_path / "run", progress_bar=False)
    assert summary["num_timesteps"] >= cfg["n_timesteps"]
    model = load_model("ppo", tmp_path / "run" / "final_model.zip", env=make_vec_env(cfg, 1, seed=0), config=cfg)
    assert model.lr_schedule(1.0) == pytest.approx(1e-3)
    assert model.lr_schedule(0.5) == pytest.approx(5e-4)
    assert model.clip_range(0.5) == pytest.approx(0.1)
    # The last update ran at progress_remaining = 0: the optimizer holds the decayed rate, not 1e-3.
    assert model.policy.optimizer.param_groups[0]["lr"] == pytest.approx(0.0, abs=1e-12)


def td3_config(*extra: str, noise: bool = True) -> dict:
    cfg = load_config("td3_union-boundary-residual")
    assert cfg["hyperparams"]["noise_type"] == "normal"  # the shipped TD3 configs explore
    if not noise:
        for key in ("noise_type", "noise_std"):
            del cfg["hyperparams"][key]
    overrides = ["scenario=ismail2012", "n_timesteps=768", "n_envs=2", "checkpoint_freq=256",
                 "eval.freq=100000000", "env_kwargs.duration=5.0", "hyperparams.learning_starts=256",
                 "hyperparams.buffer_size=2000", *extra]  # fmt: skip
    return apply_overrides(cfg, overrides)


@pytest.mark.parametrize(
    ("config", "override", "message"),
    [
        ("td3_union-boundary-residual", "hyperparams.noise_type=uniform", "noise_type: expected one of"),
        ("td3_union-boundary-residual", "hyperparams.noise_std=-0.1", "noise_std: expected a positive finite"),
        ("td3_union-boundary-residual", "hyperparams.noise_std=.inf", "noise_std: expected a positive finite"),
        ("ppo_union-boundary", "hyperparams.noise_type=normal", "action noise is for sac and td3"),
        ("td3_union-boundary-residual", "hyperparams.action_noise=0.1", "give noise_type"),
    ],
)
def test_bad_action_noise_is_refused_naming_the_field(config, override, message):
    with pytest.raises(ValueError, match=message):
        apply_overrides(load_config(config), [override])


def test_noise_type_needs_noise_std():
    cfg = load_config("td3_union-boundary-residual")
    del cfg["hyperparams"]["noise_std"]
    with pytest.raises(ValueError, match="go together"):
        apply_overrides(cfg, [])


def test_td3_explores_with_the_configured_noise_and_keeps_it_on_resume(tmp_path, monkeypatch):
    from stable_baselines3.common.noise import NormalActionNoise, VectorizedActionNoise

    from shoal.train import sb3_trainer
    from shoal.train.cli import main

    built: list = []
    real_class, real_load = sb3_trainer.algo_class, sb3_trainer.load_model

    def spy_class(algo):
        cls = real_class(algo)
        return lambda *args, **kwargs: built.append(cls(*args, **kwargs)) or built[-1]

    def spy_load(*args, **kwargs):
        built.append(real_load(*args, **kwargs))
        return built[-1]

    monkeypatch.setattr(sb3_trainer, "algo_class", spy_class)
    monkeypatch.setattr(sb3_trainer, "load_model", spy_load)
    spread = {}
    for name, cfg in (("noisy", td3_config("hyperparams.noise_std=0.3")), ("quiet", td3_config(noise=False))):
        train(cfg, tmp_path / name, progress_bar=False)
        model = built[-1]
        start = model.learning_starts // model.n_envs  # the rows after the random warm-up: the actor's actions
        spread[name] = float(np.std(model.replay_buffer.actions[start : model.replay_buffer.pos]))
    assert spread["noisy"] > 0.2 > 3 * spread["quiet"], spread  # the zero-initialised actor alone barely moves
    def normal_sigma(noise) -> np.ndarray:  # SB3 wraps the noise per environment (VectorizedActionNoise)
        base = noise.base_noise if isinstance(noise, VectorizedActionNoise) else noise
        assert isinstance(base, NormalActionNoise)
        return base._sigma

    assert np.allclose(normal_sigma(built[0].action_noise), 0.3) and built[1].action_noise is None
    assert main(["--resume", str(tmp_path / "noisy"), "--timesteps", "1024", "--no-progress"]) == 0
    assert np.allclose(normal_sigma(built[-1].action_noise), 0.3)
