"""SB3 models and normalisation statistics read without unpickling anything.

What shoal writes:

* VecNormalize statistics as ``<stem>vecnormalize.npz``: the running means, variances
  and counts of observations and returns, and a JSON string ``settings`` with what
  rebuilds the wrapper (``norm_obs``, ``norm_reward``, ``clip_obs``, ``clip_reward``,
  ``gamma``, ``epsilon``, ``training``). Read with ``np.load(allow_pickle=False)``.
* SB3 models as SB3's ``.zip``. SB3 stores some attributes (the policy class, the
  spaces, schedules, buffers) as cloudpickle blobs inside the zip's ``data`` JSON;
  :func:`load_model` never deserialises them: every pickled entry is replaced through
  SB3's ``custom_objects`` by an object rebuilt from the training config and the env
  (the spaces, the policy class of the config, the config's hyper-parameters or the
  algorithm's defaults, ``None`` for what SB3 rebuilds itself), and the tensors are read
  with ``torch.load(weights_only=True)`` (SB3's own loader). A pickled entry it cannot
  rebuild is an error, not an unpickle.

A model and its statistics are two files, so :func:`save_model_and_stats` writes the ``.npz``
first and then the ``.zip`` with an extra entry (:data:`PAIR_ENTRY`) that records the
``.npz``'s SHA-256; :func:`find_normalization` refuses a pair whose record does not match (a
crash between the two writes, or a file copied from another save), instead of evaluating or
resuming a model with another save's statistics. Models without the entry (older saves, the
shipped ones) are read as before.

Runs written before this format hold pickled ``*vecnormalize.pkl`` files: they are read
only under ``--trust-pickle`` (:mod:`.trust`), or converted once with::

    python -m shoal.baselines.sb3_files --trust-pickle RUN_DIR [RUN_DIR ...]

which writes the ``.npz`` beside each ``.pkl`` of the folder and its ``checkpoints/``
and removes the ``.pkl``.
"""

from __future__ import annotations

import argparse
import inspect
import io
import json
import pickle
import sys
import zipfile
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from shoal.envs.fileio import atomic_write

from .results_io import sha256_file
from .sb3_hyperparams import sb3_hyperparams
from .trust import require, trusting

#: Version of the ``.npz`` normalisation layout.
NORMALIZATION_FORMAT = 1
_SETTINGS = ("norm_obs", "norm_reward", "clip_obs", "clip_reward", "gamma", "epsilon", "training")
#: Pickled entries of SB3's ``data`` that SB3 rebuilds (or that evaluation does not need).
_REBUILT_BY_SB3 = ("lr_schedule", "rollout_buffer_class", "replay_buffer_class", "_last_obs", "_last_original_obs",
                   "_last_episode_starts", "ep_info_buffer", "ep_success_buffer", "action_noise")  # fmt: skip


def algo_class(algo: str):
    """The SB3 class of ``ppo`` / ``sac`` / ``td3``."""
    import stable_baselines3

    classes = {"ppo": stable_baselines3.PPO, "sac": stable_baselines3.SAC, "td3": stable_baselines3.TD3}
    if algo not in classes:
        raise ValueError(f"algo: expected one of {sorted(classes)}, got {algo!r}")
    return classes[algo]


def normalization_path(model_path: str | Path) -> Path:
    """``X/best_model.zip`` -> ``X/best_vecnormalize.npz`` (``last.zip`` / ``model.zip`` ->
    ``vecnormalize.npz``)."""
    model_path = Path(model_path)
    stem = model_path.stem[: -len("model")] if model_path.stem.endswith("_model") else ""
    return model_path.with_name(f"{stem}vecnormalize.npz")


#: The entry of a model ``.zip`` that records its normalisation file (``{"file": name, "sha256": ...}``, or
#: ``{"file": null}`` for a model saved without one).
PAIR_ENTRY = "shoal_normalization.json"


