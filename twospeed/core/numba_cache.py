"""numba's on-disk cache for the package's kernels: keyed by the sources, not by the folder they sit in.

numba keys a cached kernel on its source file's content, but files its cache
under a hash of the file's absolute folder, so a copy of the package in a new
folder (an FMU extracted by a host to a fresh temporary folder) never finds
the kernels compiled before. The kernels decorated inside :func:`package_cache`
are filed in ``~/.cache/twospeed/numba/<hash of the kernels' sources>/`` by
their folder *inside* the package: every copy of the same sources shares one
cache, and a change to a kernel module or to a package module it imports
(numba inlines and freezes those) starts a new one.

Only our functions: numba's public API has one cache location for the whole
process (``NUMBA_CACHE_DIR`` / ``numba.config.CACHE_DIR``, read by every
``cache=True`` function) and a locator list that replaces numba's own for
every function (``NUMBA_CACHE_LOCATOR_CLASSES``); neither is per function. So
:func:`package_cache` puts :class:`PackageCacheLocator`, which claims the files
of this package copy only, at the head of numba's locator list while the
package's kernel modules are decorated (numba picks a function's locator once,
at decoration), and takes it out again: ``numba.config`` is never written, a
host's own ``cache=True`` functions keep their locations, and numba's list is
as it was. If a numba release changes that list, the kernels fall back to
numba's own locators (a warning, no failure); ``tests/fmu`` checks the
locations either way.

An FMU ships its kernels: ``build_fmu.py`` compiles them into the package
copy's :data:`SHIPPED_DIRNAME` folder, and the first process that imports that
copy seeds the per-user cache from it (read-only extraction folders included).
A host whose CPU differs from the build machine's misses those entries and
compiles into the per-user cache once. A user-set ``NUMBA_CACHE_DIR`` is used
as the folder (no hash folder, no seeding).
"""

from __future__ import annotations

import ast
import contextlib
import hashlib
import os
import re
import shutil
import tempfile
import warnings
from collections.abc import Iterator
from pathlib import Path

from numba.core import caching, config

__all__ = ["SHIPPED_DIRNAME", "DIGEST_FILENAME", "PACKAGE_ROOT", "kernel_sources", "sources_digest",
           "record_shipped_digest", "PackageCacheLocator", "package_cache"]

#: folder inside the package that holds the kernels compiled at FMU build time
SHIPPED_DIRNAME = "_numba_cache"
#: the package folder whose kernels this cache holds (this module sits in its ``core/``)
PACKAGE_ROOT = Path(__file__).resolve().parents[1]
#: file in SHIPPED_DIRNAME holding the digest of the sources the shipped kernels were compiled from
DIGEST_FILENAME = "sources_digest.txt"
_SEEDED_MARKER = ".seeded"


_KERNEL_DECORATOR = re.compile(r"^\s*@(numba\.)?(njit|jit)\b", re.MULTILINE)


def kernel_sources(package: Path = PACKAGE_ROOT) -> list[Path]:
    """The modules a compiled kernel depends on: those that define kernels and, transitively, the package
    modules they import (numba freezes imported functions and constants into the compiled code)."""
    pending = [path for path in package.rglob("*.py") if _KERNEL_DECORATOR.search(path.read_text())]
    seen: set[Path] = set()
    while pending:
        path = pending.pop()
        if path in seen:
            continue
        seen.add(path)
        for node in ast.walk(ast.parse(path.read_text())):
            if not isinstance(node, ast.ImportFrom) or node.level == 0:
                continue
            base = path.parents[node.level - 1]
            if node.module:
                target = base.joinpath(*node.module.split("."))
                candidates = [target.with_suffix(".py"), target / "__init__.py"]
            else:
                candidates = [base / f"{alias.name}.py" for alias in node.names] + [base / "__init__.py"]
            pending += [c for c in candidates if c.is_file() and c not in seen]
    return sorted(seen)


def sources_digest(package: Path = PACKAGE_ROOT) -> str:
    """First 16 hex digits of the sha256 over the kernels' sources (:func:`kernel_sources`, by relative path).

    Editing the command line, plots or scenario runner keeps the compiled kernels.
    """
    digest = hashlib.sha256()
    for source in kernel_sources(package):
        digest.update(source.relative_to(package).as_posix().encode())
        digest.update(source.read_bytes())
    return digest.hexdigest()[:16]


