"""The command line, run as a user runs it: a subprocess of the installed entry point."""

from __future__ import annotations

import os
import subprocess
import sys

import pandas as pd
import pytest

SHORT = ["--omega-h", "0.9", "1.0", "0.05", "--quiet"]


def run(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "twospeed", *args], capture_output=True, text=True, timeout=300,
                          env={**os.environ, "MPLBACKEND": "Agg", **(env or {})})


def test_params_prints_the_derived_table_and_saves_toml(tmp_path):
    out = tmp_path / "p.toml"
    r = run("params", "--module", "3", "--save", str(out))
    assert r.returncode == 0, r.stderr
    assert "contact ratio eps 12, 34" in r.stdout and "omega_n" in r.stdout and "module_m" in r.stdout
    assert "module_m = 0.003" in out.read_text()
    r = run("params", "--params", str(out))
    assert r.returncode == 0 and "0.003" in r.stdout


def test_eigen_lists_five_elastic_modes():
    r = run("eigen")
    assert r.returncode == 0, r.stderr
    rows = [line for line in r.stdout.splitlines() if line.strip()[:1].isdigit()]
    assert len(rows) == 5 and "mesh12" in rows[-1]


def test_sweep_writes_tables_sidecars_and_figures(tmp_path):
    r = run("sweep", *SHORT, "--module", "4", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    up, down = pd.read_csv(tmp_path / "sweep_up.csv"), pd.read_csv(tmp_path / "sweep_down.csv")
    assert list(up["omega_h"]) == [0.9, 0.95, 1.0] and list(down["omega_h"]) == [1.0, 0.95, 0.9]
    assert (tmp_path / "sweep_up.json").exists() and (tmp_path / "sweep_down.json").exists()
    for name in ("sweep_kv1.png", "sweep_rms_windup_mrad.png", "campbell.png"):
        assert (tmp_path / name).stat().st_size > 10_000


def test_study_of_any_parameter(tmp_path):
    r = run("study", "backlash_half_1_m=2e-5,5e-5", *SHORT, "--direction", "up", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    df = pd.read_csv(tmp_path / "backlash_half_1_m_study.csv")
    assert set(df["variant"]) == {"backlash_half_1_m = 2e-5", "backlash_half_1_m = 5e-5"}
    assert (tmp_path / "backlash_half_1_m_study_kv1.png").exists()


def test_continue_writes_branches_bifurcations_and_figures(tmp_path):
    r = run("continue", "--omega-h", "0.84", "0.87", "0.01", "--no-seeds", "--segments", "4", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    assert "period_doubling" in r.stdout
    orbits = pd.read_csv(tmp_path / "continuation.csv")
    assert orbits.omega_h.min() == pytest.approx(0.84) and orbits.omega_h.max() == pytest.approx(0.87)
    assert not orbits[orbits.omega_h < 0.85].stable.eq(False).any()  # stable below the doubling at 0.851
    bif = pd.read_csv(tmp_path / "continuation_bifurcations.csv")
    assert "changes_stability" in bif.columns
    assert list(tmp_path.glob("*.png"))


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("sweep", "--module", "0"), "--module = 0.0 is out of range"),
        (("sweep", "--set", "clutch_stifness=1"), "unknown parameter 'clutch_stifness'"),
        (("sweep", "--set", "backlash_half_1_m=-1"), "backlash_half_1_m = -1.0 is out of range"),
        (("sweep", "--set", "teeth_1=abc"), "teeth_1 = 'abc' is not a number"),
        (("study", "module_m="), "give at least one value"),
        (("sweep", "--omega-h", "1", "0.5", "0.1"), "omega_h_stop = 0.5 is out of range"),
        (("params", "--params", "/nonexistent.toml"), "No such file"),
        (("continue", "--segments", "3"), "segments_per_period = 3 is out of range"),
    ],
)
def test_bad_input_exits_nonzero_with_one_line(args, message):
    r = run(*args)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and lines[0].startswith("twospeed: error:")


@pytest.mark.parametrize("command", ["params", "eigen", "sweep", "study", "run", "continue"])
def test_help_for_every_command(command):
    r = run(command, "--help")
    assert r.returncode == 0 and "usage: twospeed" in r.stdout


def test_same_code_runs_without_jit():
    code = (
        "import numpy as np; from twospeed import Parameters, SweepSettings, sweep;"
        "s = SweepSettings(omega_h_start=1.0, omega_h_stop=1.0, first_transient_periods=2, record_periods=2);"
        "print(repr(sweep(Parameters(), 'up', settings=s).rows[0]['rms_dte1_um']))"
    )
    jit = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    nojit = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                           env={**os.environ, "NUMBA_DISABLE_JIT": "1"})
    assert float(nojit.stdout) == pytest.approx(float(jit.stdout), rel=1e-12)
