"""The Python environment an FMU runs in: the record inside the FMU, what writes it, and how to change it.

A pythonfmu FMU runs Python code, so a host that is not itself a Python process
(a C or C++ master, Simulink, Dymola) must be told which Python to load. The
FMU's bootstrap binary (``buildtools/fmu_bootstrap.c``) reads that from
``resources/python_environment.txt``: ``key=value`` lines with the interpreter
(``executable``, ``version``), its shared ``libpython``, its ``home`` (the
standard library's prefix), every module search ``path`` entry, and the
modules the FMU ``requires``. ``build_fmu.py`` records the Python it builds
with; :func:`configure_fmu` (``twospeed fmu configure FMU --python PATH``)
records another one, for example on the machine the FMU was copied to.

Run as a script by any interpreter (``PYTHON fmu_environment.py``), this file
prints that interpreter's record: it imports nothing but the standard library,
so the bootstrap binary also uses it for the ``TWOSPEED_FMU_PYTHON`` override.
"""

from __future__ import annotations

import os
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

__all__ = ["RECORD_ARCNAME", "RECORD_SCRIPT_ARCNAME", "OVERRIDE_VARIABLE", "describe_interpreter", "record_of",
           "configure_fmu", "read_record"]

#: where the record sits inside an FMU
RECORD_ARCNAME = "resources/python_environment.txt"
#: where a copy of this file sits inside an FMU (the bootstrap runs it for the override; the package copy has a
#: name of its own per FMU)
RECORD_SCRIPT_ARCNAME = "resources/python_environment.py"
#: environment variable naming an interpreter that overrides the record at run time
OVERRIDE_VARIABLE = "TWOSPEED_FMU_PYTHON"
_HEADER = ("# Python environment of this FMU, read by its binary when the host is not a Python process.\n"
           "# Change it with: twospeed fmu configure FMU --python PATH (or set TWOSPEED_FMU_PYTHON=PATH).\n")


def describe_interpreter(*, skip: tuple[str, ...] = ()) -> str:
    """The record lines of the running interpreter (no ``requires``); ``skip``: search-path entries to leave out."""
    shared = sysconfig.get_config_var("Py_ENABLE_SHARED")
    libdir = sysconfig.get_config_var("LIBDIR") or ""
    soname = sysconfig.get_config_var("INSTSONAME") or ""
    libpython = os.path.join(libdir, soname) if shared and soname else ""
    lines = [f"executable={sys.executable}", f"version={sys.version_info[0]}.{sys.version_info[1]}",
             f"libpython={libpython}", f"home={sys.base_prefix}"]
    skipped = {os.path.realpath(s) for s in skip}
    for entry in sys.path:
        if entry and os.path.exists(entry) and os.path.realpath(entry) not in skipped:
            lines.append(f"path={entry}")
    return "\n".join(lines) + "\n"


def record_of(python: str | os.PathLike, *, requires: tuple[str, ...] = ()) -> str:
    """The full record (header, interpreter, ``requires``) of the interpreter ``python``, which it prints itself."""
    try:
        proc = subprocess.run([str(python), str(Path(__file__).resolve())], capture_output=True, text=True)
    except OSError as exc:
        raise FileNotFoundError(f"--python = {str(python)!r} cannot be run ({exc.strerror}); allowed: the path of "
                                "a Python interpreter") from None
    if proc.returncode != 0:
        raise RuntimeError(f"--python {python}: the interpreter could not describe itself "
                           f"(exit code {proc.returncode}): {proc.stderr.strip()[-500:]}")
    record = _HEADER + proc.stdout + "".join(f"requires={module}\n" for module in requires)
    if "libpython=\n" in record:
        raise ValueError(f"--python {python}: the interpreter is statically linked (no shared libpython); "
                         "a host that is not a Python process needs a Python built with --enable-shared")
    return record


def read_record(text: str) -> dict[str, list[str]]:
    """Parse a record: key -> every value given for it, in order."""
    fields: dict[str, list[str]] = {}
    for line in text.splitlines():
        if line.startswith("#") or "=" not in line:
            continue
        key, value = line.split("=", 1)
        fields.setdefault(key, []).append(value)
    return fields


def configure_fmu(fmu_path: str | os.PathLike, python: str | os.PathLike) -> str:
    """Record the interpreter ``python`` in the FMU (its ``requires`` are kept); returns the new record.

    The FMU file is rewritten atomically. The interpreter is not checked for the
    required modules here: the FMU's binary does that at instantiation and says
    which one is missing.
    """
    from .fmu_archive import rewrite_archive  # not at module level: this file also runs as a script (below)

    fmu = Path(fmu_path)
    if not fmu.is_file():
        raise FileNotFoundError(f"FMU = {str(fmu)!r} does not exist")
    with zipfile.ZipFile(fmu) as zin:
        if RECORD_ARCNAME not in zin.namelist():
            raise ValueError(f"{fmu} has no {RECORD_ARCNAME}: it was not built by this project's build_fmu.py")
        requires = tuple(read_record(zin.read(RECORD_ARCNAME).decode()).get("requires", []))
        record = record_of(python, requires=requires)
    rewrite_archive(fmu, {RECORD_ARCNAME: (record.encode(), 0o644)})
    return record


if __name__ == "__main__":
    # run by path: sys.path[0] is this file's folder, not part of the interpreter's environment
    sys.stdout.write(describe_interpreter(skip=(sys.path[0],)))
