"""The FMU in a host that is not a Python process: a C program compiled here, run with an empty environment.

The host (c_host.c) dlopens the FMU's binary as Simulink, Dymola or a C++
master would, from a folder whose name has a space and a non-ASCII letter, and
runs under ``env -i`` (no PATH, PYTHONHOME, PYTHONPATH or HOME): the FMU must
find its Python from its own record (resources/python_environment.txt). A
record pointing nowhere, or at a Python without the FMU's dependencies, must
give a NULL instance and one message that names the fix.
"""

from __future__ import annotations

import math
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description

from twospeed.cosim.fmu_environment import RECORD_ARCNAME, configure_fmu, read_record

HERE = Path(__file__).resolve().parent
REPO_ROOT = HERE.parents[1]
FMI_HEADERS = REPO_ROOT / "buildtools" / "pythonfmu-export" / "src" / "fmi"
N_STEPS = 1000
STEP_S = 1e-4
INSTANTIATE_FAILED = 3  # c_host.c's exit code for a NULL instance
FIX_HINT = "pip install 'twospeed[fmu]'"


@pytest.fixture(scope="module")
def c_host(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """c_host.c compiled with the system C compiler."""
    compiler = shutil.which("gcc") or shutil.which("cc")
    assert compiler, "no C compiler on PATH"
    exe = tmp_path_factory.mktemp("c_host") / "c_host"
    subprocess.run([compiler, "-O2", f"-I{FMI_HEADERS}", str(HERE / "c_host.c"), "-o", str(exe), "-ldl", "-lm"],
                   check=True)
    return exe


def _extract(fmu: str, parent: Path) -> Path:
    folder = parent / "FMU prüfung ß"  # a space and non-ASCII letters: the resource URI is percent-encoded
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(folder)
    for so in (folder / "binaries").rglob("*.so"):
        so.chmod(0o755)
    return folder


def _run_c_host(exe: Path, folder: Path, fmu: str) -> tuple[subprocess.CompletedProcess, list[str]]:
    md = read_model_description(fmu)
    reals = [v for v in md.modelVariables if v.type == "Real" and v.causality == "output"]
    cmd = ["env", "-i", str(exe), str(folder / "binaries" / "linux64" / f"{md.coSimulation.modelIdentifier}.so"),
           (folder / "resources").as_uri(), md.guid, str(N_STEPS), repr(STEP_S),
           *(str(v.valueReference) for v in reals)]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300), [v.name for v in reals]


def test_c_host_with_an_empty_environment_runs_1000_steps_and_reads_every_output(c_host, fmu_build, tmp_path):
    folder = _extract(fmu_build["fmu"], tmp_path)
    proc, names = _run_c_host(c_host, folder, fmu_build["fmu"])
    assert proc.returncode == 0, proc.stdout + proc.stderr
    values = [float(x) for x in proc.stdout.splitlines()[-1].split()[1:]]
    assert len(values) == len(names) > 0
    assert all(math.isfinite(x) for x in values)
    named = dict(zip(names, values))
    # 1000 steps of 0.1 ms at the start speed of 100 rad/s: gear 1 turned by about 10 rad
    assert named["theta_1_rad"] == pytest.approx(100.0 * N_STEPS * STEP_S, rel=0.05)


def _rewrite_paths(folder: Path, paths: list[str]) -> None:
    record = folder / RECORD_ARCNAME
    kept = [line for line in record.read_text().splitlines() if not line.startswith("path=")]
    record.write_text("\n".join(kept + [f"path={p}" for p in paths]) + "\n")


@pytest.mark.parametrize("case", ["site_packages_missing", "dependencies_missing"])
def test_c_host_with_an_incomplete_environment_gets_null_and_the_fix(c_host, fmu_build, tmp_path, case):
    folder = _extract(fmu_build["fmu"], tmp_path)
    fields = read_record((folder / RECORD_ARCNAME).read_text())
    stdlib = [p for p in fields["path"] if "site-packages" not in p]
    if case == "site_packages_missing":
        _rewrite_paths(folder, [*stdlib, str(tmp_path / "nowhere" / "site-packages")])
        expected = "does not exist"
    else:  # a real, empty site-packages: Python starts, numpy is missing
        (tmp_path / "empty-site-packages").mkdir()
        _rewrite_paths(folder, [*stdlib, str(tmp_path / "empty-site-packages")])
        expected = "lacks the module numpy"
    proc, _ = _run_c_host(c_host, folder, fmu_build["fmu"])
    assert proc.returncode == INSTANTIATE_FAILED, proc.stdout + proc.stderr
    logged = [line for line in proc.stdout.splitlines() if line.startswith("log ")]
    assert len(logged) == 1, logged
    assert expected in logged[0] and FIX_HINT in logged[0] and "twospeed fmu configure" in logged[0]


def test_configure_records_the_given_python_and_keeps_the_requirements(fmu_build, tmp_path):
    fmu = tmp_path / "copy.fmu"
    shutil.copy(fmu_build["fmu"], fmu)
    with zipfile.ZipFile(fmu) as zf:
        before = read_record(zf.read(RECORD_ARCNAME).decode())
    record = read_record(configure_fmu(fmu, sys.executable))
    with zipfile.ZipFile(fmu) as zf:
        assert read_record(zf.read(RECORD_ARCNAME).decode()) == record
        assert zf.testzip() is None
    assert record["requires"] == before["requires"] == ["numpy", "numba", "scipy"]
    assert record["executable"] == [sys.executable]
    assert any(Path(p).name == "site-packages" for p in record["path"])
