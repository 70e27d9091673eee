"""A numba cache key that covers every source file of the engine package.

numba's ``cache=True`` keys a compiled function on its own file only: an edit to a
function it calls from another file leaves the cached machine code in use (STYLE.md,
the compiled engine). Every jitted function of :mod:`slipslide.engine` is cached instead
under a folder named after a hash of *all* ``*.py`` files of the package, whatever their
names, so any edit to any engine file starts a fresh cache; older folders are removed.

The locator is installed by ``slipslide/engine/__init__.py``, which Python runs before
any module of the package, so it is in place before the first ``@njit(cache=True)``.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

from numba.core import caching, config

#: The engine package's folder.
ENGINE_DIR = Path(__file__).resolve().parent
_PREFIX = "slipslide-engine-"


def source_hash(folder: Path = ENGINE_DIR) -> str:
    """SHA-256 over the names and bytes of every ``*.py`` file in ``folder``, sorted."""
    h = hashlib.sha256()
    for path in sorted(folder.glob("*.py")):
        h.update(path.name.encode())
        h.update(b"\0")
        h.update(path.read_bytes())
        h.update(b"\0")
    return h.hexdigest()


SOURCE_HASH = source_hash()


def cache_root() -> Path:
    """Where the engine's cache folders live: ``$NUMBA_CACHE_DIR`` if set, else the
    package's ``__pycache__`` when writable, else a folder in the temporary directory."""
    user_dir = getattr(config, "CACHE_DIR", "")  # $NUMBA_CACHE_DIR
    if user_dir:
        return Path(user_dir)
    in_tree = ENGINE_DIR / "__pycache__"
    try:
        in_tree.mkdir(exist_ok=True)
        tempfile.TemporaryFile(dir=in_tree).close()
        return in_tree
    except OSError:
        return Path(tempfile.gettempdir()) / f"slipslide-numba-{os.getuid()}"


def cache_dir() -> Path:
    """The cache folder of the engine sources as they are now."""
    return cache_root() / f"{_PREFIX}{SOURCE_HASH[:20]}"


def cold() -> bool:
    """Whether no kernel of the engine's sources as they are now is cached yet: the next
    run compiles them (half a minute to a minute on 2 cores)."""
    return not any(cache_dir().glob("*.nbi"))


def clear() -> None:
    """Remove every engine cache folder (benchmarks and CI start from a cold cache)."""
    root = cache_root()
    for old in root.glob(f"{_PREFIX}*"):
        shutil.rmtree(old, ignore_errors=True)


def _prune() -> None:
    """Remove the cache folders of earlier engine sources."""
    root = cache_root()
    current = cache_dir().name
    for old in root.glob(f"{_PREFIX}*"):
        if old.name != current:
            shutil.rmtree(old, ignore_errors=True)


class EngineCacheLocator(caching._CacheLocator):  # numba's base class of locators
    """Locate the cache of an engine function in :func:`cache_dir` (numba's locator API)."""

    def __init__(self, py_func: Any, py_file: str) -> None:
        self._lineno = py_func.__code__.co_firstlineno
        self._path = str(cache_dir())

    def get_cache_path(self) -> str:
        return self._path

    def get_source_stamp(self) -> Any:
        return SOURCE_HASH

    def get_disambiguator(self) -> str:
        return str(self._lineno)

    @classmethod
    def from_function(cls, py_func: Any, py_file: str) -> EngineCacheLocator | None:
        try:
            inside = Path(py_file).resolve().parent == ENGINE_DIR
        except OSError:
            return None
        if not inside:
            return None
        self = cls(py_func, py_file)
        try:
            self.ensure_cache_path()
        except OSError:
            return None
        return self


def install() -> None:
    """Put :class:`EngineCacheLocator` first in numba's list of cache locators (once)."""
    impl = getattr(caching, "CacheImpl", None) or getattr(caching, "_CacheImpl")  # noqa: B009
    classes = impl._locator_classes
    if EngineCacheLocator not in classes:
        classes.insert(0, EngineCacheLocator)
        _prune()
