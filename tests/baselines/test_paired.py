"""Paired comparison of two result sets (python -m shoal.baselines.paired)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from shoal.baselines import paired
from shoal.baselines.evaluate import run


def test_wilson_interval_known_values() -> None:
    lo, hi = paired.wilson_interval(0, 1000)
    assert lo == pytest.approx(0.0, abs=1e-12) and hi == pytest.approx(0.00383, abs=1e-5)  # "zero in 1,000"
    lo, hi = paired.wilson_interval(200, 200)
    assert lo == pytest.approx(200 / (200 + 1.959963984540054**2)) and hi == 1.0
    lo, hi = paired.wilson_interval(5, 10)
    assert lo == pytest.approx(1 - hi) and lo < 0.5 < hi
    for k, n in [(-1, 5), (6, 5), (0, 0)]:
        with pytest.raises(ValueError, match="wilson_interval"):
            paired.wilson_interval(k, n)


@pytest.fixture(scope="module")
def two_sets(tmp_path_factory):
    base = tmp_path_factory.mktemp("paired")
    kw = dict(scenario="ismail2012-disturbed", policy="adaptive", episodes=3, seed=50, plots=False, progress=False,
              batch=3)  # fmt: skip
    run(**kw, overrides={"duration": 4.0, "safety_filter": "cbf"}, out=base / "with")
    run(**kw, overrides={"duration": 4.0}, out=base / "without")
    return base / "with", base / "without"


def test_compare_pairs_by_seed(two_sets) -> None:
    a, b = (paired.load_episodes(p) for p in two_sets)
    (row,) = paired.compare(a, b)
    assert row["n"] == 3 and row["scenario"] == "ismail2012-disturbed" and row["policy"] == "adaptive"
    ra = np.array([a[("ismail2012-disturbed", "adaptive", s)]["region_error"] for s in (50, 51, 52)])
    rb = np.array([b[("ismail2012-disturbed", "adaptive", s)]["region_error"] for s in (50, 51, 52)])
    assert row["relative_mean"] == pytest.approx(np.mean((ra - rb) / rb))
    assert row["ratio_of_means"] == pytest.approx(ra.mean() / rb.mean() - 1)
    # an episode missing from one set is left out of the pairing
    del b[("ismail2012-disturbed", "adaptive", 51)]
    assert paired.compare(a, b)[0]["n"] == 2


def test_cli_and_bad_input(two_sets, tmp_path, capsys) -> None:
    assert paired.main([str(p) for p in two_sets]) == 0
    assert "n = 3 paired" in capsys.readouterr().out
    with pytest.raises(SystemExit) as exc:
        paired.main([str(two_sets[0]), str(tmp_path)])  # no results.json there
    assert exc.value.code == 2 and "not a shoal-eval results file" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        paired.main([*map(str, two_sets), "--metric", "nope"])
    assert "unknown metric 'nope'" in capsys.readouterr().err
    other = tmp_path / "other"
    other.mkdir()
    (other / "results.json").write_text(json.dumps({"episodes": []}))
    with pytest.raises(SystemExit):
        paired.main([str(two_sets[0]), str(other)])
    assert "share no" in capsys.readouterr().err


def _episode(seed: int, value, success: bool = True) -> dict:
    return {"scenario": "s", "policy": "p", "seed": seed, "time_to_slot": value, "success": success,
            "collision_steps": 0}  # fmt: skip


def test_compare_leaves_out_undefined_relative_changes() -> None:
    with_ = {("s", "p", k): _episode(k, v) for k, v in enumerate([2.0, None, 3.0, 1.0])}
    without = {("s", "p", k): _episode(k, v) for k, v in enumerate([1.0, 2.0, None, 0.0])}
    (row,) = paired.compare(with_, without, "time_to_slot")
    assert row["n"] == 4 and row["n_relative"] == 1  # only seed 0 has two finite values and a nonzero baseline
    assert row["relative_mean"] == pytest.approx(1.0) and row["ratio_of_means"] == pytest.approx(1.0)
    assert "over 1 pairs; 3 without finite values" in paired.format_comparison(row)
    never = {k: {**e, "time_to_slot": None} for k, e in without.items()}
    (row,) = paired.compare(with_, never, "time_to_slot")
    assert row["n_relative"] == 0 and np.isnan(row["relative_mean"])
    assert "undefined (no pair with finite values" in paired.format_comparison(row)
    bad = {k: {**e, "time_to_slot": "fast"} for k, e in without.items()}
    with pytest.raises(ValueError, match="metric 'time_to_slot': not a number in every episode"):
        paired.compare(with_, bad, "time_to_slot")


def test_same_policy_on_other_seeds_is_no_pairing(tmp_path, capsys) -> None:
    for name, seeds in (("a", range(3)), ("b", range(10, 13))):
        (tmp_path / name).mkdir()
        episodes = [_episode(k, 1.0) | {"region_error": 1.0} for k in seeds]
        (tmp_path / name / "results.json").write_text(json.dumps({"episodes": episodes}))
    assert paired.compare(paired.load_episodes(tmp_path / "a"), paired.load_episodes(tmp_path / "b")) == []
    with pytest.raises(SystemExit):
        paired.main([str(tmp_path / "a"), str(tmp_path / "b")])
    assert "share no episode (the same scenario, policy and seed)" in capsys.readouterr().err


@pytest.mark.parametrize(
    "episodes, message",
    [({"rows": []}, "no list of episodes"), ([1, 2], "no list of episodes"), ({"episodes": [3]}, "not a mapping"),
     ({"episodes": [{"scenario": "s", "policy": "p", "seed": 1, "collision_steps": 0}]}, "success must be of type"),
     ({"episodes": [_episode(1, 1.0) | {"success": "false"}]}, "success must be of type bool, got 'fal"),
     ({"episodes": [_episode(1, 1.0) | {"collision_steps": None}]}, "collision_steps must be of type int"),
     ({"episodes": [_episode(1, 1.0) | {"collision_steps": -2}]}, "collision_steps must be >= 0"),
     ({"episodes": [_episode(1, 1.0) | {"seed": True}]}, "seed must be of type int"),
     ({"episodes": [_episode(1, 1.0), _episode(1, 2.0)]}, "appears twice")],
)  # fmt: skip
def test_malformed_result_sets_are_one_line_errors(tmp_path, capsys, episodes, message) -> None:
    (tmp_path / "bad").mkdir()
    (tmp_path / "bad" / "results.json").write_text(json.dumps(episodes))
    with pytest.raises(ValueError, match=message):
        paired.load_episodes(tmp_path / "bad")
    with pytest.raises(SystemExit) as exc:
        paired.main([str(tmp_path / "bad"), str(tmp_path / "bad")])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and "Traceback" not in err


def test_an_identity_key_is_not_a_metric() -> None:
    sets = {("s", "p", 1): _episode(1, 1.0)}
    with pytest.raises(ValueError, match="not a metric"):
        paired.compare(sets, sets, "seed")
