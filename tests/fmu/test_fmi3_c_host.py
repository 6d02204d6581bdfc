"""The FMI 3.0 transmission FMU from a plain C host (gcc, dlopen), as a non-Python FMI 3.0 master loads it.

The host loads libpython globally (the export library does not link it), then
the FMU binary from a folder with a space, '#', '%20' and a non-ASCII letter,
and runs: a NULL resource path (NULL instance and one message), then an
instance that initializes at t = 0.5 s, steps, reads a Float64, calls an FMI
function the library does not provide (fmi3GetFloat32: fmi3Error, not an
abort), terminates and is freed. The process must exit with 0: no crash at
exit either (the stock pythonfmu3 binary's static-destructor fault).
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description

C_HOST = r"""
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi3Functions.h"

static int messages = 0;

static void logger(fmi3InstanceEnvironment env, fmi3Status status, fmi3String category, fmi3String message) {
    messages++;
    printf("  log status=%d category=%s: %s\n", status, category ? category : "(null)", message);
}

#define LOAD(name) name##TYPE* name = (name##TYPE*)dlsym(fmu, #name)

int main(int argc, char** argv) {
    /* argv: libpython ("-": none, the FMU's bootstrap binary finds its Python), FMU binary, instantiation token,
       resource path, value reference of a Float64 output, start time (s), optionally "no-null" (skip the NULL
       resource path: for trying a library that crashes on it) */
    setvbuf(stdout, NULL, _IONBF, 0);
    if (strcmp(argv[1], "-") != 0 && !dlopen(argv[1], RTLD_NOW | RTLD_GLOBAL)) {
        printf("no libpython: %s\n", dlerror());
        return 2;
    }
    void* fmu = dlopen(argv[2], RTLD_NOW);
    if (!fmu) { printf("no FMU binary: %s\n", dlerror()); return 2; }
    LOAD(fmi3InstantiateCoSimulation); LOAD(fmi3FreeInstance); LOAD(fmi3EnterInitializationMode);
    LOAD(fmi3ExitInitializationMode); LOAD(fmi3DoStep); LOAD(fmi3GetFloat64); LOAD(fmi3GetFloat32);
    LOAD(fmi3Terminate);
    if (!(argc > 7 && strcmp(argv[7], "no-null") == 0)) {
        fmi3Instance none = fmi3InstantiateCoSimulation("c-host", argv[3], NULL, fmi3False, fmi3False, fmi3False,
                                                        fmi3False, NULL, 0, NULL, logger, NULL);
        printf("case [null path] instance=%s messages=%d\n", none ? "yes" : "NULL", messages);
        messages = 0;
    }
    fmi3Instance c = fmi3InstantiateCoSimulation("c-host", argv[3], argv[4], fmi3False, fmi3False, fmi3False,
                                                 fmi3False, NULL, 0, NULL, logger, NULL);
    if (!c) { printf("case [instance] NULL\n"); return 3; }
    const double start = atof(argv[6]), h = 1e-3;
    int status = fmi3EnterInitializationMode(c, fmi3False, 0.0, start, fmi3False, 0.0) | fmi3ExitInitializationMode(c);
    fmi3Boolean event, terminate, early;
    fmi3Float64 last = 0.0;
    for (int k = 0; k < 3; k++) {
        status |= fmi3DoStep(c, start + k * h, h, fmi3True, &event, &terminate, &early, &last);
    }
    fmi3ValueReference vr = (fmi3ValueReference)atoi(argv[5]);
    fmi3Float64 value = 0.0;
    status |= fmi3GetFloat64(c, &vr, 1, &value, 1);
    fmi3Float32 single = 0.0f;
    int unsupported = fmi3GetFloat32(c, &vr, 1, &single, 1);
    status |= fmi3Terminate(c);
    fmi3FreeInstance(c);
    printf("case [instance] status=%d last=%.6f value=%.6f unsupported=%d messages=%d\n", status, last, value,
           unsupported, messages);
    return 0;  /* the process exit unloads the library: its static destructors and unload hook run now */
}
"""


def _libpython() -> Path:
    path = Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("LDLIBRARY")
    if not path.is_file():
        pytest.skip(f"{path} missing: this Python has no shared libpython for a C host")
    return path


@pytest.fixture(scope="module")
def c_host3(tmp_path_factory: pytest.TempPathFactory) -> Path:
    gcc = shutil.which("gcc")
    if gcc is None:
        pytest.skip("gcc not found")
    work = tmp_path_factory.mktemp("c_host3")
    (work / "host.c").write_text(C_HOST)
    headers = Path(__file__).resolve().parents[2] / "buildtools" / "pythonfmu3-export" / "src" / "fmi"
    exe = work / "host"
    proc = subprocess.run([gcc, "-O1", "-I", str(headers), str(work / "host.c"), "-o", str(exe), "-ldl"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return exe


@pytest.mark.parametrize("host", ["python_preloaded", "empty_environment"])
def test_c_host_runs_the_fmi3_fmu_from_an_odd_folder(c_host3: Path, fmu_dist: Path, tmp_path: Path,
                                                     host: str) -> None:
    """python_preloaded: the host loads libpython and sets PYTHONHOME/PYTHONPATH; empty_environment: ``env -i``
    and no libpython, so the FMU's bootstrap binary must find its Python from resources/python_environment.txt
    (as tests/fmu/test_any_host.py checks for the FMI 2.0 FMU)."""
    fmu = fmu_dist / "TwoSpeedTransmission3.fmu"
    folder = tmp_path / "c host #1 %20 Zürich"
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(folder)
    md = read_model_description(str(fmu))
    vr = next(v.valueReference for v in md.modelVariables if v.name == "time")
    binaries = folder / "binaries" / "x86_64-linux"
    for so in binaries.glob("*.so"):
        so.chmod(0o755)
    binary = binaries / "TwoSpeedTransmission3.so"
    args = [str(binary), md.guid, f"{folder / 'resources'}/", str(vr), "0.5"]
    if host == "python_preloaded":
        env = dict(os.environ, PYTHONHOME=sys.base_prefix,
                   PYTHONPATH=os.pathsep.join(p for p in sys.path if p.endswith("site-packages")))
        cmd = [str(c_host3), str(_libpython()), *args]
    else:
        env = None
        cmd = ["env", "-i", str(c_host3), "-", *args]
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    lines = {line[6:line.index("] ")]: line for line in proc.stdout.splitlines() if line.startswith("case [")}
    assert "instance=NULL messages=1" in lines["null path"], proc.stdout
    # three steps of 1 ms from 0.5 s: the start time reached the slave, time is the last communication point
    assert "status=0 last=0.503000 value=0.503000 unsupported=3 messages=1" in lines["instance"], proc.stdout
    assert "fmi3GetFloat32 is not implemented" in proc.stdout


def test_c_host_with_a_broken_python_record_gets_null_and_the_fix(c_host3: Path, fmu_dist: Path,
                                                                  tmp_path: Path) -> None:
    """env -i and a record whose site-packages does not exist: no instance, and a message naming the fix (the
    bootstrap's, as for the FMI 2.0 FMU in tests/fmu/test_any_host.py)."""
    from twospeed.cosim.fmu_environment import RECORD_ARCNAME

    fmu = fmu_dist / "TwoSpeedTransmission3.fmu"
    folder = tmp_path / "fmu"
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(folder)
    record = folder / RECORD_ARCNAME
    lines = [line for line in record.read_text().splitlines() if not line.startswith("path=")]
    record.write_text("\n".join([*lines, f"path={tmp_path / 'nowhere' / 'site-packages'}"]) + "\n")
    binary = folder / "binaries" / "x86_64-linux" / "TwoSpeedTransmission3.so"
    binary.chmod(0o755)
    md = read_model_description(str(fmu))
    proc = subprocess.run(["env", "-i", str(c_host3), "-", str(binary), md.guid, f"{folder / 'resources'}/", "0",
                           "0", "no-null"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 3, proc.stdout + proc.stderr  # the host's exit code for a NULL instance
    logged = [line for line in proc.stdout.splitlines() if line.startswith("  log ")]
    assert len(logged) == 1, proc.stdout
    assert "does not exist" in logged[0] and "pip install 'twospeed[fmu]'" in logged[0]
    assert "status=3" in logged[0]  # fmi3Error