def save_model_and_stats(model, model_path: str | Path, vec_normalize) -> None:
    """``model_path`` (``.zip``) and, when ``vec_normalize`` is not ``None``, its statistics
    (:func:`normalization_path`, ``.npz``), each atomically: the ``.npz`` first, then the ``.zip`` with
    the ``.npz``'s SHA-256 in :data:`PAIR_ENTRY` (see the module docstring)."""
    model_path = Path(model_path)
    norm = normalization_path(model_path)
    save_vecnormalize(vec_normalize, norm)
    record = {"file": norm.name, "sha256": sha256_file(norm)} if vec_normalize is not None else {"file": None}

    def write(fh) -> None:
        buf = io.BytesIO()
        model.save(buf)
        with zipfile.ZipFile(buf, "a") as archive:
            archive.writestr(PAIR_ENTRY, json.dumps(record))
        fh.write(buf.getvalue())

    atomic_write(model_path, write)


def _pair_record(model_path: Path) -> dict[str, Any] | None:
    """The :data:`PAIR_ENTRY` of a model (``None``: no such entry, or no readable zip; the loader
    reports the latter)."""
    try:
        with zipfile.ZipFile(model_path) as archive:
            record = json.loads(archive.read(PAIR_ENTRY).decode())
    except (OSError, KeyError, ValueError, zipfile.BadZipFile):
        return None
    return record if isinstance(record, dict) else None


def save_vecnormalize(vec_normalize, path: str | Path) -> None:
    """Write the statistics of a ``VecNormalize`` (or ``None``: nothing) atomically as ``.npz``."""
    if vec_normalize is None:
        return
    if isinstance(getattr(vec_normalize, "obs_rms", None), dict):
        raise ValueError("save_vecnormalize: dict observation spaces are not supported")
    arrays: dict[str, Any] = {}
    for prefix, rms in (("obs", getattr(vec_normalize, "obs_rms", None)), ("ret", vec_normalize.ret_rms)):
        if rms is not None:
            arrays[f"{prefix}_mean"] = np.asarray(rms.mean, dtype=np.float64)
            arrays[f"{prefix}_var"] = np.asarray(rms.var, dtype=np.float64)
            arrays[f"{prefix}_count"] = np.asarray(rms.count, dtype=np.float64)
    settings = {k: getattr(vec_normalize, k) for k in _SETTINGS}
    settings["format"] = NORMALIZATION_FORMAT
    arrays["settings"] = np.array(json.dumps({k: (bool(v) if isinstance(v, np.bool_) else v)
                                              for k, v in settings.items()}))  # fmt: skip
    atomic_write(Path(path), lambda fh: np.savez(fh, **arrays))


