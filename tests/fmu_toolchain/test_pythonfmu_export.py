"""The fixed pythonfmu export library: clean process exit, Python exceptions -> fmi2Error.

See buildtools/pythonfmu_export.py for the defects of the stock pythonfmu 0.7.0
binary and buildtools/pythonfmu-export/PROVENANCE.md for our changes. Each FMU run is a
separate process (conftest.run_probe).
"""

from __future__ import annotations

import math
import re
import shutil
import zipfile
from concurrent.futures import ThreadPoolExecutor

import pytest

PROBE_IDENTIFIER = "ToolchainProbe"  # class name of the probe slave (conftest.PROBE_SOURCE)

FMI_DISCARD, FMI_ERROR, FMI_FATAL = 2, 3, 4
X_AFTER_RESET = 1.0 - 0.99**10  # 10 explicit Euler steps of dx/dt = 1 - x, dt = 0.01
# PYTHONMALLOC=debug poisons freed Python memory: touching a released slave object crashes
# (the stock binary then dies with SIGSEGV, see test_stock_library_is_fatal_and_unsafe).
DEBUG_MALLOC = {"PYTHONMALLOC": "debug"}
# first line of a memcheck error report
VALGRIND_ERROR = (
    r"^==\d+== (Invalid |Conditional jump|Use of uninitialised|Syscall param|Mismatched free|Source and destination)"
)


# ----------------------------------------------------------------------------- build + install


def test_library_is_cached_and_installed(export_module, fixed_library, probe_fmus):
    assert fixed_library.is_file()
    assert fixed_library.parent.parent == export_module.DEFAULT_CACHE_DIR.resolve()
    mtime = fixed_library.stat().st_mtime_ns
    assert export_module.fixed_export_library() == fixed_library  # cache hit, no rebuild
    assert fixed_library.stat().st_mtime_ns == mtime

    arcname = f"binaries/linux64/{PROBE_IDENTIFIER}.so"  # pythonfmu renames the library per model
    with zipfile.ZipFile(probe_fmus["fixed"]) as zf:
        assert zf.read(arcname) == fixed_library.read_bytes()
        # the library reads the GUID and the variables from a copy of the model description in resources/
        assert zf.read(export_module.RESOURCE_DESCRIPTION) == zf.read("modelDescription.xml")
        fixed_entries = sorted(zf.namelist())
    with zipfile.ZipFile(probe_fmus["stock"]) as zf:
        assert zf.read(arcname) != fixed_library.read_bytes()
        assert sorted([*zf.namelist(), export_module.RESOURCE_DESCRIPTION]) == fixed_entries
    assert export_module.fmu_has_fixed_library(probe_fmus["fixed"])
    assert not export_module.fmu_has_fixed_library(probe_fmus["stock"])


def test_install_is_idempotent_and_rejects_foreign_fmus(export_module, fixed_library, probe_fmus, tmp_path):
    copy = tmp_path / "again.fmu"
    shutil.copy(probe_fmus["fixed"], copy)
    export_module.install_into_fmu(copy, fixed_library)
    assert copy.read_bytes() == probe_fmus["fixed"].read_bytes()

    foreign = tmp_path / "foreign.fmu"
    with zipfile.ZipFile(probe_fmus["stock"]) as zin, zipfile.ZipFile(foreign, "w") as zout:
        for info in zin.infolist():
            data = zin.read(info.filename)
            if info.filename == "modelDescription.xml":
                data = data.replace(b'generationTool="PythonFMU 0.7.0"', b'generationTool="OtherTool 1.0"')
            zout.writestr(info, data)
    with pytest.raises(ValueError, match="PythonFMU 0.7.0"):
        export_module.install_into_fmu(foreign, fixed_library)


# ----------------------------------------------------------------------------- exit crash


@pytest.mark.slow
def test_process_exit_is_clean_20_runs(probe, probe_fmus):
    """20 fresh processes simulate the FMU and exit normally; every other one JITs and runs a
    numba kernel inside do_step (the case where the stock binary's exit crash showed up)."""

    def one(i):
        return i % 2 == 0, probe(probe_fmus["fixed"], "simulate", *(("--numba",) if i % 2 == 0 else ()))

    with ThreadPoolExecutor(max_workers=2) as pool:
        runs = list(pool.map(one, range(20)))
    codes = [r.returncode for _, r in runs]
    bad = [r for _, r in runs if r.returncode != 0]
    assert not bad, f"exit codes {codes}\n{bad[0].describe()}"
    for numba, r in runs:
        expected = 1.0 - math.exp(-1.0) if numba else 1.0 - 0.99**100  # RK4 vs explicit Euler, 100 steps
        assert r.last["x_end"] == pytest.approx(expected, abs=1e-6)


