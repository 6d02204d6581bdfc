"""The command line, run as a user runs it: a subprocess of the installed entry point."""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest

from twospeed.analysis.continuation import BIFURCATION_KINDS
from twospeed.cli import build_parser, main

REPO_ROOT = Path(__file__).resolve().parents[1]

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


@pytest.mark.slow
def test_sweep_writes_tables_sidecars_and_figures(tmp_path):
    r = run("sweep", *SHORT, "--module", "4", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    up, down = pd.read_csv(tmp_path / "sweep_up.csv"), pd.read_csv(tmp_path / "sweep_down.csv")
    assert list(up["omega_h"]) == [0.9, 0.95, 1.0] and list(down["omega_h"]) == [1.0, 0.95, 0.9]
    assert (tmp_path / "sweep_up.json").exists() and (tmp_path / "sweep_down.json").exists()
    for name in ("sweep_kv1.png", "sweep_rms_windup_mrad.png", "campbell.png"):
        assert (tmp_path / name).stat().st_size > 10_000


@pytest.mark.slow
def test_study_of_any_parameter(tmp_path):
    r = run("study", "backlash_half_1_m=2e-5,5e-5", *SHORT, "--direction", "up", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    df = pd.read_csv(tmp_path / "backlash_half_1_m_study.csv")
    assert set(df["variant"]) == {"backlash_half_1_m = 2e-5", "backlash_half_1_m = 5e-5"}
    assert (tmp_path / "backlash_half_1_m_study_kv1.png").exists()


@pytest.mark.slow
def test_continue_writes_branches_bifurcations_and_figures(tmp_path):
    r = run("continue", "--omega-h", "0.84", "0.87", "0.01", "--no-seeds", "--segments", "4", "--out", str(tmp_path))
    assert r.returncode == 0, r.stderr
    assert "period_doubling" in r.stdout
    lines = r.stdout.strip().splitlines()
    # a summary (5 lines), the danger band's line and the figures' folder, however many bifurcations there are
    assert len(lines) <= 7 and not any(line.split()[0] in BIFURCATION_KINDS for line in lines), r.stdout
    orbits = pd.read_csv(tmp_path / "continuation.csv")
    assert orbits.omega_h.min() == pytest.approx(0.84) and orbits.omega_h.max() == pytest.approx(0.87)
    assert not orbits[orbits.omega_h < 0.85].stable.eq(False).any()  # stable below the doubling at 0.851
    bif = pd.read_csv(tmp_path / "continuation_bifurcations.csv")
    assert "changes_stability" in bif.columns
    listed = re.search(r"(\d+) bifurcations: ", r.stdout)
    assert listed and int(listed.group(1)) == len(bif)  # the full list is in the CSV
    assert {"detail", "events"} <= set(bif.columns)
    meta = json.loads((tmp_path / "continuation.json").read_text())  # the sidecar counts what the CSV lists
    assert {k: v["located"] for k, v in meta["bifurcation_counts"].items()} == bif.kind.value_counts().to_dict()
    assert len(meta["stability_changes"]) == int(bif.changes_stability.sum())
    assert list(tmp_path.glob("*.png"))


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (("sweep", "--module", "0"), "--module = 0 is out of range; allowed: 0.2 to 50 (mm)"),
        (("sweep", "--module", "1e6"), "--module = 1e+06 is out of range; allowed: 0.2 to 50 (mm)"),
        (("sweep", "--set", "clutch_stifness=1"), "unknown parameter 'clutch_stifness'"),
        (("sweep", "--set", "backlash_half_1_m=-1"), "backlash_half_1_m = -1.0 is out of range"),
        (("sweep", "--set", "teeth_1=abc"), "teeth_1 = 'abc' is not an integer"),
        (("sweep", "--set", "teeth_1=2.5"), "teeth_1 = '2.5' is not an integer"),
        (("sweep", "--set", "ste_amplitude_1_m=x"), "ste_amplitude_1_m = 'x' is not a number"),
        (("study", "module_m="), "give at least one value"),
        (("sweep", "--omega-h", "1", "0.5", "0.1"), "omega_h_stop = 0.5 is out of range"),
        (("params", "--params", "/nonexistent.toml"), "--params = '/nonexistent.toml': no such file"),
        (("continue", "--segments", "3"), "segments_per_period = 3 is out of range"),
        (("run", "/nonexistent.toml"), "cannot read"),
    ],
)
def test_bad_input_exits_2_with_one_line(args, message, capsys):
    assert main(list(args)) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and message in lines[0] and lines[0].startswith("twospeed: error:")


def _subcommands() -> dict[str, argparse.ArgumentParser]:
    action = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    return dict(action.choices)


def test_top_level_help_lists_every_command_in_plain_text(capsys):
    with pytest.raises(SystemExit) as stop:
        main(["--help"])
    text = capsys.readouterr().out
    assert stop.value.code == 0
    assert "``" not in text
    for command in _subcommands():
        assert f"\n    {command} " in text, command  # listed with its one-line help


@pytest.mark.parametrize("command", sorted(_subcommands()))
def test_every_option_of_every_command_is_described(command, capsys):
    parser = _subcommands()[command]
    undescribed = [a.dest for a in parser._actions if not a.help]
    assert not undescribed, f"{command}: options without help: {undescribed}"
    with pytest.raises(SystemExit):
        main([command, "--help"])
    assert capsys.readouterr().out.startswith(f"usage: twospeed {command}")


def test_import_is_not_shadowed_by_a_folder_named_like_the_package(tmp_path):
    """Python started in the folder that holds a clone named twospeed/ (with its results/) still imports the
    installed package, not the clone folder as a namespace package."""
    (tmp_path / "twospeed" / "results").mkdir(parents=True)
    code = "import twospeed.analysis.results as r; print(r.StudyResult.__name__, r.__file__)"
    proc = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("StudyResult ") and str(tmp_path) not in proc.stdout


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


def test_system_scenario_with_an_out_of_range_fmu_parameter_is_one_line_and_writes_nothing(tmp_path, fmu_dist,
                                                                                          capsys):
    """The transmission FMU rejects module_m = -1 at initialization: exit 2, one line naming the FMU, the
    parameter and its range, and no output folder (no system.ssp, no CSV)."""
    text = (REPO_ROOT / "scenarios" / "system_runup.toml").read_text().replace("../dist", str(fmu_dist))
    marker = 'clutch_law = "sprag" }'
    assert marker in text
    scenario = tmp_path / "bad.toml"
    scenario.write_text(text.replace(marker, 'clutch_law = "sprag", module_m = -1.0 }'))
    out = tmp_path / "out"
    assert main(["run", str(scenario), "--out", str(out), "--quiet"]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("twospeed: error:")
    assert "transmission" in lines[0] and "module_m = -1.0 is out of range; allowed: >=" in lines[0]
    assert not out.exists()
