"""``base:`` in a training config: a config that extends another, merged before validation."""

from __future__ import annotations

import pytest
import yaml

from shoal.train.backends import load_any_config
from shoal.train.config import MAX_BASE_DEPTH, load_config, merge_configs, read_config_file


def write(path, data) -> None:
    path.write_text(yaml.safe_dump(data, sort_keys=False))


def test_merge_replaces_values_and_merges_mappings_without_modifying_either():
    base = {"a": 1, "m": {"x": 1, "y": [1, 2], "n": {"p": 1}}, "l": [1, 2]}
    child = {"m": {"y": [3], "n": {"q": 2}}, "l": [9], "b": None}
    out = merge_configs(base, child)
    assert out == {"a": 1, "m": {"x": 1, "y": [3], "n": {"p": 1, "q": 2}}, "l": [9], "b": None}
    assert base == {"a": 1, "m": {"x": 1, "y": [1, 2], "n": {"p": 1}}, "l": [1, 2]}
    assert child == {"m": {"y": [3], "n": {"q": 2}}, "l": [9], "b": None}


def test_a_config_extends_a_shipped_one_and_a_file_beside_it(tmp_path):
    write(tmp_path / "mid.yaml", {"base": "ppo_union-boundary", "n_envs": 3, "hyperparams": {"n_epochs": 2}})
    write(tmp_path / "leaf.yaml", {"base": "mid", "hyperparams": {"batch_size": 32}})
    shipped = load_config("ppo_union-boundary")
    leaf = load_config(tmp_path / "leaf.yaml")
    assert "base" not in leaf
    assert leaf["n_envs"] == 3
    assert leaf["hyperparams"] == {**shipped["hyperparams"], "n_epochs": 2, "batch_size": 32}
    assert {k: v for k, v in leaf.items() if k not in ("n_envs", "hyperparams")} == {
        k: v for k, v in shipped.items() if k not in ("n_envs", "hyperparams")}  # fmt: skip
    assert load_any_config(tmp_path / "leaf.yaml") == leaf  # the CLI's loader resolves it too


def test_shipped_derived_configs_differ_from_their_base_only_where_they_say():
    residual = read_config_file("ppo_uvms-residual")
    margin = read_config_file("ppo_uvms-residual-margin")
    fast = read_config_file("ppo_uvms-residual-fast")
    assert margin["env_kwargs"] == {**residual["env_kwargs"], "vehicle_margin": 0.05, "margin_weight": 10.0}
    assert margin["keep_checkpoints"] is True and margin["hyperparams"] == residual["hyperparams"]
    assert fast["hyperparams"] == {**margin["hyperparams"], "batch_size": 128}
    assert fast["eval"] == {**margin["eval"], "freq": 100000}
    assert fast["env_kwargs"] == margin["env_kwargs"] and fast["n_timesteps"] == 4_000_000


@pytest.mark.parametrize(
    ("files", "message"),
    [
        ({"a.yaml": {"base": "a"}}, "loops back"),
        ({"a.yaml": {"base": "b"}, "b.yaml": {"base": "a.yaml"}}, "loops back"),
        ({"a.yaml": {"base": "no_such_config"}}, "'no_such_config' not found"),
        ({"a.yaml": {"base": 3}}, "base: expected a config name or path, got 3"),
        ({"a.yaml": {"base": ""}}, "base: expected a config name or path"),
    ],
)
def test_bad_bases_are_refused_naming_the_file(tmp_path, files, message):
    for name, data in files.items():
        write(tmp_path / name, data)
    with pytest.raises(ValueError, match=message):
        read_config_file(tmp_path / "a.yaml")


def test_a_chain_longer_than_the_limit_is_refused(tmp_path):
    write(tmp_path / "c0.yaml", {"base": "ppo_union-boundary"})
    for k in range(1, MAX_BASE_DEPTH + 1):
        write(tmp_path / f"c{k}.yaml", {"base": f"c{k - 1}"})
    read_config_file(tmp_path / f"c{MAX_BASE_DEPTH - 1}.yaml")  # MAX_BASE_DEPTH files: allowed
    with pytest.raises(ValueError, match=f"more than {MAX_BASE_DEPTH} configs"):
        read_config_file(tmp_path / f"c{MAX_BASE_DEPTH}.yaml")


def test_a_shipped_name_is_a_bare_name_not_a_path_into_the_package(tmp_path):
    """``--config ../configs/ppo_uvms`` is neither a file here nor a shipped name: refused, not looked up
    inside the package's config folder."""
    from shoal.train.config import load_config

    with pytest.raises(ValueError, match="neither a file nor a shipped name"):
        load_config("../configs/ppo_uvms")
    assert load_config("ppo_uvms")["env"] == "uvms"
