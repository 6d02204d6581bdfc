"""numba's on-disk cache for the package's kernels: keyed by the sources, not by the folder they sit in.

numba keys a cached kernel on its source file's content, but files its cache
under a hash of the file's absolute folder, so a copy of the package in a new
folder (an FMU extracted by a host to a fresh temporary folder) never finds
the kernels compiled before. :func:`use_package_cache` points numba at
``~/.cache/twospeed/numba/<hash of the kernels' sources>/`` and files the
kernels there by their folder *inside* the package: every copy of the same
sources shares one cache, and a change to a kernel module or to a package
module it imports (numba inlines and freezes those) starts a new one.

An FMU ships its kernels: ``build_fmu.py`` compiles them into the package
copy's :data:`SHIPPED_DIRNAME` folder, and the first process that imports that
copy seeds the per-user cache from it (read-only extraction folders included).
A host whose CPU differs from the build machine's misses those entries and
compiles into the per-user cache once. A user-set ``NUMBA_CACHE_DIR`` is used
as is (no hash folder, no seeding).
"""

from __future__ import annotations

import ast
import hashlib
import os
import re
import shutil
import tempfile
from pathlib import Path

from numba.core import caching, config

__all__ = ["SHIPPED_DIRNAME", "DIGEST_FILENAME", "PACKAGE_ROOT", "kernel_sources", "sources_digest",
           "record_shipped_digest", "use_package_cache"]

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
    """numba's cache locator for the package's kernels: ``CACHE_DIR/<folder relative to the package's parent>``."""

    @classmethod
    def get_suitable_cache_subpath(cls, py_file: str) -> str:
        return Path(py_file).resolve().parent.relative_to(PACKAGE_ROOT.parent).as_posix()

    @classmethod
    def from_function(cls, py_func, py_file):
        if PACKAGE_ROOT not in Path(py_file).resolve().parents:
            return None  # not one of ours: numba's own locators
        return super().from_function(py_func, py_file)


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


def use_package_cache() -> Path:
    """Install the locator and choose (and seed) the cache folder; call before any kernel module is imported.

    Returns the cache folder. Harmless when called again.
    """
    if PackageCacheLocator not in caching.CacheImpl._locator_classes:
        caching.CacheImpl._locator_classes.insert(0, PackageCacheLocator)
    if os.environ.get("NUMBA_CACHE_DIR"):
        return Path(config.CACHE_DIR)
    shipped = PACKAGE_ROOT / SHIPPED_DIRNAME
    digest = _package_digest(shipped)
    cache = _writable_folder([Path.home() / ".cache" / "twospeed" / "numba" / digest,
                              Path(tempfile.gettempdir()) / f"twospeed-numba-{os.getuid()}" / digest])
    if shipped.is_dir():
        _seed(cache, shipped)
    config.CACHE_DIR = str(cache)
    return cache
