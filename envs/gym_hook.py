"""Register the Gymnasium ids without importing gymnasium from ``shoal.envs``.

Python imports a package's ``__init__`` before any of its subpackages, so
``import shoal.envs.physics`` (or ``shoal.envs.tasks``, or ``shoal.controllers``, which
imports both) always runs ``shoal/envs/__init__.py``, in an editable install as in a
wheel (the setuptools ``package-dir`` mapping only says where the files are). That
``__init__`` therefore must not import gymnasium, or the pure-numpy layers would load it.
Instead it calls :func:`register_when_gymnasium_loads`:

* gymnasium already imported: the ids are registered at once;
* otherwise a one-shot finder on ``sys.meta_path`` waits for the first ``import
  gymnasium`` and registers the ids right after gymnasium's own ``__init__`` has run, so
  ``import shoal.envs; import gymnasium as gym; gym.make("shoal/...")`` works in either
  order, and a process that never imports gymnasium never loads it.
"""

from __future__ import annotations

import importlib.abc
import importlib.machinery
import importlib.util
import sys
from collections.abc import Callable
from types import ModuleType

_TARGET = "gymnasium"


class _ThenRegister(importlib.abc.Loader):
    """Delegates to gymnasium's own loader, then calls ``register``."""

    def __init__(self, loader: importlib.abc.Loader, register: Callable[[], object]) -> None:
        self._loader = loader
        self._register = register

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType | None:
        return self._loader.create_module(spec)

    def exec_module(self, module: ModuleType) -> None:
        self._loader.exec_module(module)
        self._register()


class _RegisterOnImport(importlib.abc.MetaPathFinder):
    """One-shot finder: wraps the loader of the first ``gymnasium`` import."""

    def __init__(self, register: Callable[[], object]) -> None:
        self._register = register

    def find_spec(self, fullname, path=None, target=None):
        if fullname != _TARGET:
            return None
        _remove_finder()
        spec = importlib.util.find_spec(fullname)  # the normal finders, without this one
        if spec is None or spec.loader is None:
            return spec
        spec.loader = _ThenRegister(spec.loader, self._register)
        return spec


def _remove_finder() -> None:
    sys.meta_path[:] = [f for f in sys.meta_path if not isinstance(f, _RegisterOnImport)]


def register_when_gymnasium_loads(register: Callable[[], object]) -> None:
    """Call ``register()`` now if gymnasium is imported, else right after its first import."""
    if _TARGET in sys.modules:
        register()
        return
    _remove_finder()
    sys.meta_path.insert(0, _RegisterOnImport(register))
