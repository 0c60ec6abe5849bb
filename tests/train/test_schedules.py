"""``lin_<x>`` hyper-parameter schedules (RL Zoo notation): parsing, validation, training, loading."""

from __future__ import annotations

import pytest

from shoal.baselines.sb3_files import load_model
from shoal.baselines.sb3_schedules import parse_schedule, sb3_hyperparams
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
