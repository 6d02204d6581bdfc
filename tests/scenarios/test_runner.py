"""The scenario runner driving the real FMU through fmpy: sweeps against the library, resume, faults, Dask."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from twospeed import Parameters, SweepSettings, sweep
from twospeed.core.metrics import METRIC_COLUMNS
from twospeed.cosim.runner import run_scenario

SWEEP_SCENARIO = """
kind = "sweep"
title = "short sweep"
description = "the standard sweep procedure on a short range through the FMU"
[fmu]
path = "{{dist}}/TwoSpeedTransmission.fmu"
[sweep]
omega_h_start = {start}
omega_h_stop = {stop}
omega_h_step = {step}
transient_periods = {transient}
directions = {directions}
"""
SHORT_SWEEP = SWEEP_SCENARIO.format(start=2.1, stop=2.5, step=0.1, transient=100, directions='["up", "down"]')
# Long enough to be killed midway: each point holds 4000 mesh periods (0.1-0.2 s of FMU work), so the points
# after the fourth take seconds, while the test polls the table every 50 ms.
INTERRUPTIBLE_SWEEP = SWEEP_SCENARIO.format(start=1.6, stop=2.0, step=0.025, transient=4000, directions='["up"]')
INTERRUPTIBLE_POINTS = 17
COMPARED = ["rms_dte1_um", "odte1_um", "kv1", "rms_dte2_um", "odte2_um", "kv2"]
# Agreement the model specification claims at a periodic point: halving the step changes these metrics by
# under 0.5 % (docs/model.md, checks). The FMU differs from the library sweep by more than rounding - its mesh
# phases come from the rotation angles, the library's from the nominal speed - so it is held to that bound,
# and only where the response is single-valued: 2.1-2.5 lies above the upper fold (2.04) of the stable branch
# that coexists with the swept one at 1.10-2.04, where a last-bit difference can pick the other branch.
PERIODIC_POINT_AGREEMENT = 0.005
BRANCH_MATCH = 1e-3


@pytest.mark.slow
def test_fmu_stepped_sweep_reproduces_the_library_sweep(write_scenario, tmp_path):
    report = run_scenario(write_scenario(SHORT_SWEEP), tmp_path / "out", progress=False)
    assert not report.failures
    table = pd.read_csv(report.tables["sweep"])
    settings = SweepSettings(omega_h_start=2.1, omega_h_stop=2.5, omega_h_step=0.1)
    library = {d: sweep(Parameters(), d, settings=settings).to_dataframe() for d in ("up", "down")}
    down_on_up_grid = library["down"].iloc[::-1].reset_index(drop=True)
    up_down = ((library["up"][COMPARED] - down_on_up_grid[COMPARED]) / library["up"][COMPARED]).abs()
    assert up_down.to_numpy().max() < BRANCH_MATCH  # one attractor: both library sweeps find the same orbit
    for direction in ("up", "down"):
        fmu = table[table["table"] == f"sweep_{direction}"].reset_index(drop=True)
        lib = library[direction]
        np.testing.assert_allclose(fmu["omega_h"], lib["omega_h"])
        relative = ((fmu[COMPARED] - lib[COMPARED]) / lib[COMPARED]).abs().to_numpy()
        assert relative.max() < PERIODIC_POINT_AGREEMENT, relative.max(axis=0)
        assert (fmu["omega_rigid_error"].abs() < 1e-9).all()  # the balanced torques hold the set speed
        assert set(METRIC_COLUMNS) <= set(fmu.columns) & set(lib.columns)  # one table, back-flank contact too
        np.testing.assert_allclose(fmu[["back_contact1", "back_contact2"]], lib[["back_contact1", "back_contact2"]],
                                   atol=PERIODIC_POINT_AGREEMENT)
    assert {p.name for p in report.figures} >= {"kv1.png", "rms_dte1_um.png"}
    assert (tmp_path / "out" / "run.json").exists()


def _cli(*args: str) -> list[str]:
    return [sys.executable, "-m", "twospeed", *args]


def _wait_for_rows(csv_path: Path, rows: int, proc: subprocess.Popen, timeout: float = 240) -> None:
    start = time.monotonic()
    while time.monotonic() - start < timeout:
        if csv_path.exists() and len(csv_path.read_text().splitlines()) - 1 >= rows:
            return
        assert proc.poll() is None, "the run ended before it could be interrupted"
        time.sleep(0.05)
    raise AssertionError(f"{csv_path} never reached {rows} rows")


@pytest.mark.slow
def test_interrupted_run_resumes_to_the_same_table(write_scenario, tmp_path):
    scenario = write_scenario(INTERRUPTIBLE_SWEEP)
    reference = tmp_path / "reference"
    subprocess.run(_cli("run", str(scenario), "--out", str(reference), "--quiet"), check=True, timeout=300)
    out = tmp_path / "interrupted"
    proc = subprocess.Popen(_cli("run", str(scenario), "--out", str(out), "--quiet"))
    _wait_for_rows(out / "variants" / "standard" / "sweep_up.csv", 4, proc)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=30)
    partial = pd.read_csv(out / "variants" / "standard" / "sweep_up.csv")
    assert 4 <= len(partial) < INTERRUPTIBLE_POINTS  # killed midway, finished points kept
    subprocess.run(_cli("run", str(scenario), "--out", str(out), "--quiet"), check=True, timeout=300)
    resumed = pd.read_csv(out / "sweep.csv")
    pd.testing.assert_frame_equal(resumed, pd.read_csv(reference / "sweep.csv"), check_exact=True)


STUDY = """
kind = "study"
title = "two modules"
description = "a study of two variants"
[fmu]
path = "{dist}/TwoSpeedTransmission.fmu"
[study]
parameter = "module_m"
values = [0.004, 0.005]
workers = 2
[sweep]
omega_h_start = 1.8
omega_h_stop = 2.0
omega_h_step = 0.1
directions = ["up"]
transient_periods = 2000
"""


@pytest.mark.slow
def test_a_dying_worker_fails_only_its_variant(write_scenario, tmp_path):
    scenario = write_scenario(STUDY)
    out = tmp_path / "out"
    proc = subprocess.Popen(_cli("run", str(scenario), "--out", str(out), "--quiet"), stderr=subprocess.PIPE,
                            text=True)
    victim = out / "variants" / "module_m_0.004" / "up"  # one job per variant and direction
    pid_file = victim / "pid"
    start = time.monotonic()
    while not pid_file.exists() or not (victim / "sweep_up.csv").exists():
        assert time.monotonic() - start < 240 and proc.poll() is None
        time.sleep(0.05)
    os.kill(int(pid_file.read_text()), signal.SIGKILL)  # the worker dies, as an FMU crash would kill it
    _, stderr = proc.communicate(timeout=300)
    assert proc.returncode == 1
    assert "variant 'module_m = 0.004 up' failed: worker exited with code -9" in stderr
    table = pd.read_csv(out / "sweep.csv")
    assert set(table["variant"]) == {"module_m = 0.005"} and len(table) == 3
    assert "module_m = 0.004" in (out / "run.json").read_text()


@pytest.mark.slow
def test_dask_cluster_runs_the_same_study(write_scenario, tmp_path):
    distributed = pytest.importorskip("distributed")
    scenario = write_scenario(STUDY.replace("transient_periods = 2000", "transient_periods = 50"))
    local = run_scenario(scenario, tmp_path / "local", progress=False)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as c:
        remote = run_scenario(scenario, tmp_path / "dask", scheduler=c.scheduler_address, progress=False)
    assert not local.failures and not remote.failures
    pd.testing.assert_frame_equal(pd.read_csv(remote.tables["sweep"]), pd.read_csv(local.tables["sweep"]),
                                  check_exact=True)


# One point whose first window needs more internal RK4 steps than the FMU's default max_internal_steps
# (10^6): at omega_h = 0.1 a mesh period takes 321 steps, so 4000 periods take 1.28 million.
LONG_WINDOW_SWEEP = SWEEP_SCENARIO.format(start=0.1, stop=0.1, step=0.1, transient=100, directions='["up"]').replace(
    "[sweep]\n", "[sweep]\nfirst_transient_periods = 4000\n")
# The FMU and the library at the same point, where the scenario files claim 2 % (the FMU's mesh phases come
# from the rotation angles and its speed from torques, the library's from the nominal speed).
SCENARIO_AGREEMENT = 0.02


def test_a_window_longer_than_the_step_budget_is_split_into_doSteps(write_scenario, tmp_path):
    report = run_scenario(write_scenario(LONG_WINDOW_SWEEP), tmp_path / "out", progress=False, figures=False)
    assert not report.failures  # one doStep of 1.3 million internal steps would have been refused
    table = pd.read_csv(report.tables["sweep"])
    settings = SweepSettings(omega_h_start=0.1, omega_h_stop=0.1, omega_h_step=0.1, first_transient_periods=4000)
    library = sweep(Parameters(), "up", settings=settings).to_dataframe()
    relative = ((table[COMPARED] - library[COMPARED]) / library[COMPARED]).abs().to_numpy()
    assert len(table) == 1 and relative.max() < SCENARIO_AGREEMENT, relative
    assert abs(table["omega_rigid_error"].iloc[0]) < 1e-9
