"""shoal-train --env uvms: tiny residual runs on uvms-robust-disturbed, resume, evaluation, bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest
import yaml

from shoal.baselines import uvms_rollout as UR
from shoal.baselines.uvms_policy import UVMS_SHIPPED, UVMS_SHIPPED_ABOUT, UVMSTrainedPolicy, resolve_trained_policy
from shoal.envs.tasks.scenarios import get_scenario
from shoal.envs.uvms_vec_env import UVMSVecEnv
from shoal.train.cli import main, make_vec_env
from shoal.train.config import apply_overrides, load_config
from shoal.train.curves import learning_curve

TINY = [
    "n_envs=2",
    "n_timesteps=32",
    "checkpoint_freq=16",
    "eval.freq=16",
    "eval.episodes=2",
    "hyperparams.n_steps=8",
    "hyperparams.batch_size=16",
    "hyperparams.n_epochs=1",
    "env_kwargs.duration=0.25",
]


def tiny_config(*extra: str) -> dict:
    return apply_overrides(load_config("ppo_uvms-residual"), [*TINY, *extra])


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """One tiny residual run (trained through the CLI, the way a user starts one)."""
    out = tmp_path_factory.mktemp("uvms") / "run"
    args = ["--env", "uvms", "--residual", "--out", str(out), "--no-progress"]
    assert main(args + [f"--set={s}" for s in TINY]) == 0
    return out


def test_shipped_configs_validate_and_build_the_uvms_vec_env():
    shipped = ("ppo_uvms-residual", "ppo_uvms", "ppo_uvms-residual-margin", "ppo_uvms-residual-fast",
               "td3_uvms-residual", "sac_uvms-residual", "ppo_uvms-residual-dob",
               "ppo_uvms-residual-linear", "ppo_uvms-residual-linear-euler")  # fmt: skip
    for name in shipped:
        cfg = load_config(name)
        assert cfg["env"] == "uvms" and cfg["scenario"] == "uvms-robust-disturbed"
        venv = make_vec_env(cfg, 2, seed=0, training=False)
        assert isinstance(venv.unwrapped, UVMSVecEnv)
        core = venv.unwrapped.core
        assert core.action_mode == ("residual" if cfg["residual"] else "force")
        for key in ("vehicle_margin", "margin_weight", "inside_bonus",  # the reward and feature keys reach the core
                    "offset_integral_time", "disturbance_observer_time"):  # fmt: skip
            assert getattr(core, key) == cfg["env_kwargs"].get(key, 0.0), (name, key)
        venv.close()


def test_the_linear_config_builds_an_affine_policy_that_starts_at_the_printed_law():
    from stable_baselines3 import PPO

    from shoal.train.residual import zero_init_policy_output

    cfg = load_config("ppo_uvms-residual-linear")
    venv = make_vec_env(cfg, 2, seed=0, training=False)
    model = PPO(cfg["policy"], venv, policy_kwargs=cfg["hyperparams"]["policy_kwargs"], seed=0)
    assert len(model.policy.mlp_extractor.policy_net) == 0 and len(model.policy.mlp_extractor.value_net) == 4
    assert model.policy.action_net.in_features == venv.observation_space.shape[0]  # the observation itself
    zero_init_policy_output(model)
    action, _ = model.predict(venv.reset(), deterministic=True)
    assert np.all(action == 0.0)
    venv.close()


def test_the_shipped_uvms_policy_is_its_config_s_run_and_is_evaluated_on_rk4():
    """``uvms-residual-ppo`` was trained on the semi-implicit Euler plant by the config its RESULTS.md names;
    ``shoal-eval`` steps it on the evaluated scenario's plant (RK4 by default), not on its training plant."""
    folder = resolve_trained_policy("uvms-residual-ppo")
    shipped = yaml.safe_load((folder / "config.yaml").read_text())
    assert shipped == load_config("ppo_uvms-residual-linear-euler")  # the RESULTS.md command reproduces it
    assert shipped["env_kwargs"]["scenario_options"]["integrator"] == "semi-implicit-euler"
    assert shipped["hyperparams"]["policy_kwargs"]["net_arch"]["pi"] == []  # affine
    sc = UR.resolve("uvms-robust-disturbed", "uvms-residual-ppo", {"duration": "0.1"})[0][0]
    assert sc.integrator == "rk4"
    UR.evaluate_episode(sc, "uvms-residual-ppo", 0, 2_000_000)
    agent = UR._agent("uvms-residual-ppo")
    assert agent.core.world.scenario.integrator == "rk4"