def _read_npz(path: Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
        settings = json.loads(str(arrays.pop("settings")))
    except FileNotFoundError:
        raise FileNotFoundError(f"normalisation file {path} does not exist") from None
    except Exception as exc:  # BadZipFile, ValueError (object arrays), KeyError, JSON errors
        raise ValueError(f"normalisation file {path} is corrupt or not shoal's format: {exc}") from None
    if not isinstance(settings, dict) or settings.get("format") != NORMALIZATION_FORMAT:
        raise ValueError(f"normalisation file {path}: unknown format {settings!r}")
    return settings, arrays


def _read_pickle(path: Path):
    require("pickle", f"normalisation file {path} (pickled, written by an older shoal)")
    try:
        with open(path, "rb") as fh:
            return pickle.load(fh)
    except FileNotFoundError:
        raise FileNotFoundError(f"normalisation file {path} does not exist") from None
    except Exception as exc:
        raise ValueError(f"normalisation file {path} is corrupt: {type(exc).__name__}: {exc}") from None


def load_vecnormalize(path: str | Path, venv):
    """A ``VecNormalize`` around ``venv`` with the statistics of ``path`` (``.npz``; a
    legacy ``.pkl`` only under ``--trust-pickle``)."""
    from stable_baselines3.common.vec_env import VecNormalize

    path = Path(path)
    if path.suffix == ".pkl":
        legacy = _read_pickle(path)
        legacy.set_venv(venv)
        return legacy
    settings, arrays = _read_npz(path)
    vn = VecNormalize(venv, **{k: settings[k] for k in _SETTINGS})
    for prefix, rms in (("obs", getattr(vn, "obs_rms", None)), ("ret", vn.ret_rms)):
        if rms is None or f"{prefix}_mean" not in arrays:
            continue
        if arrays[f"{prefix}_mean"].shape != np.shape(rms.mean):
            raise ValueError(f"normalisation file {path}: {prefix} statistics of shape "
                             f"{arrays[f'{prefix}_mean'].shape}, the env has {np.shape(rms.mean)}")  # fmt: skip
        rms.mean, rms.var = arrays[f"{prefix}_mean"], arrays[f"{prefix}_var"]
        rms.count = float(arrays[f"{prefix}_count"])
    return vn


def find_normalization(model_path: str | Path) -> Path | None:
    """The normalisation file of a model: the ``.npz``, else a legacy ``.pkl``, else ``None``
    (``ValueError`` when both exist: one of them is stale; and when the model's :data:`PAIR_ENTRY`
    names another file than the one beside it, see the module docstring)."""
    found = _normalization_beside(model_path)
    record = _pair_record(Path(model_path))
    if record is None:
        return found
    name = Path(model_path).name
    if record.get("file") is None:
        if found is not None:
            raise ValueError(f"{found}: {name} was saved without normalisation statistics, so this file is another "
                             "save's; remove it")  # fmt: skip
    elif found is None or found.name != record["file"]:
        where = Path(model_path).parent
        raise ValueError(f"{name}: its normalisation statistics {record['file']} are missing in {where}")
    elif sha256_file(found) != record.get("sha256"):
        raise ValueError(f"{found} and {name} come from different saves (the SHA-256 {name} records for it does not "
                         "match: a crash between the two writes, or a file copied from elsewhere); use another "
                         "checkpoint of the run")  # fmt: skip
    return found


def _normalization_beside(model_path: str | Path) -> Path | None:
    npz = normalization_path(model_path)
    pkl = npz.with_suffix(".pkl")
    if npz.is_file() and pkl.is_file():
        raise ValueError(f"{npz.parent}: both {npz.name} and {pkl.name}; which belongs to {Path(model_path).name} is "
                         f"unclear: convert the .pkl (python -m shoal.baselines.sb3_files --trust-pickle "
                         f"{npz.parent}, it replaces the .npz) or remove the stale one")  # fmt: skip
    if npz.is_file():
        return npz
    return pkl if pkl.is_file() else None


def _data_json(path: Path) -> dict[str, Any]:
    try:
        with zipfile.ZipFile(path) as archive:
            data = json.loads(archive.read("data").decode())
    except FileNotFoundError:
        raise FileNotFoundError(f"model file {path} does not exist") from None
    except Exception as exc:
        raise ValueError(f"model file {path} is corrupt or not an SB3 model: {type(exc).__name__}: {exc}") from None
    if not isinstance(data, dict):
        raise ValueError(f"model file {path}: its data entry is not a mapping")
    return data


def check_model_file(path: str | Path) -> None:
    """What :func:`load_model` would refuse, found before any episode runs: a file that is not an SB3
    model zip, or a tensor entry (``*.pth``) that is not weights-only (a pickle): ``ValueError`` naming
    the file. Reads the tensors with ``torch.load(weights_only=True)``, which never runs a pickle."""
    import torch

    path = Path(path)
    _data_json(path)
    entry = "?"
    try:
        with zipfile.ZipFile(path) as archive:
            for entry in (n for n in archive.namelist() if n.endswith(".pth")):
                torch.load(io.BytesIO(archive.read(entry)), weights_only=True, map_location="cpu")
    except Exception as exc:  # UnpicklingError (a pickled payload), RuntimeError, zipfile errors ...
        first = str(exc).splitlines()[0] if str(exc) else ""
        raise ValueError(f"model file {path}: {entry} is not a weights-only tensor file ({type(exc).__name__}: "
                         f"{first[:200]})") from None  # fmt: skip


def custom_objects(cls, data: dict[str, Any], env, config: dict[str, Any] | None, path: Path) -> dict[str, Any]:
    """Replacements for every pickled entry of SB3's ``data`` (see the module docstring)."""
    hyper = sb3_hyperparams((config or {}).get("hyperparams", {}))
    defaults = {k: p.default for k, p in inspect.signature(cls.__init__).parameters.items()
                if p.default is not inspect.Parameter.empty}  # fmt: skip
    out: dict[str, Any] = {}
    for key, item in data.items():
        if not (isinstance(item, dict) and ":serialized:" in item):
            continue
        if key == "policy_class":
            name = (config or {}).get("policy", "MlpPolicy")
            if name not in cls.policy_aliases:
                raise ValueError(f"model file {path}: policy {name!r} is not one of {sorted(cls.policy_aliases)}")
            out[key] = cls.policy_aliases[name]
        elif key in ("observation_space", "action_space"):
            out[key] = getattr(env, key)
        elif key in _REBUILT_BY_SB3:
            out[key] = None
        elif key in hyper:
            out[key] = hyper[key]
        elif key in defaults:
            out[key] = defaults[key]
        else:
            raise ValueError(f"model file {path}: entry {key!r} is a pickled object that shoal does not unpickle")
    return out


def load_model(algo: str, path: str | Path, env, config: dict[str, Any] | None = None, device: str = "cpu",
               **kwargs: Any):  # fmt: skip
    """Load an SB3 model of ``algo`` from ``path`` with no unpickling (see the module
    docstring). ``env`` gives the spaces (and is attached to the model); ``config`` the
    policy name and hyper-parameters; ``kwargs`` go to ``cls.load`` (e.g.
    ``tensorboard_log``). Raises ``FileNotFoundError`` / ``ValueError`` with the file named."""
    cls = algo_class(algo)
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"model file {path} does not exist")
    objects = custom_objects(cls, _data_json(path), env, config, path)
    try:
        return cls.load(path, env=env, device=device, custom_objects=objects, **kwargs)
    except Exception as exc:  # zipfile errors, shape mismatches, weights_only refusals ...
        raise ValueError(f"model file {path} is corrupt or not a {algo.upper()} model for this env: "
                         f"{type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}") from None  # fmt: skip


