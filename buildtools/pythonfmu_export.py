"""Build a fixed copy of pythonfmu's FMI export library and put it into FMUs.

pythonfmu 0.7.0 ships a prebuilt ``libpythonfmu-export.so``; every FMU it
builds carries a copy as ``binaries/linux64/<modelIdentifier>.so``. That
binary has two defects that matter to us:

1. **Exit crash.** The library keeps a namespace-scope
   ``std::shared_ptr<PyState> pyState``. At process exit glibc runs the
   library's static destructors (``__cxa_atexit``) *before* ``_dl_fini`` calls
   the library's ``__attribute__((destructor)) onLibraryUnload()``, which does
   ``pyState = nullptr`` on the already destroyed shared_ptr: it decrements a
   freed control block (a use-after-free write, valgrind: "Invalid read ... in
   finalizePythonInterpreter ... block free'd by __run_exit_handlers"). Mostly
   silent, sometimes ``free(): corrupted ...`` and exit code 134 (more often
   when numba/LLVM has churned the heap).
2. **Exceptions are fatal and leave dangling pointers.** ``handle_py_exception``
   calls ``cleanPyObject()`` (``Py_XDECREF`` of the slave class, instance and log
   queue, pointers *not* cleared) and throws ``fatal_error`` -> fmi2Fatal. A
   later fmi2Reset / fmi2FreeInstance / exit decrements the freed objects
   again (``PYTHONMALLOC=debug`` turns that into a segfault, exit code 139).
   And with ``loggingOn=fmi2False`` the exception text never reaches the FMU
   logger.

``buildtools/pythonfmu-export/`` holds the export library of pythonfmu 0.6.9's
sdist (the last one that ships its C++) unchanged; our changes are the patch
series ``buildtools/patches/pythonfmu-export/NNNN-*.patch``, one fix per patch
with its reason in its header: the two fixes above, 0.7.0's
``setup_experiment`` call (format ``"(dOO)"``: start, stop, tolerance; the only
difference between the stock 0.6.9 and 0.7.0 binaries), FMI 2.0 conformance
(state machine, resource URIs, GUID and variable checks, status functions, log
categories), the fast Real get/set and the scoped ``sys.path`` import
(``PROVENANCE.md`` lists them). The build applies the series to a copy of the
pristine tree with patch-ng (:func:`patched_tree`; ``buildtools/README.md``
says why that applier) and names the patch that fails.

The library is built with cmake against the running interpreter's headers
(``sysconfig`` include dir; it does not link libpython, like the stock one) and
cached in ``build/pythonfmu-export/lib-<key>/`` where the key hashes the
pristine sources, the patches, our shared headers, this recipe and the Python
version/ABI: it is rebuilt only when one of those changes. The result uses the full (not the stable) C API:
an FMU carrying it must run under the same Python minor version (and a
glibc/libstdc++ at least as new as this machine's).

API::

    fixed_export_library(cache_dir=None, *, force=False) -> pathlib.Path
    patched_sources(dest, source_dir=SOURCE_DIR) -> pathlib.Path
    series(patch_dir) -> list[pathlib.Path]; apply_patch(patch, tree); patched_tree(pristine, patch_dir, dest)
    install_into_fmu(fmu_path, library=None) -> pathlib.Path
    fmu_has_fixed_library(fmu_path) -> bool
    ExportBuildError  (RuntimeError subclass raised when the build fails)
    PatchSeriesError  (ExportBuildError subclass: a patch of a series does not apply)

Command line: ``python buildtools/pythonfmu_export.py [--force] [FMU ...]``
builds (or reuses) the library, prints its path, and installs it into the
given FMUs.
"""

from __future__ import annotations

import argparse
import contextlib
import fcntl
import hashlib
import json
import logging
import os
import platform
import re
import shutil
import subprocess
import sys
import sysconfig
import time
import xml.etree.ElementTree as ET
import zipfile
from collections.abc import Iterator
from pathlib import Path

__all__ = [
    "ExportBuildError",
    "fixed_export_library",
    "patched_sources",
    "series",
    "apply_patch",
    "patched_tree",
    "PatchSeriesError",
    "install_into_fmu",
    "fmu_has_fixed_library",
    "SOURCE_DIR",
    "PATCHES_DIR",
    "DEFAULT_CACHE_DIR",
]

