"""Output folders that cannot be lost, mixed or shared by accident.

Every command that writes into a folder (``shoal-eval --out``, ``shoal-train --out``,
a sweep's ``--out``) goes through :func:`output_folder`:

* the folder is checked before any work: not a file, creatable, writable (a probe file
  is written and removed);
* it is locked for the whole run (``fcntl.flock`` on ``OUT/.shoal.lock``, released by
  the kernel even when the process is killed): a second process on the same folder
  fails at once with :class:`FolderLocked` naming the holder's pid;
* temporary files left by a process killed mid-write (``.<name>.<random>.shoal-tmp``, the
  pattern of :func:`shoal.envs.fileio.atomic_write`, and staging folders of
  :func:`publish`) are removed while the lock is held, in the folder and its subfolders except
  those with a lock file of their own (other output folders, maybe in use);
* the lock file is opened without following a symbolic link and must be a regular file, so a
  link planted in a shared folder cannot make a run overwrite the file it points to.

:func:`publish` writes a set of files (``results.json`` with its CSVs) as a whole: all
of them go into a hidden staging folder first, so a full disk or a file-size limit
leaves the previous set untouched; only then are they renamed into place, the manifest
(``results.json``, with the SHA-256 of every other file of the set) last.
:func:`safe_name` turns any name into one that stays inside its folder.
"""

from __future__ import annotations

import contextlib
import datetime as _dt
import errno
import fcntl
import functools
import hashlib
import importlib.util
import json
import os
import re
import shutil
import stat
import tempfile
from collections.abc import Callable, Iterable, Iterator
from pathlib import Path
from typing import Any

from shoal.envs.fileio import atomic_write_text, clean_stale_temporaries, current_umask

#: The lock file of an output folder.
LOCK_FILE = ".shoal.lock"
#: Staging folders of :func:`publish` (``.publish-<random>``) and of RLlib checkpoints.
STAGING = re.compile(r"^\.(publish-[a-z0-9_]{8}|(ckpt-\d{10}|best|final)-([a-z0-9_]{8}|old-\d+))$")


class FolderLocked(RuntimeError):
    """Another process holds the lock of an output folder."""


class OutputFolderError(ValueError):
    """An output folder that cannot be used (a file, not writable, ...)."""


class ResultSetExists(OutputFolderError):
    """A new evaluation was pointed at a folder that holds a result set (it needs ``overwrite``)."""


#: The files of a result set besides its figures (``results.json`` is the manifest).
RESULT_FILES = ("results.json", "results.csv", "episodes.csv")
#: The names of a result set's figures (``<scenario>__<policy>__<kind>.png``).
FIGURES = "?*__?*__?*.png"


def check_result_set_absent(out_dir: str | os.PathLike, overwrite: bool) -> None:
    """:class:`ResultSetExists` if ``out_dir`` holds a result set (:data:`RESULT_FILES` or :data:`FIGURES`)
    and not ``overwrite``. Called holding the folder's lock, before any episode runs."""
    out = Path(out_dir)
    found = [out / n for n in RESULT_FILES if (out / n).exists()] + sorted(out.glob(FIGURES))
    if found and not overwrite:
        shown = ", ".join(p.name for p in found[:3]) + (", ..." if len(found) > 3 else "")
        raise ResultSetExists(f"--out {out} already holds a result set ({shown}); pass --overwrite to replace it, "
                              "or choose another --out")  # fmt: skip


class ResultsNotWritten(OSError):
    """Writing a result set failed; the computed episodes are in ``results`` and, when
    that worked, in the fallback file ``saved_to``."""

    def __init__(self, message: str, results: dict[str, Any], saved_to: Path | None) -> None:
        super().__init__(message)
        self.results, self.saved_to = results, saved_to


def safe_name(name: str) -> str:
    """A file-name-safe form of ``name``: only ``A-Za-z0-9._+-``, never ``.``/``..`` or a
    leading dot, with a short hash of the original when anything was replaced (so two
    different names never map to one file)."""
    safe = re.sub(r"[^A-Za-z0-9._+-]", "_", str(name)).lstrip(".") or "_"
    if safe != name:
        safe += "-" + hashlib.sha1(str(name).encode()).hexdigest()[:8]
    return safe


def check_writable(out: str | os.PathLike) -> Path:
    """Create ``out`` if needed and prove it writable; :class:`OutputFolderError` otherwise (also for an
    empty name, which would silently mean the current folder)."""
    if not str(out).strip():
        raise OutputFolderError("--out: an empty name; give a folder (. for the current one)")
    path = Path(out)
    if path.exists() and not path.is_dir():
        raise OutputFolderError(f"--out {path}: is a file, not a folder")
    try:
        path.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".write-probe.", suffix=".tmp", dir=path)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise OutputFolderError(f"--out {path}: cannot write there ({exc.strerror or exc})") from None
    return path


@contextlib.contextmanager
def output_folder(out: str | os.PathLike, what: str = "shoal") -> Iterator[Path]:
    """Check, lock and clean ``out`` for a ``with`` block (see the module docstring)."""
    path = check_writable(out)
    lock_path = path / LOCK_FILE
    try:  # O_NOFOLLOW: a planted symbolic link would have us truncate the file it points to
        fd = os.open(lock_path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_NONBLOCK, 0o666 & ~current_umask())
    except OSError as exc:
        raise OutputFolderError(f"--out {path}: cannot open the lock file {LOCK_FILE} ({exc.strerror or exc}; "
                                "a symbolic link there is refused: remove it)") from None  # fmt: skip
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise OutputFolderError(f"--out {path}: {LOCK_FILE} is not a regular file; remove it")
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            if exc.errno not in (errno.EWOULDBLOCK, errno.EAGAIN, errno.EACCES):
                raise
            holder = lock_path.read_text().strip() or "?"
            raise FolderLocked(f"{path} is in use by another process ({holder}); wait for it to finish or "
                               "choose another --out") from None  # fmt: skip
        os.ftruncate(fd, 0)
        os.write(fd, f"pid {os.getpid()}, {what}".encode())
        clean_stale_temporaries(path, STAGING, own_lock=LOCK_FILE)
        yield path
    finally:
        os.close(fd)  # releases the lock