def migrate(folder: str | Path) -> list[Path]:
    """Convert every legacy ``*vecnormalize.pkl`` of ``folder`` and ``folder/checkpoints``
    to ``.npz`` (needs the ``pickle`` trust); returns the files written."""
    folder = Path(folder)
    if not folder.is_dir():
        raise ValueError(f"migrate: {folder} is not a folder")
    written = []
    for pkl in sorted([*folder.glob("*vecnormalize.pkl"), *folder.glob("checkpoints/*vecnormalize.pkl")]):
        vn = _read_pickle(pkl)
        target = pkl.with_suffix(".npz")
        save_vecnormalize(vn, target)
        pkl.unlink()
        written.append(target)
    return written


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m shoal.baselines.sb3_files --trust-pickle RUN_DIR ...``: migrate old runs."""
    p = argparse.ArgumentParser(prog="python -m shoal.baselines.sb3_files",
                                description="Convert the pickled VecNormalize files of old shoal-train runs to .npz.")
    p.add_argument("folders", nargs="+", metavar="RUN_DIR")
    p.add_argument("--trust-pickle", action="store_true", help="required: the .pkl files are unpickled once")
    args = p.parse_args(argv)
    if not args.trust_pickle:
        p.error("converting reads each .pkl with pickle, which can run code: pass --trust-pickle for folders you trust")
    try:
        with trusting("pickle"):
            for folder in args.folders:
                for f in migrate(folder):
                    print(f"wrote {f}")
    except (ValueError, FileNotFoundError) as exc:
        print(f"{p.prog}: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
