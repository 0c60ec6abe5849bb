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
