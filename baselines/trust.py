"""Explicit opt-ins for files that can run code when read.

Nothing a user points shoal at is unpickled unless they say so:

* ``pickle`` (``--trust-pickle``): pickled VecNormalize statistics of runs written before
  shoal stored them as ``.npz`` (:mod:`shoal.baselines.sb3_files`);
* ``checkpoint`` (``--trust-checkpoint``): RLlib checkpoints, which RLlib itself reads
  with pickle (``class_and_ctor_args.pkl``, module states), for ``--policy rllib:...``
  and ``shoal-train --resume`` of an RLlib run.

The CLIs grant them for a run with :func:`trusting`; the Python API does the same::

    with trusting("checkpoint"):
        run("ismail2012", "rllib:runs/rllib-ppo-0")

The Ray backend carries the grants of the driver into each task.
"""

from __future__ import annotations

import contextlib
from collections.abc import Iterator

#: What can be trusted, and the flag that grants it.
KINDS: dict[str, str] = {"pickle": "--trust-pickle", "checkpoint": "--trust-checkpoint"}

_granted: set[str] = set()


class UntrustedFile(ValueError):
    """A file would be unpickled without the opt-in that allows it."""


@contextlib.contextmanager
def trusting(*kinds: str) -> Iterator[None]:
    """Grant ``kinds`` (keys of :data:`KINDS`) for the ``with`` block."""
    unknown = sorted(set(kinds) - set(KINDS))
    if unknown:
        raise ValueError(f"trusting: unknown kind(s) {unknown}; known: {sorted(KINDS)}")
    added = set(kinds) - _granted
    _granted.update(added)
    try:
        yield
    finally:
        _granted.difference_update(added)


def granted() -> tuple[str, ...]:
    """The kinds granted now (sorted)."""
    return tuple(sorted(_granted))


def require(kind: str, what: str) -> None:
    """:class:`UntrustedFile` naming ``what`` and the flag, unless ``kind`` is granted."""
    if kind not in _granted:
        raise UntrustedFile(f"{what} would be unpickled, which can run arbitrary code; pass {KINDS[kind]} "
                            "only if you trust where it came from")  # fmt: skip
