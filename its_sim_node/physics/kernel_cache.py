"""Where numba caches our compiled kernels: a directory a version of their module, shared by
every checkout on the machine.

numba's own choice, `__pycache__` beside the source, belongs to one checkout, so a fresh clone
compiled every kernel again (about a minute of a core here) though its sources were the ones
compiled a minute before in another folder. A module that defines kernels calls `use(__file__)`
before the first of them; its kernels are then cached in a directory named by the module and a
digest of its text, the texts of the modules whose kernels it calls (those are compiled into its
own) and numba's version. A clone of the same commit loads what any other clone compiled, a
change to any of those texts starts a directory of its own, and checkouts at different commits
do not overwrite each other's. Within it numba keys each entry on the argument types, the
function's bytecode and the host CPU as always.

The root is `$ITS_KERNEL_CACHE`, else `$XDG_CACHE_HOME/its/kernels`, else `~/.cache/its/kernels`.
The `KEEP` most recently used versions of a module stay; older ones are removed when a new one is
started. Where the root cannot be written, numba's usual choice applies.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import sys
from pathlib import Path

import numba
from numba.core import caching

KEEP = 8  # versions of a module kept

_directories: dict[Path, Path] = {}  # a module's source -> the directory of its kernels


def root() -> Path:
    if os.environ.get("ITS_KERNEL_CACHE"):
        return Path(os.environ["ITS_KERNEL_CACHE"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "its" / "kernels"


def use(source: str, *, calling: tuple[str, ...] = ()) -> Path:
    """Cache the kernels that the module at `source` (its __file__) defines from now on in a
    directory of their own, named by its text and that of the modules at `calling` (whose
    kernels its kernels call). Returns the directory."""
    source_path = Path(source).resolve()
    digest = hashlib.sha256(f"numba {numba.__version__} python {sys.version}".encode())
    for path in (source_path, *(Path(c).resolve() for c in calling)):
        digest.update(path.name.encode())
        digest.update(path.read_bytes())
    _directories[source_path] = root() / f"{source_path.stem}-{digest.hexdigest()[:16]}"
    if _Locator not in caching.CacheImpl._locator_classes:
        caching.CacheImpl._locator_classes.insert(0, _Locator)
    return _directories[source_path]


def _prune(directory: Path, keep: int = KEEP) -> None:
    """Remove all but the `keep` most recently used versions of the directory's module."""
    stem = directory.name.rpartition("-")[0]
    versions = [p for p in directory.parent.iterdir() if p.name.rpartition("-")[0] == stem]
    versions.sort(key=lambda p: p.stat().st_mtime, reverse=True)
    for old in versions[keep:]:
        shutil.rmtree(old, ignore_errors=True)


class _Locator(caching._SourceFileBackedLocatorMixin, caching._CacheLocator):
    """numba's locator for the kernels of the modules given to `use`: their directory, stamped
    with its name (the digest), so an entry of another version is never taken for current."""

    def __init__(self, py_func, py_file):
        self._py_file = py_file
        self._lineno = py_func.__code__.co_firstlineno
        self._directory = _directories[Path(py_file).resolve()]

    def get_cache_path(self) -> str:
        return str(self._directory)

    def get_source_stamp(self) -> str:
        return self._directory.name

    def ensure_cache_path(self) -> None:
        if not self._directory.is_dir():
            self._directory.mkdir(parents=True, exist_ok=True)
            _prune(self._directory)
        os.utime(self._directory)  # used now: the last of its module's to be pruned
        super().ensure_cache_path()

    @classmethod
    def from_function(cls, py_func, py_file):
        if Path(py_file).resolve() not in _directories:
            return None  # not given to `use`: numba's other locators decide
        return super().from_function(py_func, py_file)
