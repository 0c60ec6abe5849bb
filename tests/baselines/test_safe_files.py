"""Nothing a user points shoal at is unpickled without an opt-in (issue 14, item 1).

Hostile fixtures try to create a marker file when unpickled; every test asserts that the
marker never appears and that the error names the file and the flag."""

from __future__ import annotations

import base64
import json
import pickle
import shutil
import zipfile

import numpy as np
import pytest
import yaml

from shoal.baselines import sb3_files
from shoal.baselines.evaluate import main as eval_main
from shoal.baselines.rollout import check_policy, rollout
from shoal.baselines.sb3_policy import shipped_dir
from shoal.baselines.trust import UntrustedFile, trusting
from shoal.train.config import apply_overrides, load_config
from shoal.train.residual import zero_init_policy_output
from shoal.train.sb3_trainer import make_vec_env


class _Marker:
    """Unpickling this creates ``path`` (what an attacker's payload would do)."""

    def __init__(self, path) -> None:
        self.path = str(path)

    def __reduce__(self):
        return (open, (self.path, "w"))


def _tiny_config():
    cfg = load_config("ppo_union-boundary-residual")
    return apply_overrides(cfg, ["scenario=ismail2012", "n_envs=1", "hyperparams.n_steps=64",
                                 "hyperparams.batch_size=64", "hyperparams.n_epochs=1"])  # fmt: skip


@pytest.fixture(scope="module")
def policy_dir(tmp_path_factory):
    """A fresh residual policy folder in the new format (model zip + .npz statistics)."""
    from stable_baselines3 import PPO

    run = tmp_path_factory.mktemp("policy")
    cfg = _tiny_config()
    venv = make_vec_env(cfg, 1, seed=0)
    model = PPO("MlpPolicy", venv, **cfg["hyperparams"])
    zero_init_policy_output(model)
    model.save(run / "final_model.zip")
    sb3_files.save_vecnormalize(venv, run / "final_vecnormalize.npz")
    (run / "config.yaml").write_text(yaml.safe_dump(cfg))
    return run


def _eval_exit(argv):
    with pytest.raises(SystemExit) as info:
        eval_main(argv)
    return info.value.code


def test_new_format_loads_without_opt_in(policy_dir):
    rec = rollout("ismail2012", f"sb3:{policy_dir}", seed=1, overrides={"duration": 1.0})
    assert np.isfinite(rec["position"]).all()
    with np.load(policy_dir / "final_vecnormalize.npz", allow_pickle=False) as data:
        assert "obs_mean" in data.files and data["obs_mean"].dtype == np.float64


def test_shipped_model_needs_no_opt_in():
    folder = shipped_dir("residual-ppo")
    assert not list(folder.glob("*.pkl"))
    assert (folder / "best_vecnormalize.npz").is_file()
    check_policy("residual-ppo")  # no UntrustedFile


def test_hostile_vecnormalize_pickle_is_refused(policy_dir, tmp_path, capsys):
    crafted = tmp_path / "crafted"
    shutil.copytree(policy_dir, crafted)
    marker = tmp_path / "marker"
    (crafted / "final_vecnormalize.npz").unlink()
    (crafted / "final_vecnormalize.pkl").write_bytes(pickle.dumps(_Marker(marker)))
    code = _eval_exit(["--policy", f"sb3:{crafted}", "--no-plots", "--quiet", "--out", str(tmp_path / "out"),
                       "--set", "duration=1"])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2 and "--trust-pickle" in err and "final_vecnormalize.pkl" in err and "Traceback" not in err
    assert not marker.exists()
    assert not (tmp_path / "out" / "results.json").exists()


def test_hostile_npz_with_object_array_is_refused(policy_dir, tmp_path):
    crafted = tmp_path / "crafted"
    shutil.copytree(policy_dir, crafted)
    marker = tmp_path / "marker"
    np.savez(crafted / "final_vecnormalize.npz", settings=np.array([_Marker(marker)], dtype=object))
    with pytest.raises(ValueError, match="corrupt or not shoal's format"):
        rollout("ismail2012", f"sb3:{crafted}", seed=1, overrides={"duration": 1.0})
    assert not marker.exists()


def _rewrite_data(src, dst, edit):
    with zipfile.ZipFile(src) as zin, zipfile.ZipFile(dst, "w") as zout:
        for item in zin.infolist():
            raw = zin.read(item.filename)
            if item.filename == "data":
                data = json.loads(raw)
                edit(data)
                raw = json.dumps(data).encode()
            zout.writestr(item, raw)


@pytest.mark.parametrize("key", ["observation_space", "policy_class", "lr_schedule", "clip_range", "evil_entry"])
def test_hostile_sb3_zip_runs_no_code(policy_dir, tmp_path, key):
    """Each pickled entry of the zip's data JSON replaced by a payload: never unpickled."""
    crafted = tmp_path / "crafted"
    shutil.copytree(policy_dir, crafted)
    marker = tmp_path / "marker"
    payload = {":type:": "<class 'x'>", ":serialized:": base64.b64encode(pickle.dumps(_Marker(marker))).decode()}
    _rewrite_data(policy_dir / "final_model.zip", crafted / "final_model.zip", lambda d: d.__setitem__(key, payload))
    if key == "evil_entry":  # an entry shoal does not know: refused, not unpickled
        with pytest.raises(ValueError, match="does not unpickle"):
            rollout("ismail2012", f"sb3:{crafted}", seed=1, overrides={"duration": 1.0})
    else:  # a known entry: rebuilt from the config and the env, the payload ignored
        rec = rollout("ismail2012", f"sb3:{crafted}", seed=1, overrides={"duration": 1.0})
        assert np.isfinite(rec["position"]).all()
    assert not marker.exists()