def test_tiny_run_writes_the_run_folder(run):
    for name in ("config.yaml", "final_model.zip", "final_vecnormalize.npz", "best_model.zip", "evaluations.npz",
                 "checkpoints/last.zip", "checkpoints/state.json", "summary.json"):  # fmt: skip
        assert (run / name).is_file(), name
    assert any((run / "tb").rglob("events.out.tfevents.*"))
    cfg = yaml.safe_load((run / "config.yaml").read_text())
    assert cfg["env"] == "uvms" and cfg["residual"] is True
    with np.load(run / "evaluations.npz") as log:
        assert log["results"].shape == (2, 2)  # two evaluations of the two held-out episodes
        assert np.all(log["ep_lengths"] == 5)  # 0.25 s of 0.05 s steps
    state = json.loads((run / "checkpoints" / "state.json").read_text())
    assert state["num_timesteps"] >= 32
    curve = learning_curve(run)  # one slot per UVMS environment
    assert curve["n_episodes"].tolist() == [2, 2] and np.all(curve["low"] <= curve["mean"])


def test_resume_continues_and_refuses_changes(run, tmp_path):
    import shutil

    copy = tmp_path / "run"
    shutil.copytree(run, copy)
    assert main(["--resume", str(copy), "--timesteps", "48", "--no-progress"]) == 0
    assert json.loads((copy / "checkpoints" / "state.json").read_text())["num_timesteps"] >= 48
    with np.load(copy / "evaluations.npz") as log:
        assert len(log["timesteps"]) == 3 and log["timesteps"][-1] >= 48
    assert main(["--resume", str(copy), "--env", "uvms"]) == 2
    assert main(["--resume", str(copy), "--timesteps", "16"]) == 2  # fewer steps than done


def test_zero_residual_policy_is_the_printed_law_and_a_trained_one_stays_in_step(run, monkeypatch):
    cases, policies = UR.resolve("uvms-robust-disturbed", ["uvms-robust", f"sb3:{run}"], {"duration": "0.3"})
    base, _ = UR.evaluate_episode(cases[0], "uvms-robust", 0, 2_000_000)
    agent = UR._agent(policies[1])
    monkeypatch.setattr(agent.model, "predict", lambda obs, deterministic=True: (np.zeros((1, 9)), None))
    zero, _ = UR.evaluate_episode(cases[0], policies[1], 0, 2_000_000)
    skip = ("policy", "wall_s")
    assert {k: v for k, v in zero.items() if k not in skip} == {k: v for k, v in base.items() if k not in skip}
    push = np.array([[1.0, 0.0, -1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]])
    monkeypatch.setattr(agent.model, "predict", lambda obs, deterministic=True: (push, None))
    pushed, _ = UR.evaluate_episode(cases[0], policies[1], 0, 2_000_000)
    assert pushed["energy_vehicle"] != base["energy_vehicle"]
    assert pushed["vehicle_final_distance"] != base["vehicle_final_distance"]


def test_other_seeds_are_other_episodes():
    cases, _ = UR.resolve("uvms-robust-disturbed", "uvms-robust", {"duration": "0.2"})
    a, _ = UR.evaluate_episode(cases[0], "uvms-robust", 0, 5)
    b, _ = UR.evaluate_episode(cases[0], "uvms-robust", 0, 6)
    assert a["energy_vehicle"] != b["energy_vehicle"]
    again, _ = UR.evaluate_episode(cases[0], "uvms-robust", 0, 5)
    assert again["energy_vehicle"] == a["energy_vehicle"]


