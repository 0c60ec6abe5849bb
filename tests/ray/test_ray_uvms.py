"""``shoal-eval --backend ray`` runs UVMS grids too: the same numbers and files as the local backend."""

from __future__ import annotations

import json

import pytest

from shoal.baselines import ray_backend
from shoal.baselines.evaluate import run

pytestmark = pytest.mark.ray

SHORT = {"duration": 0.05}


def test_uvms_grid_on_ray_matches_local(ray_local, tmp_path):
    args = ("uvms-sim1,uvms-robust", "uvms-adaptive,uvms-robust-stable")
    local = run(*args, overrides=SHORT, out=None, plots=False, progress=False)
    res, stats = ray_backend.run_grid(*args, overrides=SHORT, out=tmp_path, plots=False, progress=False)
    assert stats["tasks"] == 4 and len(stats["executed"]) == 4
    assert res["config"]["system"] == "uvms"
    strip = ("wall_s",)
    for a, b in zip(local["episodes"], res["episodes"], strict=True):
        assert {k: v for k, v in a.items() if k not in strip} == {k: v for k, v in b.items() if k not in strip}
    stored = json.loads((tmp_path / "results.json").read_text())
    assert [r["policy"] for r in stored["rows"]] == [r["policy"] for r in local["rows"]]
    _, again = ray_backend.run_grid(*args, overrides=SHORT, out=tmp_path, plots=False, progress=False, overwrite=True)
    assert len(again["skipped"]) == 4 and not again["executed"]  # rerun: every task already done
