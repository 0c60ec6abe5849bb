"""Atomic file writing, shared by rendering, evaluation outputs and training checkpoints.

Every file is written to a temporary file in the destination folder (``.<name>.<8 random
characters>.shoal-tmp``, a suffix no other tool uses, so a clean-up never takes theirs),
flushed to disk and renamed over the target with ``os.replace`` (atomic on POSIX), so a crash
never leaves a half-written file and whatever was saved before stays intact. The file gets the
mode an ordinary ``open`` would give it (``0o666`` less the umask), not ``tempfile``'s
``0o600``. A process killed with SIGKILL can leave its temporary file behind:
:func:`clean_stale_temporaries` removes those (and only those) of a folder, called by whoever
holds the folder's lock.
"""

from __future__ import annotations

import os
import re
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import BinaryIO

#: The suffix of :func:`atomic_write`'s temporary files.
TEMPORARY_SUFFIX = ".shoal-tmp"
#: Names of the temporary files of :func:`atomic_write` (``tempfile.mkstemp``'s 8 characters).
TEMPORARY_FILE = re.compile(r"^\..+\.[A-Za-z0-9_]{8}\.shoal-tmp$")


def current_umask() -> int:
    """The process umask (read without changing it for longer than two calls)."""
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def atomic_write(path: str | os.PathLike, write: Callable[[BinaryIO], object]) -> Path:
    """Call ``write(fh)`` on a temporary binary file next to ``path``, then rename it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=TEMPORARY_SUFFIX, dir=path.parent)
    try:
        os.fchmod(fd, 0o666 & ~current_umask())
        with os.fdopen(fd, "wb") as fh:
            write(fh)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise
    return path


def atomic_write_text(path: str | os.PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically."""
    data = text.encode("utf-8")
    return atomic_write(path, lambda fh: fh.write(data))


def clean_stale_temporaries(
    folder: str | os.PathLike, extra: re.Pattern[str] | None = None, own_lock: str | None = None
) -> list[Path]:
    """Remove the temporary files :func:`atomic_write` left in ``folder`` and its
    subfolders (a process killed mid-write), and the folders whose name matches
    ``extra``; returns what was removed. Call it only while holding the folder's lock,
    so no live writer's temporary file is taken. A subfolder holding a file named
    ``own_lock`` is another output folder, with a lock (and maybe a live writer) of its
    own: it is left alone, and so are symbolic links (not followed)."""
    removed: list[Path] = []
    root = Path(folder)
    if not root.is_dir():
        return removed
    for dirpath, dirnames, filenames in os.walk(root):
        if own_lock is not None:
            dirnames[:] = [d for d in dirnames if not os.path.lexists(os.path.join(dirpath, d, own_lock))]
        for name in filenames:
            if TEMPORARY_FILE.match(name):
                p = Path(dirpath) / name
                p.unlink(missing_ok=True)
                removed.append(p)
        if extra is not None:
            for name in [d for d in dirnames if extra.match(d)]:
                shutil.rmtree(Path(dirpath) / name, ignore_errors=True)
                dirnames.remove(name)
                removed.append(Path(dirpath) / name)
    return removed