HERE = Path(__file__).resolve().parent
REPO_ROOT = HERE.parent
#: the pristine upstream tree and our patch series for it
SOURCE_DIR = HERE / "pythonfmu-export"
PATCHES_DIR = HERE / "patches"
#: our code that both export libraries include (on their include path; not part of either upstream tree)
SHARED_DIR = HERE / "shared"
#: build caches: build/ in a checkout, the per-user cache where the package is installed (site-packages may be
#: read-only)
BUILD_ROOT = (REPO_ROOT / "build" if (REPO_ROOT / "pyproject.toml").is_file()
              else Path.home() / ".cache" / "twospeed" / "build")
DEFAULT_CACHE_DIR = BUILD_ROOT / "pythonfmu-export"

#: pythonfmu version whose Python side (Fmi2Slave) the FMUs embed.
PYTHONFMU_VERSION = "0.7.0"
#: bump when the build steps below change in a way that changes the output.
RECIPE_VERSION = "2"

LIB_NAME = "libpythonfmu-export.so"
#: where the library finds the model description (GUID, variables) at fmi2Instantiate.
RESOURCE_DESCRIPTION = "resources/modelDescription.xml"
#: a string only our library contains (see handle_py_exception in PySlaveInstance.cpp).
FIXED_MARKER = b"Python exception in "


class ExportBuildError(RuntimeError):
    """Building the export library failed."""


# --------------------------------------------------------------------------- build


def _python_include_dir() -> Path:
    inc = Path(sysconfig.get_paths()["include"])
    if not (inc / "Python.h").is_file():
        raise ExportBuildError(
            f"Python.h not found in {inc} (the include dir of {sys.executable}); "
            "install the Python development headers (e.g. python3-dev)."
        )
    return inc


#: a patch of a series: four digits, a dash, a name
PATCH_NAME = re.compile(r"^(\d{4})-[\w.+-]+\.patch$")
#: our files in a pristine tree that no patch touches and the build does not read
NOT_UPSTREAM = ("PROVENANCE.md",)


class PatchSeriesError(ExportBuildError):
    """A patch of a series does not apply: the message names the patch; ``reasons`` are patch-ng's (which file,
    which hunk, the line expected and the line found)."""

    def __init__(self, message: str, reasons: tuple[str, ...] = ()) -> None:
        super().__init__("\n    ".join((message, *reasons)))
        self.reasons = reasons


def series(patch_dir: Path) -> list[Path]:
    """The patches of ``patch_dir`` in order; they must be numbered 0001, 0002, ... without gaps."""
    patches = sorted(patch_dir.glob("*.patch"))
    for expected, patch in enumerate(patches, 1):
        match = PATCH_NAME.match(patch.name)
        if match is None or int(match.group(1)) != expected:
            raise PatchSeriesError(f"{patch_dir}: {patch.name} is not patch {expected:04d}-<name>.patch of the "
                                   f"series (numbered 0001, 0002, ... without gaps)")
    if not patches:
        raise PatchSeriesError(f"{patch_dir} holds no NNNN-*.patch files")
    return patches


@contextlib.contextmanager
def _patch_ng_messages() -> Iterator[list[str]]:
    """The warnings and errors patch-ng logs while it applies a patch (why a hunk does not match)."""
    messages: list[str] = []
    handler = logging.Handler(logging.WARNING)
    handler.emit = lambda record: messages.append(record.getMessage().strip())  # type: ignore[method-assign]
    logger = logging.getLogger("patch_ng")
    logger.addHandler(handler)
    propagate, logger.propagate = logger.propagate, False
    try:
        yield messages
    finally:
        logger.removeHandler(handler)
        logger.propagate = propagate


