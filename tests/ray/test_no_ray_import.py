"""Importing shoal (and using it without Ray) never imports Ray."""

from __future__ import annotations

import subprocess
import sys

import pytest

from shoal.baselines.evaluate import main, run
from shoal.baselines.rollout import check_policy

CODE = """
import sys
import shoal.envs, shoal.envs.union_boundary_v0, shoal.controllers
import shoal.baselines.evaluate, shoal.baselines.rollout, shoal.baselines.ray_backend, shoal.baselines.rllib_policy
import shoal.train.cli, shoal.train.config, shoal.train.rllib_backend, shoal.train.sweep
from shoal.baselines.evaluate import run
run("ismail2012", ["adaptive"], overrides={"duration": 0.5}, progress=False)
try:
    run("ismail2012", ["rllib:/no/such/checkpoint"], progress=False)
except ValueError:
    pass
loaded = sorted(m for m in sys.modules if m == "ray" or m.startswith("ray."))
print("LOADED", loaded)
assert not loaded, loaded
"""


def test_importing_shoal_does_not_import_ray():
    out = subprocess.run([sys.executable, "-c", CODE], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr
    assert "LOADED []" in out.stdout


def test_missing_rllib_checkpoint_fails_before_simulating(tmp_path):
    with pytest.raises(ValueError, match="does not exist"):
        check_policy(f"rllib:{tmp_path / 'nope'}")
    (tmp_path / "empty").mkdir()
    with pytest.raises(ValueError, match="neither an RLlib checkpoint"):
        run("ismail2012", [f"rllib:{tmp_path / 'empty'}"], progress=False)
    with pytest.raises(ValueError, match="known policies"):
        check_policy("rlib:typo")


def test_cli_rejects_bad_backend_options(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["--backend", "spark"])
    assert exc.value.code == 2 and "known backends" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--num-cpus", "2"])
    assert "--backend ray only" in capsys.readouterr().err