def record_shipped_digest(package: Path) -> None:
    """Write the digest of a package copy's kernel sources beside the kernels shipped in it (at FMU build time):
    the FMU then finds its cache without parsing its sources at every start (a few hundred ms)."""
    (package / SHIPPED_DIRNAME / DIGEST_FILENAME).write_text(sources_digest(package) + "\n")


def _package_digest(shipped: Path) -> str:
    """The digest recorded with the shipped kernels (an FMU's copy), else computed from the sources."""
    try:
        return (shipped / DIGEST_FILENAME).read_text().strip()
    except OSError:
        return sources_digest()


class PackageCacheLocator(caching.UserProvidedCacheLocator):
    """numba's cache locator for this package copy's kernels: ``<folder>/<source folder relative to the package's
    parent>``, where :func:`package_cache` chose the folder; any other file is not ours (None: numba's own)."""

    folder: Path | None = None

    def __init__(self, py_func, py_file):
        super().__init__(py_func, py_file)
        self._cache_path = os.path.join(self.folder, self.get_suitable_cache_subpath(py_file))

    @classmethod
    def get_suitable_cache_subpath(cls, py_file: str) -> str:
        return Path(py_file).resolve().parent.relative_to(PACKAGE_ROOT.parent).as_posix()

    @classmethod
    def from_function(cls, py_func, py_file):
        if cls.folder is None or PACKAGE_ROOT not in Path(py_file).resolve().parents:
            return None
        locator = cls(py_func, py_file)
        try:
            locator.ensure_cache_path()
        except OSError:
            return None
        return locator


def _writable_folder(candidates: list[Path]) -> Path:
    """The first candidate that can be created and written to (the last one is a temporary folder)."""
    for folder in candidates:
        try:
            folder.mkdir(parents=True, exist_ok=True)
            tempfile.TemporaryFile(dir=folder).close()
            return folder
        except OSError:
            continue
    raise OSError(f"no writable folder for numba's cache among {[str(c) for c in candidates]}")


def _seed(cache: Path, shipped: Path) -> None:
    """Copy the shipped kernels into the cache once; files already there are kept (they may be newer)."""
    marker = cache / _SEEDED_MARKER
    if marker.exists():
        return
    for source in shipped.rglob("*"):
        if not source.is_file():
            continue
        target = cache / source.relative_to(shipped)
        if target.exists():
            continue
        target.parent.mkdir(parents=True, exist_ok=True)
        # copy then rename: a concurrent process never reads half a file
        fd, partial = tempfile.mkstemp(dir=target.parent, prefix=target.name + ".")
        os.close(fd)
        shutil.copyfile(source, partial)
        os.replace(partial, target)
    marker.touch()


def _cache_folder() -> Path:
    """A user-set NUMBA_CACHE_DIR, else the per-user folder of these sources, seeded from the shipped kernels."""
    if config.CACHE_DIR:
        return Path(config.CACHE_DIR)
    shipped = PACKAGE_ROOT / SHIPPED_DIRNAME
    digest = _package_digest(shipped)
    cache = _writable_folder([Path.home() / ".cache" / "twospeed" / "numba" / digest,
                              Path(tempfile.gettempdir()) / f"twospeed-numba-{os.getuid()}" / digest])
    if shipped.is_dir():
        _seed(cache, shipped)
    return cache


@contextlib.contextmanager
def package_cache() -> Iterator[Path]:
    """Import the package's kernel modules inside this block: their ``cache=True`` kernels are filed in the
    folder it yields (chosen, and seeded, on first use). numba's locator list is restored on the way out."""
    if PackageCacheLocator.folder is None:
        PackageCacheLocator.folder = _cache_folder()
    locators = getattr(getattr(caching, "CacheImpl", None), "_locator_classes", None)
    if not isinstance(locators, list):
        warnings.warn("numba has no CacheImpl._locator_classes list: twospeed's kernels use numba's own cache "
                      "locations", RuntimeWarning, stacklevel=3)
        yield PackageCacheLocator.folder
        return
    locators.insert(0, PackageCacheLocator)
    try:
        yield PackageCacheLocator.folder
    finally:
        locators.remove(PackageCacheLocator)