def apply_patch(patch: Path, tree: Path) -> None:
    """Apply one patch to ``tree`` in place; PatchSeriesError naming the patch, the file and the hunk if it fails.

    patch-ng applies a hunk only at the line its header names and only if every context and removed line
    matches (no fuzz, no offset search). A patch whose changes the tree already holds counts as not applying
    (patch-ng would accept it silently): in a re-vendored release it means upstream took the fix.
    """
    try:
        import patch_ng
    except ModuleNotFoundError:
        raise ExportBuildError("patch-ng is missing: the export libraries' patch series is applied with it "
                               "(pip install 'twospeed[fmu]', or pip install patch-ng)") from None
    parsed = patch_ng.fromfile(str(patch))
    if not parsed or not parsed.items:
        raise PatchSeriesError(f"{patch.name}: not a unified diff that patch-ng can read")
    for item in parsed.items:
        created = item.target.decode().removeprefix("b/")
        if item.source == b"/dev/null" and (tree / created).exists():
            raise PatchSeriesError(f"{patch.name}: creates {created}, which the tree already has")
    with _patch_ng_messages() as messages:
        applied = parsed.apply(root=str(tree))
    if not applied or any(message.startswith("already patched") for message in messages):
        reasons = tuple(re.sub(r"b'([^']*)'", r"\1", message) for message in messages)  # paths and lines: bytes
        raise PatchSeriesError(f"{patch.name} does not apply to {tree.name}/:", reasons or ("(no reason given)",))


def patched_tree(pristine: Path, patch_dir: Path, dest: Path) -> list[Path]:
    """Copy ``pristine`` to ``dest`` (which must not exist) and apply the series of ``patch_dir``; returns it."""
    patches = series(patch_dir)
    shutil.copytree(pristine, dest, ignore=shutil.ignore_patterns(*NOT_UPSTREAM))
    for patch in patches:
        apply_patch(patch, dest)
    return patches


def _source_files(source_dir: Path = SOURCE_DIR) -> list[Path]:
    """The files of the pristine tree that the build reads (CMake files and C/C++ sources), sorted."""
    files = sorted(p for p in source_dir.rglob("*") if p.is_file() and p.name not in NOT_UPSTREAM)
    if not (source_dir / "CMakeLists.txt").is_file() or not any(p.suffix == ".cpp" for p in files):
        raise ExportBuildError(f"{source_dir} lacks the pythonfmu-export C++ sources")
    return files