def test_shipped_policies_run_and_a_missing_one_is_named(monkeypatch):
    sc = UR.resolve("uvms-robust-disturbed", "uvms-robust", {"duration": "0.5"})[0][0]
    base, _ = UR.evaluate_episode(sc, "uvms-robust", 0, 2_000_000)
    assert set(UVMS_SHIPPED) == {"uvms-residual-ppo", "uvms-residual-mlp-ppo", "uvms-residual-margin-ppo"}
    listed = UR.listing()
    for name, about in UVMS_SHIPPED_ABOUT.items():  # each listed with its own line
        assert f"  {name}: {about}" in listed
    for name in UVMS_SHIPPED:
        ours, _ = UR.evaluate_episode(sc, name, 0, 2_000_000)  # raises if the worlds drift apart
        assert ours["energy_vehicle"] != base["energy_vehicle"] and np.isfinite(ours["vehicle_final_distance"])
    monkeypatch.setitem(UVMS_SHIPPED, "uvms-missing", "no_such_folder")
    with pytest.raises(ValueError, match="not shipped"):
        resolve_trained_policy("uvms-missing")


def test_trained_policy_errors(run, tmp_path):
    with pytest.raises(ValueError, match=r"config\.yaml"):
        UR.resolve_policy(f"sb3:{tmp_path}")
    with pytest.raises(ValueError, match="trained on env 'union-boundary'"):
        UR.resolve_policy("residual-ppo")  # the shipped multi-AUV policy is not a UVMS one
    forced = tmp_path / "force"
    forced.mkdir()
    cfg = yaml.safe_load((run / "config.yaml").read_text())
    (forced / "config.yaml").write_text(yaml.safe_dump(dict(cfg, residual=False)))
    (forced / "final_model.zip").write_bytes((run / "final_model.zip").read_bytes())
    (forced / "final_vecnormalize.npz").write_bytes((run / "final_vecnormalize.npz").read_bytes())
    with pytest.raises(ValueError, match="residual policies only"):
        UR.resolve_policy(f"sb3:{forced}")
    with pytest.raises(ValueError, match="unknown UVMS policy"):
        UR.resolve_policy("uvms-nonsense")
    assert isinstance(UR._agent(f"sb3:{run}"), UVMSTrainedPolicy)
    from shoal.baselines.evaluate import run as evaluate

    with pytest.raises(ValueError, match="trained on env 'uvms'"):  # a UVMS policy on a multi-AUV scenario
        evaluate(scenario="ismail2012", policy=f"sb3:{run}", out=tmp_path / "res")
    assert not (tmp_path / "res").exists()


@pytest.mark.parametrize(
    "override, match",
    [
        ("scenario=ismail2012", "unknown UVMS training scenario"),
        ("env=submarine", "config.env"),
        ("env_kwargs.action_mode=force", "action_mode"),
        ("env_kwargs.bogus=1", "bogus"),
        ("env_kwargs.residual_scale=[1, 2]", "residual_scale"),
        ("env_kwargs.scenario_options.disturbance.sensor_noise=-1", "sensor_noise"),
        ("env_kwargs.duration=-1", "duration"),
    ],
)
def test_bad_uvms_configs_are_refused_before_any_work(override, match, tmp_path):
    with pytest.raises(ValueError, match=match):
        tiny_config(override)
    out = tmp_path / "never"
    assert main(["--env", "uvms", "--residual", "--out", str(out), "--set", override]) == 2
    assert not out.exists()


def test_multi_auv_scenarios_keep_their_env(tmp_path):
    with pytest.raises(ValueError, match="unknown UVMS training scenario"):
        apply_overrides(load_config("ppo_union-boundary-residual"), ["env=uvms"])
    cases, _ = UR.resolve("uvms-robust-disturbed", "uvms-robust")
    assert cases[0].to_dict()["disturbance"]["current_speed"] == [0.15, 0.45]
    assert get_scenario("uvms-robust").disturbance is None
