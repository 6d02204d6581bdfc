"""Shared fixtures (the standard parameter set, the session's FMU build), a non-interactive matplotlib, and the
test tiers: a test is marked ``fmu`` when it uses a fixture that builds an FMU or its export library, wherever
it lives, so ``-m "not fmu"`` builds none."""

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

#: Fixtures that build an FMU (or pythonfmu's export library, for the toolchain's probe FMUs): the session's
#: fmu_dist and tests/fmu_toolchain's fixtures. A test that uses one, directly or through other fixtures, is fmu.
FMU_BUILD_FIXTURES = frozenset({"fmu_dist", "probe_fmus", "fixed_library"})


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """Mark fmu every test whose fixture closure holds an FMU build (item.fixturenames is the closure)."""
    for item in items:
        if FMU_BUILD_FIXTURES.intersection(getattr(item, "fixturenames", ())):
            item.add_marker(pytest.mark.fmu)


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