def _sources_sha256(source_dir: Path = SOURCE_DIR) -> str:
    """sha256 over the pristine sources, their patch series and the shared headers (SHARED_DIR), by path."""
    h = hashlib.sha256()
    patch_dir = PATCHES_DIR / source_dir.name
    inputs = [(source_dir, p) for p in _source_files(source_dir)]
    inputs += [(patch_dir, p) for p in sorted(patch_dir.glob("*.patch"))]
    inputs += [(SHARED_DIR, p) for p in sorted(SHARED_DIR.rglob("*")) if p.is_file()]
    for root, path in inputs:
        name = f"{root.name}/{path.relative_to(root).as_posix()}"
        h.update(name.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()


def patched_sources(dest: Path, source_dir: Path = SOURCE_DIR) -> Path:
    """Write the sources the build compiles into ``dest`` (new): the pristine tree with its patch series applied,
    beside a copy of SHARED_DIR (the patched CMakeLists reach it as ``../shared``). Returns the patched tree.

    Raises PatchSeriesError (an ExportBuildError) naming the patch that does not apply."""
    tree = dest / source_dir.name
    patched_tree(source_dir, PATCHES_DIR / source_dir.name, tree)
    shutil.copytree(SHARED_DIR, dest / SHARED_DIR.name)
    return tree


def _cache_key(source_dir: Path = SOURCE_DIR) -> str:
    h = hashlib.sha256(_sources_sha256(source_dir).encode())
    for part in (
        RECIPE_VERSION,
        sys.implementation.name,
        ".".join(map(str, sys.version_info[:3])),
        str(sysconfig.get_config_var("SOABI")),
        platform.machine(),
    ):
        h.update(b"\0" + part.encode())
    return h.hexdigest()[:16]


def _run(cmd: list[str], log, cwd: Path | None = None) -> None:
    log.write(f"$ {' '.join(map(str, cmd))}\n")
    log.flush()
    try:
        proc = subprocess.run(cmd, cwd=cwd, stdout=log, stderr=subprocess.STDOUT)
    except FileNotFoundError as exc:
        raise ExportBuildError(f"required tool not found: {cmd[0]} ({exc})") from exc
    if proc.returncode != 0:
        raise ExportBuildError(f"command failed with exit code {proc.returncode}: {' '.join(map(str, cmd))}")


@contextlib.contextmanager
def _locked(lock_file: Path):
    lock_file.parent.mkdir(parents=True, exist_ok=True)
    with open(lock_file, "w") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def fixed_export_library(cache_dir: str | os.PathLike | None = None, *, force: bool = False,
                         source_dir: Path = SOURCE_DIR, platform_dir: str = "linux64",
                         cmake_args: tuple[str, ...] = ("-DUSE_PYTHON_SABI=OFF",),
                         pythonfmu_version: str = PYTHONFMU_VERSION) -> Path:
    """Return the path of our ``libpythonfmu-export.so``, building it if needed.

    The keywords past ``force`` select another export library with the same
    build (buildtools/pythonfmu3_export.py: pythonfmu3's FMI 3.0 one): its
    sources, the folder of ``binaries/`` its cmake build writes to, extra cmake
    arguments and the Python package version recorded in build-info.json.

    Builds ``buildtools/pythonfmu-export/`` with its patch series applied
    (:func:`patched_sources`) with cmake against the running Python and
    caches the result in ``<cache_dir>/lib-<key>/`` (key: sources, patches,
    recipe, Python version/ABI). ``cache_dir`` defaults to
    ``<repo>/build/pythonfmu-export``. ``force=True`` rebuilds. Safe to call
    from several processes at once (file lock). Raises ExportBuildError, with
    the log path and its tail, if anything fails.
    """
    if not sys.platform.startswith("linux") or platform.machine() not in ("x86_64", "AMD64"):
        raise ExportBuildError(f"only linux64 is supported, not {sys.platform}/{platform.machine()}")
    cache = Path(cache_dir) if cache_dir is not None else DEFAULT_CACHE_DIR
    cache = cache.resolve()
    key = _cache_key(source_dir)
    out_dir = cache / f"lib-{key}"
    lib = out_dir / LIB_NAME
    cache.mkdir(parents=True, exist_ok=True)
    gitignore = cache / ".gitignore"
    if not gitignore.exists():
        gitignore.write_text("# build cache of buildtools/pythonfmu_export.py\n*\n")
    with _locked(cache / ".lock"):
        if lib.is_file() and not force:
            return lib
        log_path = cache / f"build-{key}.log"
        work = cache / f"work-{key}"
        shutil.rmtree(work, ignore_errors=True)
        try:
            with open(log_path, "w") as log:
                inc = _python_include_dir()
                sources_sha256 = _sources_sha256(source_dir)
                build = work / "cmake-build"
                # Development.Module needs only the headers; point FindPython at ours
                # (a pyenv/venv interpreter's include dir is not on cmake's search path).
                patched = patched_sources(work / "src", source_dir)
                _run(
                    [
                        "cmake",
                        "-S",
                        str(patched),
                        "-B",
                        str(build),
                        "-DCMAKE_BUILD_TYPE=Release",
                        f"-DPython3_INCLUDE_DIR={inc}",
                        *cmake_args,
                    ],
                    log,
                )
                _run(["cmake", "--build", str(build), "--parallel", str(os.cpu_count() or 2)], log)
                built = build / "binaries" / platform_dir / LIB_NAME
                if not built.is_file():
                    raise ExportBuildError(f"build finished but {built} is missing")
                data = built.read_bytes()
                if not data.startswith(b"\x7fELF") or FIXED_MARKER not in data:
                    raise ExportBuildError(f"{built} is not an ELF library built from {source_dir}")
                out_dir.mkdir(parents=True, exist_ok=True)
                tmp = out_dir / (LIB_NAME + ".tmp")
                shutil.copy2(built, tmp)
                os.replace(tmp, lib)
                (out_dir / "build-info.json").write_text(
                    json.dumps(
                        {
                            "key": key,
                            "sources": str(source_dir.relative_to(REPO_ROOT)),
                            "patches": [p.name for p in series(PATCHES_DIR / source_dir.name)],
                            "sources_sha256": sources_sha256,
                            "pythonfmu_version": pythonfmu_version,
                            "python": sys.version,
                            "python_executable": sys.executable,
                            "soabi": sysconfig.get_config_var("SOABI"),
                            "library_sha256": hashlib.sha256(data).hexdigest(),
                            "built_at": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                        },
                        indent=2,
                    )
                    + "\n"
                )
        except ExportBuildError as exc:
            tail = ""
            with contextlib.suppress(OSError):
                tail = "".join(log_path.read_text(errors="replace").splitlines(True)[-40:])
            raise ExportBuildError(f"{exc}\n(full log: {log_path})\n{tail}") from None
        shutil.rmtree(work, ignore_errors=True)
        return lib


# --------------------------------------------------------------------------- FMUs


def _fmu_library_arcname(zf: zipfile.ZipFile, fmu_path: Path) -> str:
    try:
        root = ET.fromstring(zf.read("modelDescription.xml"))
    except KeyError:
        raise ValueError(f"{fmu_path} has no modelDescription.xml") from None
    tool = root.get("generationTool", "")
    if tool != f"PythonFMU {PYTHONFMU_VERSION}":
        raise ValueError(
            f"{fmu_path} was generated by {tool!r}; the fixed library is made for "
            f"'PythonFMU {PYTHONFMU_VERSION}' FMUs (its setup_experiment call matches that version)"
        )
    cs = root.find("CoSimulation")
    if cs is None or not cs.get("modelIdentifier"):
        raise ValueError(f"{fmu_path}: no CoSimulation modelIdentifier in modelDescription.xml")
    arcname = f"binaries/linux64/{cs.get('modelIdentifier')}.so"
    if arcname not in zf.namelist():
        raise ValueError(f"{fmu_path} has no {arcname}")
    return arcname


def install_into_fmu(fmu_path: str | os.PathLike, library: str | os.PathLike | None = None) -> Path:
    """Replace ``binaries/linux64/<modelIdentifier>.so`` of a pythonfmu FMU with the fixed library.

    pythonfmu copies ``libpythonfmu-export.so`` into the FMU under the model
    identifier's name. The library reads the GUID and the variables from a copy
    of modelDescription.xml in ``resources/`` (importers need not extract the
    FMU's own one), which this writes too: call it after the last change of
    modelDescription.xml. ``library`` defaults to :func:`fixed_export_library`.
    The FMU is rewritten atomically (other entries are copied unchanged);
    calling it twice is harmless. Returns the FMU path.
    """
    fmu = Path(fmu_path)
    lib_bytes = Path(library if library is not None else fixed_export_library()).read_bytes()
    with zipfile.ZipFile(fmu) as zin:
        arcname = _fmu_library_arcname(zin, fmu)
        description = zin.read("modelDescription.xml")
        names = set(zin.namelist())
        if zin.read(arcname) == lib_bytes and RESOURCE_DESCRIPTION in names and (
                zin.read(RESOURCE_DESCRIPTION) == description):
            return fmu
    from twospeed.cosim.fmu_archive import rewrite_archive

    rewrite_archive(fmu, {arcname: (lib_bytes, 0o755), RESOURCE_DESCRIPTION: (description, 0o644)})
    return fmu


def fmu_has_fixed_library(fmu_path: str | os.PathLike) -> bool:
    """True if the FMU's linux64 binary is our export library (by its marker string)."""
    fmu = Path(fmu_path)
    with zipfile.ZipFile(fmu) as zf:
        return FIXED_MARKER in zf.read(_fmu_library_arcname(zf, fmu))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("fmus", nargs="*", help="pythonfmu FMUs to install the fixed library into")
    parser.add_argument("--force", action="store_true", help="rebuild even if cached")
    parser.add_argument("--cache-dir", default=None, help=f"default: {DEFAULT_CACHE_DIR}")
    args = parser.parse_args(argv)
    try:
        lib = fixed_export_library(args.cache_dir, force=args.force)
    except ExportBuildError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(lib)
    for fmu in args.fmus:
        install_into_fmu(fmu, lib)
        print(f"installed into {fmu}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
