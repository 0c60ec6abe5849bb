"""Batched UVMS evaluation: several episodes as one world give, record by record and bit for bit,
the numbers of one episode at a time (analytic laws and trained residual policies), a diverged
environment is recorded up to its divergence, and ``shoal-eval --batch`` changes no number."""

from __future__ import annotations

import numpy as np
import pytest

from shoal.baselines import evaluate
from shoal.baselines import uvms_rollout as UR
from shoal.baselines.uvms_policy import DivergedInBatch
from shoal.envs.tasks.scenarios import uvms_scenario
from shoal.envs.uvms_sim import simulate_uvms, simulate_uvms_batch

SEEDS = [4100, 4101, 4102]


def assert_same_record(batched: dict, single: dict) -> None:
    assert batched.keys() == single.keys()
    for k, v in single.items():
        if k == "summary":
            assert same_entries(batched[k], v)
        else:
            assert np.asarray(batched[k]).tobytes() == np.asarray(v).tobytes(), k  # bit for bit


def same_entries(a: dict, b: dict) -> bool:
    return {k: v for k, v in a.items() if k != "wall_s"} == {k: v for k, v in b.items() if k != "wall_s"}


@pytest.mark.parametrize("policy", ["uvms-robust", "uvms-robust-current-ff", "uvms-residual-margin-ppo"])
def test_batched_episodes_equal_single_episodes(policy):
    if policy.endswith("-ppo"):
        pytest.importorskip("stable_baselines3")
    sc = uvms_scenario("uvms-robust-disturbed", duration=0.5)
    batch = UR.evaluate_episodes(sc, policy, [0, 1, 2], SEEDS)
    assert [e["seed"] for e, _ in batch] == SEEDS
    for (entry, rec), seed in zip(batch, SEEDS, strict=True):
        single_entry, single_rec = UR.evaluate_episode(sc, policy, 7, seed)
        assert_same_record(rec, single_rec)
        assert same_entries({**entry, "episode": 7}, single_entry)
    # the episodes differ (a batch is not one episode copied)
    assert not np.array_equal(batch[0][1]["vehicle_position"], batch[1][1]["vehicle_position"])


def test_a_diverged_environment_is_recorded_up_to_its_divergence_while_the_others_go_on():
    def blowup(world):  # a force no plant survives, on environment 1 only, from the third step
        extra = np.zeros((world.n_envs, world.n_dof))
        if world.steps[1] >= 2 * world.substeps:
            extra[1, 0] = 1e300
        return extra

    recs = simulate_uvms_batch("uvms-sim1", 2, duration=0.5, tau_extra=blowup)
    alone = simulate_uvms("uvms-sim1", duration=0.5)
    assert not recs[0]["summary"]["diverged"] and recs[1]["summary"]["diverged"]
    assert_same_record(recs[0], alone)
    assert len(recs[1]["t"]) == 3 and len(recs[0]["t"]) == 11  # 10 steps and the final sample
    np.testing.assert_array_equal(recs[1]["vehicle_position"], alone["vehicle_position"][:3])


def test_a_batch_with_a_diverged_episode_is_run_again_one_by_one(monkeypatch):
    sc = uvms_scenario("uvms-robust-disturbed", duration=0.3)
    calls: list[list[int]] = []
    real = UR._simulate

    def flaky(sc_, policy, seeds):
        calls.append(list(seeds))
        if len(seeds) > 1:
            raise DivergedInBatch("environment 1 diverged")
        return real(sc_, policy, seeds)

    monkeypatch.setattr(UR, "_simulate", flaky)
    out = UR.evaluate_episodes(sc, "uvms-robust", [0, 1], SEEDS[:2])
    assert calls == [SEEDS[:2], [SEEDS[0]], [SEEDS[1]]]
    assert [e["seed"] for e, _ in out] == SEEDS[:2]


