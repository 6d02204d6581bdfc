"""Scenario runs for the sections that drive FMUs: copies with absolute FMU paths, a clean run, the FMUs built."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from twospeed.cosim.report import RunReport
from twospeed.cosim.runner import run_scenario

from .common import ROOT, log


def scenario_copy(src: Path, folder: Path, replace: dict[str, str] | None = None) -> Path:
    """A copy of a scenario file with absolute FMU paths (and optional text replacements)."""
    text = src.read_text()
    text = re.sub(r'path = "\.\./dist/', f'path = "{ROOT / "dist"}/', text)
    for a, b in (replace or {}).items():
        if a not in text:
            raise RuntimeError(f"{src.name}: {a!r} not found")
        text = text.replace(a, b)
    dst = folder / src.name
    dst.write_text(text)
    return dst


def run_scenario_afresh(scenario: Path, out: Path) -> RunReport:
    """Run a scenario into out from scratch (no resume); a failed point is an error."""
    if out.exists():
        shutil.rmtree(out)  # the runner resumes from checkpoints: start clean
    t = time.perf_counter()
    rep = run_scenario(scenario, out, progress=False)
    log(f"  {scenario.name}: {time.perf_counter() - t:.1f} s, failures {rep.failures or 'none'}")
    if rep.failures:
        raise RuntimeError(f"{scenario}: {rep.failures}")
    return rep


def ensure_fmus() -> None:
    """Build the transmission, engine and rotor FMUs into dist/ (build_fmu.py) unless all are there."""
    need = ["TwoSpeedTransmission.fmu", "TurboshaftEngine.fmu", "MainRotor.fmu"]
    if not all((ROOT / "dist" / n).exists() for n in need):
        log("building the FMUs (build_fmu.py)")
        subprocess.run([sys.executable, str(ROOT / "build_fmu.py")], cwd=ROOT, check=True)


@contextmanager
def scratch_folder() -> Iterator[Path]:
    """A temporary folder for scenario copies and their runs, removed afterwards: nothing outside docs/ is written."""
    with tempfile.TemporaryDirectory(prefix="twospeed_report_") as folder:
        yield Path(folder)
