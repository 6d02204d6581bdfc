"""Build the FMU bootstrap binary (fmu_bootstrap.c) and put it, with a Python environment record, into FMUs.

The bootstrap becomes ``binaries/linux64/<modelIdentifier>.so``; the export
library it loads moves beside it as ``<modelIdentifier>_pythonfmu.so``; the
record (:mod:`twospeed.cosim.fmu_environment`) goes to
``resources/python_environment.txt``. See fmu_bootstrap.c for what the binary
does at fmi2Instantiate.

The binary is compiled with the system C compiler against the running
Python's headers (it calls Python only through function pointers, so it links
no libpython) and cached in ``build/fmu-bootstrap/<key>/`` (key: source,
headers, Python version).
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

__all__ = ["BootstrapBuildError", "bootstrap_library", "install_bootstrap", "EXPORT_SUFFIX"]

HERE = Path(__file__).resolve().parent
SOURCE = HERE / "fmu_bootstrap.c"
FMI_HEADERS = HERE / "pythonfmu-export" / "src" / "fmi"
DEFAULT_CACHE_DIR = HERE.parent / "build" / "fmu-bootstrap"
#: the export library's name beside the bootstrap: <modelIdentifier> + this (fmu_bootstrap.c: EXPORT_SUFFIX)
EXPORT_SUFFIX = "_pythonfmu.so"
_LIB_NAME = "fmu-bootstrap.so"


class BootstrapBuildError(RuntimeError):
    """Compiling the bootstrap binary failed."""


def _key(include: Path) -> str:
    digest = hashlib.sha256(SOURCE.read_bytes())
    for header in sorted(FMI_HEADERS.glob("*.h")):
        digest.update(header.read_bytes())
    digest.update(f"{sys.version_info[:2]}{include}".encode())
    return digest.hexdigest()[:16]


def bootstrap_library(cache_dir: Path | None = None) -> Path:
    """Path of the compiled bootstrap binary, compiling it (gcc, or $CC) if the cache has none."""
    include = Path(sysconfig.get_paths()["include"])
    if not (include / "Python.h").is_file():
        raise BootstrapBuildError(f"Python.h not found in {include}: install the Python development headers")
    if not (FMI_HEADERS / "fmi2Functions.h").is_file():
        raise BootstrapBuildError(f"the FMI 2.0 headers are missing from {FMI_HEADERS}")
    out = (cache_dir or DEFAULT_CACHE_DIR) / _key(include) / _LIB_NAME
    if out.is_file():
        return out
    out.parent.mkdir(parents=True, exist_ok=True)
    compiler = os.environ.get("CC", "gcc")
    partial = out.with_suffix(f".{os.getpid()}.tmp")
    cmd = [compiler, "-shared", "-fPIC", "-O2", "-fvisibility=hidden", "-Wall", "-Werror", "-Wno-format-truncation",
           f"-I{include}", f"-I{FMI_HEADERS}", str(SOURCE), "-o", str(partial), "-ldl", "-lpthread"]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True)
    except FileNotFoundError as exc:
        raise BootstrapBuildError(f"C compiler {compiler!r} not found ({exc}); set CC") from None
    if proc.returncode != 0:
        partial.unlink(missing_ok=True)
        raise BootstrapBuildError(f"{' '.join(cmd)} failed:\n{proc.stderr[-3000:]}")
    os.replace(partial, out)
    return out


def install_bootstrap(fmu_path: Path, record: str, library: Path | None = None) -> None:
    """Put the bootstrap, the export library under its new name and the record into the FMU (atomically).

    Idempotent: an FMU that has the bootstrap already keeps its export library.
    """
    from twospeed.cosim.fmu_archive import rewrite_archive
    from twospeed.cosim.fmu_environment import RECORD_ARCNAME

    boot = (library or bootstrap_library()).read_bytes()
    with zipfile.ZipFile(fmu_path) as zin:
        names = zin.namelist()
        binaries = [n for n in names if n.startswith("binaries/linux64/") and n.endswith(".so")
                    and not n.endswith(EXPORT_SUFFIX)]
        if len(binaries) != 1:
            raise ValueError(f"{fmu_path}: expected one binaries/linux64/<modelIdentifier>.so, found {binaries}")
        arcname = binaries[0]
        export_arcname = arcname[: -len(".so")] + EXPORT_SUFFIX
        export = zin.read(export_arcname) if export_arcname in names else zin.read(arcname)
    rewrite_archive(fmu_path, {arcname: (boot, 0o755), export_arcname: (export, 0o755),
                               RECORD_ARCNAME: (record.encode(), 0o644)})

if __name__ == "__main__":
    print(bootstrap_library())
