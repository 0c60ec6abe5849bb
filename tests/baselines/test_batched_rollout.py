"""Batched evaluation: several seeds stepped as one world give, record by record, the
numbers of the single-episode loop (bit for bit), on every backend, and bad input fails
before any work."""

from __future__ import annotations

import json

import numpy as np
import pytest

from shoal.baselines import evaluate
from shoal.baselines.ray_backend import Task, chunks
from shoal.baselines.rollout import ZeroController, rollout, rollouts
from shoal.baselines.systems import SYSTEMS, evaluate_episodes, run_episodes
from shoal.envs.tasks.scenarios import get_scenario

SEEDS = [7000, 7001, 7002]


def assert_same_record(batched: dict, single: dict) -> None:
    assert batched.keys() == single.keys()
    for k, v in single.items():
        if isinstance(v, np.ndarray):
            assert batched[k].shape == v.shape and np.array_equal(batched[k], v, equal_nan=True), k
            assert batched[k].tobytes() == v.tobytes(), k  # bit for bit, signed zeros included
        else:
            assert batched[k] == v, k


@pytest.mark.parametrize(
    ("scenario", "policy", "overrides"),
    [
        ("ismail2012-disturbed", "adaptive", {"duration": 2.0, "safety_filter": "cbf"}),
        ("ismail2012-obstacles-disturbed", "adaptive", {"duration": 2.0, "safety_filter": "cbf"}),
        ("ismail2012-disturbed", "pd", {"duration": 2.0, "safety_filter": "cbf", "link_rate": 1.0,
                                        "link_latency": 1.0, "link_drop": 0.2}),
        ("ismail2012-scaling", "adaptive", {"duration": 2.0, "initial_position_noise": 0.05}),
        ("ismail2012-randomized", "oracle", {"duration": 1.0}),
    ],
)  # fmt: skip
def test_batched_records_equal_single_episode_records(scenario, policy, overrides) -> None:
    batch = rollouts(scenario, policy, SEEDS, overrides=overrides)
    assert len(batch) == len(SEEDS)
    for seed, rec in zip(SEEDS, batch, strict=True):
        assert_same_record(rec, rollout(scenario, policy, seed, overrides=overrides))
    # the episodes differ from each other (a batch is not one episode copied)
    assert not np.array_equal(batch[0]["position"], batch[1]["position"])


def test_batched_trained_residual_policy_equals_single_episodes() -> None:
    pytest.importorskip("stable_baselines3")
    ov = {"duration": 1.0, "safety_filter": "cbf"}
    batch = rollouts("ismail2012-disturbed", "residual-ppo", SEEDS[:2], overrides=ov)
    for seed, rec in zip(SEEDS[:2], batch, strict=True):
        assert_same_record(rec, rollout("ismail2012-disturbed", "residual-ppo", seed, overrides=ov))


class Blowup(ZeroController):
    """A huge force on the vehicles of every environment whose vehicle 0 starts north of
    1.35 m: those episodes diverge, the others do not."""

    name = "blowup"

    def reset(self, batch_shape, rng=None, nominal=None) -> None:
        super().reset(batch_shape, rng, nominal)
        self.north0 = None

    def compute(self, state, reference, t):
        if self.north0 is None:
            self.north0 = state.position[:, 0, 0].copy()
        tau = np.zeros((*state.batch_shape, 6))
        tau[self.north0 > 1.35] = 1e150
        return tau


def test_a_diverging_episode_in_a_batch_gives_the_single_episode_records() -> None:
    ov = {"duration": 2.0, "initial_position_noise": 0.1}
    seeds = list(range(20, 26))
    with np.errstate(all="ignore"):  # the diverging episodes overflow
        singles = [rollout("ismail2012", Blowup(), s, overrides=ov) for s in seeds]
        batch = rollouts("ismail2012", Blowup(), seeds, overrides=ov)
    assert {r["diverged"] for r in singles} == {True, False}  # the batch mixes both kinds
    for rec, single in zip(batch, singles, strict=True):
        assert_same_record(rec, single)


class Overflow(ZeroController):
    """A law whose force overflows to inf at step ``at`` in the environments whose vehicle 0
    starts north of 1.35 m (a gain of 1e300 does this at the first step)."""

    name = "overflow"

    def __init__(self, at: int) -> None:
        super().__init__()
        self.at = at

    def reset(self, batch_shape, rng=None, nominal=None) -> None:
        super().reset(batch_shape, rng, nominal)
        self.north0, self.calls = None, 0

    def compute(self, state, reference, t):
        if self.north0 is None:
            self.north0 = state.position[:, 0, 0].copy()
        tau = np.zeros((*state.batch_shape, 6))
        if self.calls == self.at:
            tau[self.north0 > 1.35] = np.inf
        self.calls += 1
        return tau