def sha256_file(path: str | os.PathLike) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


@functools.cache
def code_fingerprint() -> str:
    """SHA-256 of shoal's Python source that computes a result (``shoal.envs``, ``shoal.controllers``,
    ``shoal.baselines``, with their subpackages): part of the key of cached results, so an episode
    cached before a change of the physics, a law or a metric is computed again. Read once per process."""
    folders = []
    for package in ("shoal.envs", "shoal.controllers", "shoal.baselines"):
        spec = importlib.util.find_spec(package)
        folders += [Path(p) for p in (spec.submodule_search_locations or [])] if spec is not None else []
    files = sorted({f.resolve() for d in folders for f in d.rglob("*.py") if "__pycache__" not in f.parts})
    h = hashlib.sha256()
    for f in files:
        h.update(f.name.encode() + b"\0" + sha256_file(f).encode())
    return h.hexdigest()


def fingerprint(paths: Iterable[str | os.PathLike], root: str | os.PathLike | None = None) -> str:
    """SHA-256 over the (relative) names and contents of ``paths`` (folders recursively,
    hidden entries skipped): the content key of a policy's files."""
    h = hashlib.sha256()
    files: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            files += sorted(f for f in p.rglob("*") if f.is_file() and not any(x.startswith(".") for x in
                                                                               f.relative_to(p).parts))  # fmt: skip
        elif p.is_file():
            files.append(p)
    for f in files:
        name = str(f.relative_to(root)) if root is not None else f.name
        h.update(name.encode() + b"\0" + sha256_file(f).encode() + b"\0")
    return h.hexdigest()


def publish(
    out_dir: str | os.PathLike, files: dict[str, str], manifest: str, figures: Iterable[Path] = ()
) -> list[Path]:
    """Write ``files`` (name -> text) and copies of the files ``figures`` (under their names) into
    ``out_dir`` as one set: all into a staging folder, then renamed into place, the figures first and
    ``manifest`` (one of the names of ``files``) last. An ``OSError`` while staging leaves the previous
    set as it was."""
    out = Path(out_dir)
    figures = [Path(f) for f in figures]
    stage = Path(tempfile.mkdtemp(prefix=".publish-", dir=out))
    try:
        for fig in figures:
            shutil.copyfile(fig, stage / fig.name)
        for name, text in files.items():
            atomic_write_text(stage / name, text)
        order = [f.name for f in figures] + [n for n in files if n != manifest] + [manifest]
        for name in order:
            os.replace(stage / name, out / name)
    finally:
        shutil.rmtree(stage, ignore_errors=True)
    return [out / n for n in files] + [out / f.name for f in figures]


def publish_result_set(out_dir: Path, results: dict[str, Any], csvs: dict[str, str],
                       to_json: Callable[[dict[str, Any]], str], figures: Iterable[Path] = ()) -> None:  # fmt: skip
    """Publish ``csvs`` (name -> text), the ``figures`` (files, copied under their names) and
    ``results.json`` (``to_json(results)``, with the SHA-256 of every CSV and figure stored as
    ``results["sha256"]``) as one set, then remove the figures of an older set that it lacks (the
    folder was checked by :func:`check_result_set_absent`, so there are some only under ``overwrite``);
    on an ``OSError`` save the results to a fallback file and raise :class:`ResultsNotWritten` naming it."""
    figures = [Path(f) for f in figures]
    results["sha256"] = {n: hashlib.sha256(t.encode()).hexdigest() for n, t in csvs.items()}
    results["sha256"].update({f.name: sha256_file(f) for f in figures})
    text = to_json(results)
    try:
        published = publish(out_dir, {**csvs, "results.json": text}, manifest="results.json", figures=figures)
    except OSError as exc:
        saved = _save_fallback(text)
        where = f"saved to {saved}" if saved else "kept only in the returned results (the fallback write failed too)"
        raise ResultsNotWritten(f"could not write the results into {out_dir} ({exc.strerror or exc}); the previous "
                                f"results there are unchanged; the {len(results['episodes'])} computed episodes were "
                                f"{where}", results, saved) from exc  # fmt: skip
    # one set in the folder: the figures of an older set (one replaced with overwrite) that this one lacks go
    names = {p.name for p in published}
    for old in Path(out_dir).glob(FIGURES):
        if old.name not in names:
            old.unlink()


def _save_fallback(text: str) -> Path | None:
    """Write ``text`` to ``$TMPDIR/shoal-unsaved-<time>-<pid>.json``; ``None`` if that fails too."""
    stamp = _dt.datetime.now(_dt.timezone.utc).strftime("%Y%m%dT%H%M%S")
    path = Path(tempfile.gettempdir()) / f"shoal-unsaved-{stamp}-{os.getpid()}.json"
    try:
        atomic_write_text(path, text)
    except OSError:
        return None
    return path


def verify_result_set(out_dir: str | os.PathLike) -> bool:
    """Whether ``results.json`` in ``out_dir`` and the files beside it belong together
    (their SHA-256 equals the one the manifest records)."""
    out_dir = Path(out_dir)
    try:
        sums = json.loads((out_dir / "results.json").read_text())["sha256"]
        return all(sha256_file(out_dir / n) == h for n, h in sums.items())
    except (OSError, ValueError, KeyError, TypeError):
        return False
