"""``keep_checkpoints``: every checkpoint of an SB3 run also published whole as a policy folder."""

from __future__ import annotations

import numpy as np
import pytest
import yaml

from shoal.baselines.sb3_files import load_model
from shoal.baselines.sb3_policy import resolve_policy_dir
from shoal.train.cli import make_vec_env, train
from shoal.train.config import apply_overrides, load_config, validate_config
from shoal.train.sb3_trainer import publish_snapshot


def tiny(keep: bool | None) -> dict:
    overrides = ["scenario=ismail2012", "n_timesteps=1024", "n_envs=2", "checkpoint_freq=256",
                 "eval.freq=100000000", "env_kwargs.duration=5.0", "hyperparams.n_steps=64",
                 "hyperparams.batch_size=128", "hyperparams.n_epochs=1"]  # fmt: skip
    if keep is not None:
        overrides.append(f"keep_checkpoints={str(keep).lower()}")
    return apply_overrides(load_config("ppo_union-boundary-residual"), overrides)


@pytest.fixture(scope="module")
def kept(tmp_path_factory):
    run = tmp_path_factory.mktemp("keep") / "run"
    train(tiny(True), run, progress_bar=False)
    return run


def test_every_checkpoint_is_a_policy_folder(kept):
    snaps = sorted((kept / "checkpoints").glob("step-*"), key=lambda p: int(p.name[5:]))
    steps = [int(p.name[5:]) for p in snaps]
    # PPO collects n_steps x (n_envs x 4 vehicles) = 512 agent-steps per rollout; a snapshot is taken when
    # a rollout starts (after the update), at most every 256 steps, and at the end: the final model
    assert steps == [512, 1024], steps
    for snap in snaps:
        assert sorted(p.name for p in snap.iterdir()) == ["config.yaml", "model.zip", "vecnormalize.npz"]
        assert resolve_policy_dir(f"sb3:{snap}") == snap  # what shoal-eval --policy sb3:... accepts
        assert yaml.safe_load((snap / "config.yaml").read_text()) == yaml.safe_load((kept / "config.yaml").read_text())
    assert not [p for p in (kept / "checkpoints").iterdir() if p.name.startswith(".")]  # no temporary folder left


def test_the_last_snapshot_is_the_final_model(kept):
    cfg = tiny(True)
    env = make_vec_env(cfg, 1, seed=3, training=False)
    last = load_model("ppo", kept / "final_model.zip", env=env, config=cfg)
    snap = load_model("ppo", kept / "checkpoints" / "step-1024" / "model.zip", env=env, config=cfg)
    for a, b in zip(last.policy.parameters(), snap.policy.parameters(), strict=True):
        np.testing.assert_array_equal(a.detach().numpy(), b.detach().numpy())
    stats = [np.load(kept / name) for name in ("final_vecnormalize.npz", "checkpoints/step-1024/vecnormalize.npz")]
    assert sorted(stats[0].files) == sorted(stats[1].files)
    for key in stats[0].files:
        np.testing.assert_array_equal(stats[0][key], stats[1][key])


def test_an_existing_snapshot_is_never_overwritten(kept):
    class Stub:  # publish_snapshot returns before touching the model when the folder exists
        num_timesteps = 1024

    before = (kept / "checkpoints" / "step-1024" / "model.zip").read_bytes()
    assert publish_snapshot(Stub(), kept) is None
    assert (kept / "checkpoints" / "step-1024" / "model.zip").read_bytes() == before


def test_off_by_default(tmp_path):
    assert "keep_checkpoints" not in load_config("ppo_union-boundary-residual")
    run = tmp_path / "run"
    train(tiny(None), run, progress_bar=False)
    assert not list((run / "checkpoints").glob("step-*"))


@pytest.mark.parametrize("bad", ["yes", 1, None])
def test_keep_checkpoints_must_be_a_boolean(bad):
    cfg = dict(tiny(None), keep_checkpoints=bad)
    with pytest.raises(ValueError, match=r"config\.keep_checkpoints: expected true or false"):
        validate_config(cfg)