def test_a_policy_force_that_overflows_ends_its_episode_as_diverged() -> None:
    ov = {"duration": 1.0, "initial_position_noise": 0.1}
    seeds = list(range(20, 26))
    singles = [rollout("ismail2012", Overflow(at=7), s, overrides=ov) for s in seeds]
    assert {r["diverged"] for r in singles} == {True, False}
    for rec in singles:  # recorded up to the step before the non-finite force, which is not applied
        assert rec["n_steps"] == (7 if rec["diverged"] else 20)
        assert np.all(np.isfinite(rec["tau"])) and np.all(np.isfinite(rec["position"]))
    for rec, single in zip(rollouts("ismail2012", Overflow(at=7), seeds, overrides=ov), singles, strict=True):
        assert_same_record(rec, single)


def test_a_policy_force_that_is_non_finite_at_the_start_is_a_clear_error() -> None:
    msg = "policy 'overflow' gave a non-finite force at the start of scenario 'ismail2012'"
    with pytest.raises(ValueError, match=msg):
        rollouts("ismail2012", Overflow(at=0), [20, 21, 22], overrides={"duration": 1.0, "initial_position_noise": 0.1})
    with np.errstate(all="ignore"), pytest.raises(ValueError, match="non-finite force at the start"):
        rollout("ismail2012", "adaptive", 0, overrides={"duration": 1.0, "k_out": 1e300})  # the law overflows


def test_evaluation_is_the_same_for_any_batch(tmp_path) -> None:
    kw = dict(scenario="ismail2012-obstacles-disturbed", policy=["adaptive", "pd"], episodes=5, seed=3,
              overrides={"duration": 1.5, "safety_filter": "cbf"}, plots=False, progress=False)  # fmt: skip
    one = evaluate.run(**kw, batch=1)
    several = evaluate.run(**kw, batch=2, out=tmp_path / "b2")
    strip = lambda res: [{k: v for k, v in ep.items() if k != "wall_s"} for ep in res["episodes"]]  # noqa: E731
    assert json.dumps(strip(one)) == json.dumps(strip(several))
    assert [ep["seed"] for ep in several["episodes"]] == [3, 4, 5, 6, 7] * 2
    assert len(several["rows"]) == 2


def test_evaluate_episodes_and_run_episodes() -> None:
    sc = get_scenario("ismail2012", duration=0.5, initial_position_noise=0.05)
    batched = evaluate_episodes(sc, "adaptive", [0, 1], [11, 12])
    one_by_one = [SYSTEMS["auv"].episode(sc, "adaptive", e, s) for e, s in [(0, 11), (1, 12)]]
    for (a, _), (b, _) in zip(batched, one_by_one, strict=True):
        assert {k: v for k, v in a.items() if k != "wall_s"} == {k: v for k, v in b.items() if k != "wall_s"}
    assert len({a["wall_s"] for a, _ in batched}) == 1  # the batch's time, shared
    assert run_episodes(SYSTEMS["auv"], sc, "adaptive", [0], [11])[0][0]["seed"] == 11
    with pytest.raises(ValueError, match="2 episodes for 1 seeds"):
        evaluate_episodes(sc, "adaptive", [0, 1], [11])


def test_ray_chunks_group_consecutive_tasks_of_one_pair() -> None:
    a, b = get_scenario("ismail2012"), get_scenario("ismail2012-noise")
    tasks = [Task(sc, pol, e, 100 + e, False) for sc in (a, b) for pol in ("adaptive", "pd") for e in range(3)]
    todo = [i for i in range(len(tasks)) if i != 1]  # task 1 already has a file
    got = chunks(todo, tasks, 2)
    assert got == [[0, 2], [3, 4], [5], [6, 7], [8], [9, 10], [11]]
    assert chunks(todo, tasks, 1) == [[i] for i in todo]
    assert [i for c in chunks(todo, tasks, 100) for i in c] == todo


@pytest.mark.parametrize("batch", [0, -2, 1.5, True, "4"])
def test_bad_batch_is_rejected_before_any_work(batch, tmp_path) -> None:
    with pytest.raises(ValueError, match="batch"):
        evaluate.run("ismail2012", "adaptive", episodes=2, batch=batch, out=tmp_path / "x", progress=False)
    assert not (tmp_path / "x").exists()


def test_cli_rejects_a_bad_batch(capsys) -> None:
    with pytest.raises(SystemExit) as exc:
        evaluate.main(["--episodes", "2", "--batch", "0", "--out", "unused"])
    assert exc.value.code == 2 and "--batch" in capsys.readouterr().err


def test_rollouts_needs_seeds() -> None:
    with pytest.raises(ValueError, match="no seeds"):
        rollouts("ismail2012", "adaptive", [])


def test_a_trained_policy_on_another_observation_layout_fails_clearly() -> None:
    pytest.importorskip("stable_baselines3")
    with pytest.raises(ValueError, match=r"trained on observations of 40 values.*'ismail2012-obstacles' gives 43"):
        rollout("ismail2012-obstacles", "residual-ppo", 0, overrides={"duration": 0.2})
