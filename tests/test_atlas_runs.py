"""Attractor atlases run over omega_h and a parameter plane: checkpoint and resume (a point finished when both
its parts are), one table on one worker, two or Dask, the CLI (same seed same CSV, bad input), the continuation
seeded from the atlas."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from test_attractors import SMALL_ODTE1_MAX_UM  # the small response's largest ODTE1 (um)

from twospeed.analysis.atlas import CHECKPOINT_FILE, UNSTABLE_PERTURBATION, atlas_starts, attractor_atlas
from twospeed.analysis.attractors import (
    AtlasResult,
    AttractorSettings,
    TransmissionAtlas,
    point_of,
    read_danger_band,
)

ENV = {**os.environ, "MPLBACKEND": "Agg", "OPENBLAS_NUM_THREADS": "1"}


# ---- runs over omega_h: checkpoint and resume, the CLI ---------------------------------------------

QUICK = AttractorSettings(states=4, max_periods=128)


def test_an_interrupted_atlas_resumes_from_its_checkpoint(standard, tmp_path):
    first = attractor_atlas(standard, [1.5, 1.52], settings=QUICK, checkpoint=tmp_path, continuation=False)
    lines = (tmp_path / CHECKPOINT_FILE).read_text().splitlines()
    assert len(lines) == 4  # header, the starts, two points
    (tmp_path / CHECKPOINT_FILE).write_text("\n".join(lines[:3]) + "\n" + lines[3][:40])  # killed mid-write
    again = attractor_atlas(standard, [1.5, 1.52], settings=QUICK, checkpoint=tmp_path, continuation=False)
    assert again.metadata["points_resumed"] == 1 and again.metadata["starts_wall_time_s"] > 0
    pd.testing.assert_frame_equal(first.table, again.table)
    done = attractor_atlas(standard, [1.5, 1.52], settings=QUICK, checkpoint=tmp_path, continuation=False)
    assert done.metadata["points_resumed"] == 2 and done.metadata["starts_wall_time_s"] == 0.0  # no sweeps again
    pd.testing.assert_frame_equal(first.table, done.table)
    with pytest.raises(ValueError, match="other settings"):
        attractor_atlas(standard, [1.5, 1.52], settings=AttractorSettings(states=5, max_periods=128),
                        checkpoint=tmp_path, continuation=False)


def test_a_point_whose_extra_part_was_interrupted_is_not_finished_and_resumes(standard, tmp_path, monkeypatch):
    """Interrupted in the second point's extra part (its box part done): the checkpoint holds the first point
    only, and the resumed run gives the table of an uninterrupted one."""
    import twospeed.analysis.atlas as atlas

    whole = attractor_atlas(standard, [1.5, 1.52], settings=QUICK, continuation=False)
    calls = []

    def interrupted(*args, **kwargs):
        calls.append(args[1])
        if len(calls) == 2:
            raise KeyboardInterrupt
        return point_of(*args, **kwargs)

    monkeypatch.setattr(atlas, "point_of", interrupted)
    with pytest.raises(KeyboardInterrupt):
        attractor_atlas(standard, [1.5, 1.52], settings=QUICK, checkpoint=tmp_path, continuation=False)
    keys = [json.loads(line)["key"] for line in (tmp_path / CHECKPOINT_FILE).read_text().splitlines()[1:]]
    assert keys == ["starts", repr(calls[0])]
    monkeypatch.undo()
    again = attractor_atlas(standard, [1.5, 1.52], settings=QUICK, checkpoint=tmp_path, continuation=False)
    assert again.metadata["points_resumed"] == 1
    pd.testing.assert_frame_equal(whole.table, again.table)
    parts = again.metadata["point_part_wall_time_s"]
    assert set(parts) == {"1.5", "1.52"} and all(t["box"] > 0 and t["extra"] > 0 for t in parts.values())


@pytest.mark.slow
def test_the_same_seed_gives_the_same_table_on_one_worker_two_and_dask(standard):
    """The points' two parts finish in any order on two workers or a Dask cluster: the table is the one worker's."""
    from distributed import LocalCluster

    grid = [1.48, 1.5, 1.52]
    one = attractor_atlas(standard, grid, settings=QUICK, continuation=False)
    two = attractor_atlas(standard, grid, settings=QUICK, continuation=False, workers=2)
    pd.testing.assert_frame_equal(one.table, two.table)
    assert two.metadata["parallel_share"] > 0 and set(two.metadata["point_part_wall_time_s"]) == {
        repr(w) for w in grid}
    with LocalCluster(n_workers=1, processes=False, dashboard_address=None) as cluster:
        dask = attractor_atlas(standard, grid, settings=QUICK, continuation=False, scheduler=cluster.scheduler_address)
    pd.testing.assert_frame_equal(one.table, dask.table)


@pytest.mark.slow
def test_starts_beside_the_continued_unstable_orbits_and_from_the_sweeps(standard):
    """Under the period-2 branch at 0.95-0.96 the period-1 orbit is unstable: starts are put on both sides of
    it along its most unstable direction; the up and down sweeps give one start each per point."""
    from twospeed.analysis.protocol import SweepSettings

    starts, bifurcations = atlas_starts(standard, [0.95, 0.96], 0.01, SweepSettings())
    assert bifurcations is not None
    sigma = TransmissionAtlas(standard).base.scale()
    for w in (0.95, 0.96):
        origins = [o for o, _ in starts[w]]
        assert origins.count("sweep_up") == 1 and origins.count("sweep_down") == 1
        plus = {o.removesuffix("unstable+"): y for o, y in starts[w] if o.endswith("unstable+")}
        minus = {o.removesuffix("unstable-"): y for o, y in starts[w] if o.endswith("unstable-")}
        assert plus and plus.keys() == minus.keys()
        for key in plus:  # symmetric about the orbit, UNSTABLE_PERTURBATION apart in the scaled max-norm
            half = (plus[key] - minus[key]) / 2 / sigma
            assert np.max(np.abs(half)) == pytest.approx(UNSTABLE_PERTURBATION)


def _cli(*args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "twospeed", "attractors", *args], capture_output=True, text=True,
                          timeout=timeout, env=ENV)


@pytest.mark.slow
def test_cli_same_seed_same_csv_and_the_files(tmp_path):
    common = ["--omega-h", "1.48", "1.5", "0.02", "--states", "6", "--seed", "11", "--no-continuation", "--quiet"]
    a = _cli(*common, "--out", str(tmp_path / "a"))
    assert a.returncode == 0, a.stderr
    b = _cli(*common, "--out", str(tmp_path / "b"), "--no-plots")
    assert b.returncode == 0, b.stderr
    assert (tmp_path / "a" / "attractors.csv").read_bytes() == (tmp_path / "b" / "attractors.csv").read_bytes()
    table = pd.read_csv(tmp_path / "a" / "attractors.csv")
    assert list(table.columns[:8]) == ["omega_h", "attractor", "family", "kind", "period_multiple", "basin_fraction",
                                       "basin_fraction_low", "basin_fraction_high"]
    assert {"odte1_um", "kv1", "kv2", "osc_windup_mrad", "contact_loss1"} <= set(table.columns)
    assert set(table.kind) <= {"periodic", "quasi_periodic", "chaotic", "unresolved"}
    for name in ("attractors.json", "families.csv", "design_chart.csv", "danger_band.csv", "attractors_kv1.png",
                 "design_chart.png"):
        assert (tmp_path / "a" / name).exists(), name
    bands = read_danger_band(tmp_path / "a" / "danger_band.json")
    assert bands and bands[0].worst_kv1 > 1.15 * bands[0].main_kv1_there  # the large response above resonance
    result = AtlasResult(table=table.drop(columns="family"))
    assert len(result.families) == table.family.nunique()


@pytest.mark.parametrize("args, message", [
    (["--omega-h", "2.0", "1.0", "0.01"], "--omega-h 2 1 0.01: omega_h range 2-1 is empty"),
    (["--states", "0"], "--states = 0 is out of range"),
    (["--set", "stiffnes_factor=1"], "unknown parameter 'stiffnes_factor'"),
])
def test_cli_bad_input_is_one_line_naming_it_exit_2(args, message, tmp_path):
    r = _cli(*args, "--out", str(tmp_path), timeout=120)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], r.stderr
    assert not (Path(tmp_path) / "attractors.csv").exists()


# ---- the continuation seeded from the atlas --------------------------------------------------------

LARGE_BRANCH = {1.30: (24.0, 4.66), 1.70: (13.5, 3.97)}
"""The large branch at omega_h 1.30 and 1.70 (ODTE1 um, Kv1), as a second route found it (`twospeed sweep
--fresh` lands on it at 2.0 and a continuation from there follows it down); 2 % tolerance."""


@pytest.mark.slow
def test_continue_prints_the_danger_band_of_an_atlas_of_the_same_parameters(tmp_path):
    atlas = tmp_path / "atlas"
    made = _cli("--omega-h", "1.48", "1.5", "0.02", "--states", "6", "--no-continuation", "--quiet", "--no-plots",
                "--out", str(atlas))
    assert made.returncode == 0, made.stderr
    bands = read_danger_band(atlas / "danger_band.json")
    assert bands  # the large response beside the main branch at 1.48-1.5

    def cont(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run([sys.executable, "-m", "twospeed", "continue", "--omega-h", "1.48", "1.5", "0.02",
                               "--no-seeds", "--no-attractors", "--no-plots", "--quiet", "--out",
                               str(tmp_path / "c"), *args], capture_output=True, text=True, timeout=600, env=ENV,
                              cwd=tmp_path)

    shown = cont("--atlas", str(atlas))
    assert shown.returncode == 0, shown.stderr
    line = next(x for x in shown.stdout.splitlines() if "danger band" in x)
    assert f"worst Kv1 {bands[0].worst_kv1:.3f}" in line and f"main branch {bands[0].main_kv1_there:.3f}" in line
    other = cont("--atlas", str(atlas), "--module", "4")  # another parameter set: refused before the continuation
    assert other.returncode == 2 and len(other.stderr.strip().splitlines()) == 1
    assert "--atlas" in other.stderr and "another parameter set" in other.stderr
    none = cont()  # no atlas in the default folder (cwd tmp_path): one hint line
    assert none.returncode == 0 and "no danger band: run 'twospeed attractors'" in none.stdout


@pytest.mark.slow
def test_continue_finds_the_large_branch_from_the_atlas_seeds(tmp_path):
    out = tmp_path / "cont"
    r = subprocess.run([sys.executable, "-m", "twospeed", "continue", "--omega-h", "1.25", "1.75", "0.01",
                        "--no-seeds", "--no-plots", "--quiet", "--out", str(out)], capture_output=True, text=True,
                       timeout=900, env=ENV)
    assert r.returncode == 0, r.stderr
    df = pd.read_csv(out / "continuation.csv")
    stable = df[df.stable]
    for omega_h, (odte1, kv1) in LARGE_BRANCH.items():
        near = stable[(stable.omega_h - omega_h).abs() < 0.01]
        large = near[near.odte1_um > 2 * SMALL_ODTE1_MAX_UM]
        assert len(large), f"no stable large orbit near omega_h = {omega_h}"
        best = large.iloc[(large.omega_h - omega_h).abs().argsort()].iloc[0]
        assert best.odte1_um == pytest.approx(odte1, rel=0.02) and best.kv1 == pytest.approx(kv1, rel=0.02)
        assert (near.odte1_um < SMALL_ODTE1_MAX_UM).any()  # it coexists with the small one


@pytest.mark.slow
def test_an_interrupted_parameter_plane_resumes(standard, tmp_path):
    from twospeed.analysis.atlas import attractor_plane

    values = [standard.torque_drive_Nm, 1.2 * standard.torque_drive_Nm]
    first = attractor_plane(standard, "torque_drive_Nm", values, [1.5, 1.52], settings=QUICK, checkpoint=tmp_path)
    assert set(first.chart.torque_drive_Nm) == set(values) and len(first.chart) == 4
    lines = (tmp_path / CHECKPOINT_FILE).read_text().splitlines()
    assert len(lines) == 5  # the header and four points
    (tmp_path / CHECKPOINT_FILE).write_text("\n".join(lines[:3]) + "\n")  # two points were lost
    again = attractor_plane(standard, "torque_drive_Nm", values, [1.5, 1.52], settings=QUICK, checkpoint=tmp_path)
    assert again.metadata["points_resumed"] == 2
    pd.testing.assert_frame_equal(first.table, again.table)
    paths = again.write(tmp_path)
    assert pd.read_csv(paths["design_chart"]).columns[0] == "torque_drive_Nm"
    with pytest.raises(ValueError, match="teeth_1"):
        attractor_plane(standard, "teeth_1", [60], [1.5], settings=QUICK)
    with pytest.raises(ValueError, match="backlash_half_1_m = -1.0 is out of range"):
        attractor_plane(standard, "backlash_half_1_m", [-1.0], [1.5], settings=QUICK)


@pytest.mark.slow
def test_the_attractor_plane_scenario_kind_runs_and_resumes(tmp_path):
    from twospeed.cosim.runner import run_scenario
    from twospeed.cosim.scenario import ScenarioError, load_scenario

    case = tmp_path / "plane.toml"
    case.write_text('kind = "attractor_plane"\ntitle = "t"\ndescription = "d"\n[attractor_plane]\n'
                    'parameter = "torque_drive_Nm"\nvalues = [1500.0, 1800.0]\nomega_h_start = 1.5\n'
                    'omega_h_stop = 1.52\nstates = 3\nworkers = 1\n')
    report = run_scenario(case, tmp_path / "out", progress=False)
    assert not report.failures and {"attractors", "design_chart", "danger_band"} <= set(report.tables)
    chart = pd.read_csv(report.tables["design_chart"])
    assert sorted(set(chart.torque_drive_Nm)) == [1500.0, 1800.0] and len(chart) == 4
    assert (tmp_path / "out" / "plane_kv1.png").exists() and (tmp_path / "out" / "run.json").exists()
    again = run_scenario(case, tmp_path / "out", progress=False, figures=False)  # resumes: every point kept
    assert pd.read_csv(again.tables["design_chart"]).equals(chart)
    case.write_text(case.read_text().replace('values = [1500.0, 1800.0]', 'values = []'))
    with pytest.raises(ScenarioError, match=r"\[attractor_plane\]\.values"):
        load_scenario(case)
