"""The report generator (docs/make_report.py over docs/report/): every section module is reachable by name, a
wrong name is refused with the allowed ones, and BLAS runs on one thread."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DRIVER = ROOT / "docs" / "make_report.py"


def _driver():
    sys.path.insert(0, str(DRIVER.parent))
    try:
        spec = importlib.util.spec_from_file_location("make_report", DRIVER)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
    finally:
        sys.path.remove(str(DRIVER.parent))
    return module


def test_every_section_module_is_a_section_of_the_driver():
    sections = _driver().SECTIONS
    modules = {p.stem for p in (ROOT / "docs" / "report").glob("*.py")
               if "\ndef run() -> None:" in p.read_text()}
    assert modules == set(sections)
    assert all(fn.__name__ == "run" and fn.__module__ == f"report.{name}" for name, fn in sections.items())


@pytest.mark.slow  # a fresh interpreter importing every layer: 3-20 s on a shared 2-core machine
def test_an_unknown_section_is_refused_naming_it_and_the_allowed_ones():
    proc = subprocess.run([sys.executable, str(DRIVER), "--only", "checks,nosuch"], cwd=ROOT,
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2
    assert "nosuch" in proc.stderr and "'continuation'" in proc.stderr
    assert proc.stdout == ""  # refused before any section ran


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="counts threads in /proc (Linux)")
@pytest.mark.slow  # a fresh interpreter importing every layer
def test_the_driver_limits_blas_to_one_thread_before_numpy_loads():
    """OpenBLAS reads its thread count when numpy loads: the limit must come first (the report's shooting solves
    take 400x longer with threaded BLAS on a shared 2-core machine, and their round-off depends on the count)."""
    env = {k: v for k, v in os.environ.items() if k not in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS")}
    probe = (f"import os, runpy, sys; sys.path.insert(0, {str(DRIVER.parent)!r}); "
             f"runpy.run_path({str(DRIVER)!r}, run_name='probe'); print(len(os.listdir('/proc/self/task')))")
    proc = subprocess.run([sys.executable, "-c", probe], env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split()[-1] == "1"