def test_trusted_legacy_pickle_and_migration_agree(policy_dir, tmp_path, capsys):
    """An old run (pickled statistics) reads under --trust-pickle; migrating gives the same numbers."""
    from stable_baselines3.common.vec_env import VecNormalize

    legacy = tmp_path / "legacy"
    shutil.copytree(policy_dir, legacy)
    cfg = yaml.safe_load((legacy / "config.yaml").read_text())
    vn = sb3_files.load_vecnormalize(legacy / "final_vecnormalize.npz", make_vec_env(dict(cfg, normalize={}), 1, 0))
    assert isinstance(vn, VecNormalize)
    vn.obs_rms.mean = vn.obs_rms.mean + 0.25  # statistics that change the actions
    venv, vn.venv = vn.venv, None
    (legacy / "final_vecnormalize.pkl").write_bytes(pickle.dumps(vn))
    (legacy / "final_vecnormalize.npz").unlink()
    vn.venv = venv
    with pytest.raises(UntrustedFile, match="--trust-pickle"):
        check_policy(f"sb3:{legacy}")
    with trusting("pickle"):
        before = rollout("ismail2012", f"sb3:{legacy}", seed=2, overrides={"duration": 1.0})
    with pytest.raises(SystemExit):
        sb3_files.main([str(legacy)])  # refused without --trust-pickle
    assert sb3_files.main(["--trust-pickle", str(legacy)]) == 0
    assert not list(legacy.glob("*.pkl")) and (legacy / "final_vecnormalize.npz").is_file()
    after = rollout("ismail2012", f"sb3:{legacy}", seed=2, overrides={"duration": 1.0})
    np.testing.assert_array_equal(before["position"], after["position"])


def test_npz_beside_a_pkl_is_ambiguous_until_migrated(policy_dir, tmp_path):
    """A folder holding both (a model retrained by an old shoal over a migrated one) is refused."""
    both = tmp_path / "both"
    shutil.copytree(policy_dir, both)
    cfg = yaml.safe_load((both / "config.yaml").read_text())
    vn = sb3_files.load_vecnormalize(both / "final_vecnormalize.npz", make_vec_env(dict(cfg, normalize={}), 1, 0))
    vn.obs_rms.mean = vn.obs_rms.mean - 0.5
    vn.venv = None
    (both / "final_vecnormalize.pkl").write_bytes(pickle.dumps(vn))
    with pytest.raises(ValueError, match=r"both final_vecnormalize\.npz and final_vecnormalize\.pkl"):
        check_policy(f"sb3:{both}")
    with trusting("pickle"):
        sb3_files.migrate(both)
    check_policy(f"sb3:{both}")
    plain = make_vec_env(dict(cfg, normalize={}), 1, 0)
    converted = sb3_files.load_vecnormalize(both / "final_vecnormalize.npz", plain)
    np.testing.assert_array_equal(converted.obs_rms.mean, vn.obs_rms.mean)  # the .pkl's statistics won


def test_truncated_pickle_is_one_line_error(policy_dir, tmp_path, capsys):
    legacy = tmp_path / "legacy"
    shutil.copytree(policy_dir, legacy)
    (legacy / "final_vecnormalize.npz").unlink()
    (legacy / "final_vecnormalize.pkl").write_bytes(pickle.dumps({"a": list(range(100))})[:20])
    code = _eval_exit(["--policy", f"sb3:{legacy}", "--no-plots", "--quiet", "--trust-pickle",
                       "--out", str(tmp_path / "out"), "--set", "duration=1"])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2 and "corrupt" in err and "Traceback" not in err


def test_unknown_trust_kind():
    with pytest.raises(ValueError, match="unknown kind"), trusting("everything"):
        pass


def test_a_pickled_tensor_entry_is_refused_before_any_episode(policy_dir, tmp_path, capsys):
    """A model whose ``*.pth`` entry is a pickle (not weights-only) is refused when the grid is checked:
    no episode runs, no folder is created, and the pickle never runs."""
    marker = tmp_path / "marker"
    hostile = tmp_path / "hostile"
    shutil.copytree(policy_dir, hostile)
    model = hostile / "final_model.zip"
    with zipfile.ZipFile(model) as src:
        entries = {n: src.read(n) for n in src.namelist()}
    entries["pytorch_variables.pth"] = pickle.dumps(_Marker(marker))
    with zipfile.ZipFile(model, "w") as dst:
        for name, data in entries.items():
            dst.writestr(name, data)
    with pytest.raises(ValueError, match=r"pytorch_variables\.pth is not a weights-only tensor file"):
        sb3_files.check_model_file(model)
    out = tmp_path / "out"
    assert _eval_exit(["--policy", f"adaptive,sb3:{hostile}", "--set", "duration=1", "--no-plots", "--out",
                       str(out)]) == 2  # fmt: skip
    err = capsys.readouterr().err
    assert "weights-only" in err and "[1/" not in err and not out.exists() and not marker.exists()
