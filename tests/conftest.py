"""Shared fixtures: the standard parameter set and a non-interactive matplotlib."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")
# One BLAS thread: the shooting solves are small (161 unknowns), where OpenBLAS threads only wait for each other;
# on a shared 2-core machine they made the continuation tests 20-30x slower. Set before numpy loads.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

from twospeed import Parameters  # noqa: E402


@pytest.fixture(scope="session")
def standard() -> Parameters:
    return Parameters()


REPO_ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def fmu_dist(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A folder with every FMU of fmu_src/ (the FMI 2.0 ones and the FMI 3.0 transmission), built and validated
    once per session by build_fmu.py."""
    dest = tmp_path_factory.mktemp("fmu_dist")
    proc = subprocess.run([sys.executable, str(REPO_ROOT / "build_fmu.py"), "--fmi", "both", "--dest", str(dest)],
                          cwd=REPO_ROOT, capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    (dest / "build_stdout.txt").write_text(proc.stdout)
    return dest
