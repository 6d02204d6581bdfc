"""`pip install twospeed[fmu]`, then `twospeed fmu build` from any folder: the FMU sources and build tools ship
in the wheel (pyproject.toml package data, twospeed/cosim/fmu_build_data/), and an FMU built from the installed package
runs and gives the checkout's FMU's results."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import venv
import zipfile
from pathlib import Path

import pytest

REPO_ROOT = Path(__file__).resolve().parents[2]
PROBE = ("import json, sys; from fmpy import simulate_fmu; "
         "r = simulate_fmu(sys.argv[1], stop_time=0.004, output_interval=0.001, "
         "output=['omega_1_rad_s', 'mesh_force_12_max_N', 'internal_steps']); "
         "print(json.dumps({n: r[n].tolist() for n in r.dtype.names}))")


#: the fresh environment's own path only: a PYTHONPATH of this process must not bring the checkout back
ENV = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "PYTHONHOME")}


def _run(cmd: list[str], cwd: Path, timeout: float = 900) -> str:
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout, env=ENV)
    assert proc.returncode == 0, f"{cmd}\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    return proc.stdout


@pytest.mark.slow
def test_fmu_built_from_the_installed_wheel_in_a_fresh_venv(tmp_path: Path, fmu_dist: Path) -> None:
    # the wheel of a copy of the checkout's sources (setuptools' build/ of the checkout may hold stale files)
    source = tmp_path / "source"
    shutil.copytree(REPO_ROOT, source, symlinks=True, ignore=shutil.ignore_patterns(
        ".git", ".venv", "build", "dist", "*.egg-info", "__pycache__", ".hypothesis", ".*_cache", "results"))
    wheels = tmp_path / "wheels"
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(wheels),
          str(source)], cwd=tmp_path)
    wheel = next(wheels.glob("twospeed-*.whl"))
    with zipfile.ZipFile(wheel) as zf:
        names = set(zf.namelist())
    data = "twospeed/cosim/fmu_build_data"
    assert {f"{data}/fmu_src/TwoSpeedTransmission.py", f"{data}/buildtools/fmu_bootstrap.c",
            f"{data}/buildtools/pythonfmu-export/src/pythonfmu/fmi2.cpp", f"{data}/buildtools/revendor.py",
            f"{data}/buildtools/patches/pythonfmu-export/upstream.json",
            f"{data}/buildtools/shared/pythonfmu/FastReals.hpp",
            f"{data}/buildtools/pythonfmu3-export/src/cppfmu/fmi_functions.cpp"} <= names
    # a fresh environment with the wheel; its dependencies are this environment's (no index is needed)
    fresh = tmp_path / "fresh"
    venv.create(fresh, with_pip=False)
    python = fresh / "bin" / "python"
    _run([sys.executable, "-m", "pip", "--python", str(python), "install", "-q", "--no-deps", "--no-index",
          str(wheel)], cwd=tmp_path)
    site = Path(_run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                     cwd=tmp_path).strip())
    (site / "dependencies.pth").write_text(sysconfig.get_paths()["purelib"] + "\n")
    where = _run([str(python), "-c", "import twospeed; print(twospeed.__file__)"], cwd=tmp_path).strip()
    assert where.startswith(str(site)), where
    # build from a folder that is not the checkout, then run the FMU there
    work = tmp_path / "elsewhere"
    work.mkdir()
    out = _run([str(fresh / "bin" / "twospeed"), "fmu", "build", "--fmi", "2", "--out", "fmus"], cwd=work)
    assert "TwoSpeedTransmission.fmu: 0 problem(s)" in out, out
    fmu = work / "fmus" / "TwoSpeedTransmission.fmu"
    assert _run([str(python), "-c", PROBE, str(fmu)], cwd=work) == \
        _run([str(python), "-c", PROBE, str(fmu_dist / "TwoSpeedTransmission.fmu")], cwd=work)
