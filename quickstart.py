"""Set up the project's virtual environment on first use, then run a task in it.

    python3 quickstart.py study   # the seed's module study into results/, with figures
    python3 quickstart.py test    # the test suite (what CI runs)
    python3 quickstart.py lock    # re-resolve pyproject.toml's ranges into constraints.txt

Needs only Python >= 3.11: it creates ``.venv`` beside this file and installs
the project with its extras there, every package at the exact version of
``constraints.txt`` (again only when pyproject.toml or constraints.txt
changes), so a fresh clone runs what the developers and CI ran.
"""

from __future__ import annotations

import hashlib
import os
import re
import subprocess
import sys
import tempfile
import time
import venv
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = ROOT / ".venv"
BIN = VENV / ("Scripts" if os.name == "nt" else "bin")
PYTHON = BIN / ("python.exe" if os.name == "nt" else "python")
STAMP = VENV / ".twospeed-installed"
CONSTRAINTS = ROOT / "constraints.txt"
EXTRAS = "fmu,scale,dev"
#: Installed first, so the project is built without an isolated build environment of unpinned tools.
BUILD_TOOLS = ("pip", "setuptools")

TASKS = {
    "study": [str(BIN / "twospeed"), "study", "module", "--out", "results/module_study"],
    "test": [str(PYTHON), "-m", "pytest"],
}

# Machine-wide pip configuration may name package folders that do not exist; pip warns once per package.
_CONFIG_NOISE = re.compile(r"^WARNING: Location '.*' is ignored: it is neither a file nor a directory\.$")


def _fingerprint() -> str:
    digest = hashlib.sha256()
    for name in ("pyproject.toml", "constraints.txt"):
        digest.update((ROOT / name).read_bytes())
    return digest.hexdigest()


def _pip(python: Path, *args: str) -> None:
    """Run pip in ``python``'s environment, showing one line per package it collects."""
    command = [str(python), "-m", "pip", "--disable-pip-version-check", "--no-input", *args]
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    assert proc.stdout is not None
    for line in proc.stdout:
        line = line.rstrip()
        if line.startswith(("Collecting ", "Successfully installed", "ERROR", "error")):
            print(f"  {line[:110]}", flush=True)
        elif line.startswith("WARNING") and not _CONFIG_NOISE.match(line):
            print(f"  {line}", flush=True)
    if proc.wait() != 0:
        sys.exit(f"pip failed ({' '.join(args[:3])} ...): exit code {proc.returncode}")


def _install(python: Path, constraints: list[str]) -> None:
    _pip(python, "install", *constraints, "--upgrade", *BUILD_TOOLS)
    _pip(python, "install", *constraints, "--no-build-isolation", "-e", f"{ROOT}[{EXTRAS}]")


def ensure_environment() -> None:
    """Create .venv and install the project (editable, with extras, locked versions) unless it is up to date."""
    if STAMP.exists() and STAMP.read_text() == _fingerprint() and PYTHON.exists():
        return
    if sys.version_info < (3, 11):  # noqa: UP036 - this script runs before any check of the interpreter
        sys.exit(f"Python >= 3.11 is required, this is {sys.version.split()[0]}")
    start = time.monotonic()
    print(f"setting up {VENV} from constraints.txt (first use, a few minutes) ...", flush=True)
    if not PYTHON.exists():
        venv.EnvBuilder(with_pip=True).create(VENV)
    _install(PYTHON, ["--constraint", str(CONSTRAINTS)])
    STAMP.write_text(_fingerprint())
    print(f"environment ready in {time.monotonic() - start:.0f} s", flush=True)


def lock() -> int:
    """Resolve pyproject.toml's ranges afresh in a scratch environment and write the result to constraints.txt."""
    with tempfile.TemporaryDirectory() as scratch:
        python = Path(scratch) / "bin" / "python"
        print("resolving pyproject.toml's ranges in a scratch environment ...", flush=True)
        venv.EnvBuilder(with_pip=True).create(scratch)
        _install(python, [])
        frozen = subprocess.run(
            [str(python), "-m", "pip", "freeze", "--all", "--exclude-editable"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout
    pins = sorted((line for line in frozen.splitlines() if "==" in line), key=str.lower)
    header = [
        "# Exact versions that quickstart.py installs (and CI uses); pyproject.toml keeps the compatible ranges.",
        "# Refresh with: python3 quickstart.py lock   (then run the tests and commit this file)",
    ]
    CONSTRAINTS.write_text("\n".join(header + pins) + "\n")
    print(f"wrote {len(pins)} pins to {CONSTRAINTS}")
    return 0


def main(argv: list[str]) -> int:
    if argv[:1] == ["lock"]:
        return lock()
    if not argv or argv[0] not in TASKS:
        print(__doc__)
        return 2
    ensure_environment()
    return subprocess.run([*TASKS[argv[0]], *argv[1:]], cwd=ROOT).returncode


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
