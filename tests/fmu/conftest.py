"""Fixtures of the FMU tier: build the real FMU once per session, run scenarios in fresh processes.

``python build_fmu.py --dest <tmp>`` builds (and validates) the FMU in its own
process; it is extracted once to a stable folder so that numba's cache hits
from the second process on. Every scenario runs in a new interpreter
(fmu_runner.py): a rebuilt FMU never meets a cached slave module, and each
process's exit code is checked - 0 means the FMU unloaded cleanly.
"""

from __future__ import annotations

import json
import subprocess
import sys
import zipfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest

HERE = Path(__file__).resolve().parent
REPO_ROOT = HERE.parents[1]
RUNNER = HERE / "fmu_runner.py"


@pytest.fixture(scope="session")
def fmu_build(fmu_dist: Path) -> dict[str, Any]:
    """{'fmu': path, 'unzip': extracted folder} of the session's build (tests/conftest.py: fmu_dist)."""
    dest = fmu_dist
    fmu = dest / "TwoSpeedTransmission.fmu"
    assert fmu.is_file()
    unzip = dest / "extracted"
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(unzip)
    for so in (unzip / "binaries").rglob("*.so"):
        so.chmod(0o755)
    return {"fmu": str(fmu), "unzip": str(unzip), "stdout": (dest / "build_stdout.txt").read_text()}


def _run_scenario(name: str, args: dict[str, Any], *, timeout: float = 300) -> dict[str, Any]:
    """Run one fmu_runner scenario in a fresh process; asserts exit code 0 and returns its JSON result."""
    proc = subprocess.run([sys.executable, str(RUNNER), name, json.dumps(args)], capture_output=True, text=True,
                          timeout=timeout, cwd=HERE)
    assert proc.returncode == 0, f"{name} exited with {proc.returncode}\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="session")
def scenario(fmu_build: dict[str, Any]) -> Callable[..., dict[str, Any]]:
    """scenario(name, **args) -> result; the FMU paths are filled in. The first call warms numba's cache."""
    base = {"fmu": fmu_build["fmu"], "unzip": fmu_build["unzip"]}
    _run_scenario("smoke", base)

    def run(name: str, **args: Any) -> dict[str, Any]:
        return _run_scenario(name, {**base, **args})

    return run


@pytest.fixture(scope="session")
def run_scenario() -> Callable[[str, dict[str, Any]], dict[str, Any]]:
    """run_scenario(name, args) with explicit arguments (the FMU paths included)."""
    return _run_scenario


@pytest.fixture(scope="session")
def unzipped(fmu_dist: Path, scenario, fmu_build, tmp_path_factory) -> dict[str, Path]:
    """Extracted folder per FMU (conformance tests); the transmission's is the session's warm one (numba cache)."""
    folders = {"TwoSpeedTransmission": Path(fmu_build["unzip"])}
    for name in ("TurboshaftEngine", "MainRotor"):
        folder = tmp_path_factory.mktemp(name)
        with zipfile.ZipFile(fmu_dist / f"{name}.fmu") as zf:
            zf.extractall(folder)
        folders[name] = folder
    return folders