def test_model_mismatch_runs_one_plant_per_episode():
    sc = uvms_scenario("uvms-sim1", duration=0.3, model_mismatch=0.2)
    batch = UR.evaluate_episodes(sc, "uvms-adaptive", [0, 1], SEEDS[:2])
    for (_, rec), seed in zip(batch, SEEDS[:2], strict=True):
        assert_same_record(rec, UR.evaluate_episode(sc, "uvms-adaptive", 0, seed)[1])
    assert not np.array_equal(batch[0][1]["vehicle_position"], batch[1][1]["vehicle_position"])


def test_bad_batch_inputs_are_refused():
    sc = uvms_scenario("uvms-sim1", duration=0.1)
    with pytest.raises(ValueError, match="2 episodes for 1 seeds"):
        UR.evaluate_episodes(sc, "uvms-adaptive", [0, 1], [5])
    with pytest.raises(ValueError, match="nominal: expected 2 models, got 1"):
        simulate_uvms_batch("uvms-sim1", 2, duration=0.1, nominal=[sc.params])


def test_a_given_world_is_recorded_as_built_and_building_options_are_refused():
    from shoal.envs.uvms_world import UVMSWorld

    world = UVMSWorld("uvms-sim1", 2)
    world.reset()
    recs = simulate_uvms_batch("uvms-sim1", 2, duration=0.2, world=world, advance=lambda w: w.step())
    assert_same_record(recs[1], simulate_uvms("uvms-sim1", duration=0.2))
    fresh = UVMSWorld("uvms-sim1", 2)
    fresh.reset()
    cases = [({"plant": fresh.plant}, r"\['plant'\] cannot apply"), ({"duration_scale": 2}, "cannot apply"),
             ({"tau_extra": lambda w: None}, "tau_extra"), ({"advance": None}, "callable advance")]
    for bad, message in cases:
        kwargs = {"world": fresh, "advance": lambda w: w.step(), **bad}
        with pytest.raises(ValueError, match=message):
            simulate_uvms_batch("uvms-sim1", 2, duration=0.1, **kwargs)
    with pytest.raises(ValueError, match="freshly reset world of 2 environment"):
        simulate_uvms_batch("uvms-sim1", 2, duration=0.1, world=world, advance=lambda w: w.step())  # stepped
    with pytest.raises(ValueError, match="freshly reset world of 3"):
        simulate_uvms_batch("uvms-sim1", 3, duration=0.1, world=fresh, advance=lambda w: w.step())
    with pytest.raises(ValueError, match="advance= needs the world="):
        simulate_uvms_batch("uvms-sim1", 1, duration=0.1, advance=lambda w: w.step())


def test_a_trained_policy_refuses_a_perturbed_plant():
    pytest.importorskip("stable_baselines3")
    sc = uvms_scenario("uvms-robust", duration=0.1, model_mismatch=0.1)
    with pytest.raises(ValueError, match=r"model_mismatch=0.1 \(a perturbed plant\) is not supported"):
        UR.evaluate_episode(sc, "uvms-residual-margin-ppo", 0, 5)


def test_shoal_eval_batch_changes_no_number(tmp_path):
    kwargs = dict(scenario="uvms-robust-disturbed", policy=["uvms-robust"], episodes=3, seed=4200,
                  overrides={"duration": "0.3"}, plots=False, progress=False)  # fmt: skip
    one = evaluate.run(out=str(tmp_path / "one"), batch=1, **kwargs)
    three = evaluate.run(out=str(tmp_path / "three"), batch=3, **kwargs)
    assert len(one["episodes"]) == len(three["episodes"]) == 3
    for a, b in zip(one["episodes"], three["episodes"], strict=True):
        assert same_entries(a, b)


def test_the_bench_times_uvms_episodes_alone_and_batched():
    from shoal.baselines.bench import bench_uvms_evaluation

    lines = bench_uvms_evaluation("uvms-robust", 2, 1, duration=0.2)
    assert len(lines) == 1 and "s/episode alone" in lines[0] and "in batches of 2" in lines[0]

