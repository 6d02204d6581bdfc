"""fmi2Instantiate from a plain C host (gcc, dlopen): what a non-Python master passes, NULLs included.

The host loads libpython globally (the export library does not link it), then
the FMU binary, and calls fmi2Instantiate with each case: the accepted file
URI forms must give an instance that initializes and steps; NULL callbacks, a
NULL instance name or GUID, and malformed locations must give NULL (after one
message where a logger exists) and no crash. The process must exit with 0.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from pathlib import Path
from urllib.parse import quote

import pytest
from fmpy import read_model_description

C_HOST = r"""
#include <dlfcn.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "fmi2Functions.h"

static int messages = 0;

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status, fmi2String category,
                   fmi2String message, ...) {
    char text[4096];
    va_list args;
    va_start(args, message);
    vsnprintf(text, sizeof text, message, args);
    va_end(args);
    messages++;
    printf("  log status=%d category=%s: %s\n", status, category ? category : "(null)", text);
}

int main(int argc, char** argv) {
    /* argv: libpython, fmu binary, guid, then pairs of (case name, resource location or "NULL") */
    if (!dlopen(argv[1], RTLD_NOW | RTLD_GLOBAL)) { printf("no libpython: %s\n", dlerror()); return 2; }
    void* fmu = dlopen(argv[2], RTLD_NOW);
    if (!fmu) { printf("no FMU binary: %s\n", dlerror()); return 2; }
    fmi2InstantiateTYPE* instantiate = (fmi2InstantiateTYPE*)dlsym(fmu, "fmi2Instantiate");
    fmi2FreeInstanceTYPE* freeInstance = (fmi2FreeInstanceTYPE*)dlsym(fmu, "fmi2FreeInstance");
    fmi2SetupExperimentTYPE* setup = (fmi2SetupExperimentTYPE*)dlsym(fmu, "fmi2SetupExperiment");
    fmi2EnterInitializationModeTYPE* enter =
        (fmi2EnterInitializationModeTYPE*)dlsym(fmu, "fmi2EnterInitializationMode");
    fmi2ExitInitializationModeTYPE* exitInit =
        (fmi2ExitInitializationModeTYPE*)dlsym(fmu, "fmi2ExitInitializationMode");
    fmi2DoStepTYPE* doStep = (fmi2DoStepTYPE*)dlsym(fmu, "fmi2DoStep");
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    for (int i = 4; i + 1 < argc; i += 2) {
        const char* name = argv[i];
        const char* uri = strcmp(argv[i + 1], "NULL") == 0 ? NULL : argv[i + 1];
        const fmi2CallbackFunctions* cb = strcmp(name, "null callbacks") == 0 ? NULL : &callbacks;
        const char* instance = strcmp(name, "null instance name") == 0 ? NULL : "c-host";
        const char* guid = strcmp(name, "null guid") == 0 ? NULL : argv[3];
        fmi2Type type = strcmp(name, "model exchange") == 0 ? fmi2ModelExchange : fmi2CoSimulation;
        messages = 0;
        fmi2Component c = instantiate(instance, type, guid, uri, cb, fmi2False, fmi2False);
        int status = -1;
        if (c) {
            status = setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) | enter(c) | exitInit(c) |
                     doStep(c, 0.0, 0.01, fmi2True);
            freeInstance(c);
        }
        printf("case [%s] instance=%s status=%d messages=%d\n", name, c ? "yes" : "NULL", status, messages);
        fflush(stdout);
    }
    return 0;
}
"""


def _libpython() -> Path:
    name = sysconfig.get_config_var("LDLIBRARY")
    path = Path(sysconfig.get_config_var("LIBDIR")) / name
    if not path.is_file():
        pytest.skip(f"{path} missing: this Python has no shared libpython for a C host")
    return path


@pytest.fixture(scope="module")
def c_host(tmp_path_factory) -> Path:
    gcc = shutil.which("gcc")
    if gcc is None:
        pytest.skip("gcc not found")
    work = tmp_path_factory.mktemp("c_host")
    (work / "host.c").write_text(C_HOST)
    headers = Path(__file__).resolve().parents[2] / "buildtools" / "pythonfmu-export" / "src" / "fmi"
    exe = work / "host"
    proc = subprocess.run([gcc, "-O1", "-I", str(headers), str(work / "host.c"), "-o", str(exe), "-ldl"],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    return exe


def test_c_host_instantiate_cases(c_host, fmu_dist, tmp_path):
    folder = tmp_path / "Ünï cödé 50% #1"
    with zipfile.ZipFile(fmu_dist / "TurboshaftEngine.fmu") as zf:
        zf.extractall(folder)
    guid = read_model_description(str(fmu_dist / "TurboshaftEngine.fmu")).guid
    resources = str(folder / "resources")
    encoded = quote(resources)
    accepted = {"file:/": f"file:{encoded}", "file:///": f"file://{encoded}",
                "file://localhost/": f"file://localhost{encoded}"}
    refused_logged = {"empty": "", "null location": "NULL", "not a uri": resources,
                      "unencoded % and #": f"file://{resources}", "model exchange": f"file://{encoded}",
                      "null guid": f"file://{encoded}"}
    refused_silent = {"null callbacks": f"file://{encoded}"}
    refused_null_name = {"null instance name": f"file://{encoded}"}
    cases = {**accepted, **refused_logged, **refused_silent, **refused_null_name}
    env = dict(os.environ, PYTHONHOME=sys.base_prefix,
               PYTHONPATH=os.pathsep.join(p for p in sys.path if p.endswith("site-packages")))
    binary = folder / "binaries" / "linux64" / "TurboshaftEngine.so"
    arguments = [x for item in cases.items() for x in item]
    proc = subprocess.run([str(c_host), str(_libpython()), str(binary), guid, *arguments],
                          capture_output=True, text=True, timeout=300, env=env)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    results = {line[6:line.index("] ")]: line for line in proc.stdout.splitlines() if line.startswith("case [")}
    for name in accepted:
        assert "instance=yes status=0 " in results[name], proc.stdout
    for name in refused_logged:
        assert "instance=NULL" in results[name] and "messages=1" in results[name], proc.stdout
    for name in (*refused_silent, *refused_null_name):
        assert "instance=NULL" in results[name], proc.stdout
    assert "messages=1" in results["null instance name"]