def _export_library_errors(valgrind_stderr: str) -> list[str]:
    """memcheck error reports whose stack runs through the FMU's binary."""
    blocks = re.split(r"==\d+== \n", valgrind_stderr)
    return [
        b
        for b in blocks
        if re.search(VALGRIND_ERROR, b, re.M) and (f"{PROBE_IDENTIFIER}.so" in b or "finalizePythonInterpreter" in b)
    ]


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("valgrind") is None, reason="valgrind not installed")
def test_process_exit_has_no_invalid_access_in_export_library(probe, probe_fmus):
    """Deterministic check of the exit fix: memcheck reports no error inside the FMU binary.

    Control: the stock binary gives "Invalid read of size 4 at finalizePythonInterpreter ...
    block free'd by __run_exit_handlers" every time (the exit crash is that use-after-free),
    so the check can fail. Errors outside the FMU binary (ld.so's strncmp over-reads) are
    not ours and ignored.
    """
    valgrind = ("valgrind", "--error-exitcode=0", "--num-callers=30", "--undef-value-errors=no")
    with ThreadPoolExecutor(max_workers=2) as pool:
        fixed, stock = pool.map(
            lambda k: probe(probe_fmus[k], "simulate", prefix=valgrind, timeout=300), ["fixed", "stock"]
        )
    for run in (fixed, stock):
        assert run.returncode == 0, run.describe()
        assert run.last["x_end"] == pytest.approx(1.0 - 0.99**100)
        assert "ERROR SUMMARY" in run.stderr, run.stderr[-2000:]
    assert any("finalizePythonInterpreter" in b for b in _export_library_errors(stock.stderr)), stock.stderr[-4000:]
    ours = _export_library_errors(fixed.stderr)
    assert not ours, "\n".join(ours)


# ----------------------------------------------------------------------------- exceptions


def _assert_recovered(run):
    res = run.last
    assert run.returncode == 0, run.describe()
    assert res["reset_status"] == 0
    assert res["x_after_reset"] == pytest.approx(X_AFTER_RESET)
    assert res["terminate_status"] == 0


def test_exception_in_exit_initialization_mode_is_error(probe, probe_fmus):
    run = probe(probe_fmus["fixed"], "exit_init", "--log", env=DEBUG_MALLOC)
    res = run.last
    assert res["status"] == FMI_ERROR, run.describe()
    msgs = res["messages_after_error"]
    # what the slave logged before raising is flushed, then the exception text
    assert [1, "probe: about to fail in exit_initialization_mode"] in msgs
    errors = [m for s, m in msgs if s == FMI_ERROR]
    assert len(errors) == 1 and "RuntimeError('probe: boom in exit_initialization_mode')" in errors[0]
    assert "exitInitializationMode" in errors[0]
    _assert_recovered(run)


def test_exception_in_do_step_is_error_and_logged_without_debug_logging(probe, probe_fmus):
    run = probe(probe_fmus["fixed"], "do_step", env=DEBUG_MALLOC)  # loggingOn=False
    res = run.last
    assert res["status"] == FMI_ERROR, run.describe()
    assert res["t_fail"] == pytest.approx(0.05)
    errors = [m for s, m in res["messages_after_error"] if s == FMI_ERROR]
    assert len(errors) == 1 and "ZeroDivisionError('probe: boom in do_step at t=0.05')" in errors[0]
    _assert_recovered(run)


def test_exception_in_setter_is_error(probe, probe_fmus):
    run = probe(probe_fmus["fixed"], "setter", env=DEBUG_MALLOC)
    res = run.last
    assert res["status"] == FMI_ERROR, run.describe()
    errors = [m for s, m in res["messages_after_error"] if s == FMI_ERROR]
    assert len(errors) == 1 and "ValueError('probe: negative input u=-1.0')" in errors[0]
    _assert_recovered(run)


def test_do_step_false_is_still_discard(probe, probe_fmus):
    run = probe(probe_fmus["fixed"], "discard", env=DEBUG_MALLOC)
    res = run.last
    assert res["status"] == FMI_DISCARD, run.describe()
    assert res["messages_after_error"] == []
    _assert_recovered(run)


def test_stock_library_is_fatal_and_unsafe(probe, probe_fmus):
    """Control: the same probe tells the stock binary apart (fmi2Fatal, then freed objects are used)."""
    run = probe(probe_fmus["stock"], "do_step", env=DEBUG_MALLOC)
    assert run.results and run.results[0]["status"] == FMI_FATAL, run.describe()
    assert run.results[0]["messages_after_error"] == []  # stock logs nothing unless loggingOn
    assert run.returncode != 0, run.describe()  # SIGSEGV (-11) on the released slave objects
