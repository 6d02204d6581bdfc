"""Coexisting attractors: the search finds the large period-1 response above resonance that no sweep
from 0.1 visits, and `twospeed continue` follows it by default (an isola between folds near 1.10 and 2.04)."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from twospeed.analysis.attractors import AttractorSettings, attractor_survey, default_seed_grid, search_attractors
from twospeed.analysis.continuation import ContinuationSettings, TransmissionProblem, continue_branch
from twospeed.analysis.continuation.branches import CLOSED_LOOP

# The large branch at omega_h 1.30 and 1.70 (ODTE1 um, Kv1), as a second route found it: `twospeed sweep
# --fresh` lands on it at 2.0 and `continue_branch` from there follows it down. "About" in that report is
# two to three digits, so 2 % is the tolerance.
LARGE_BRANCH = {1.30: (24.0, 4.66), 1.70: (13.5, 3.97)}
SMALL_ODTE1_MAX_UM = 6.0
"""The branch the sweeps follow has ODTE1 below this at 1.3-1.7 (4.4 and 2.2 um)."""


def test_search_at_1_3_finds_the_small_and_the_large_orbit(standard):
    found = search_attractors(standard, 1.3, problem=TransmissionProblem(standard))
    odte1 = sorted(a.metrics["odte1_um"] for a in found.attractors)
    assert odte1[0] < SMALL_ODTE1_MAX_UM
    assert odte1[-1] == pytest.approx(LARGE_BRANCH[1.30][0], rel=0.02)
    rest = [a for a in found.attractors if a.from_rest]
    assert len(rest) == 1 and rest[0].metrics["odte1_um"] < SMALL_ODTE1_MAX_UM  # rest lands on the small one
    assert all(a.point.stable for a in found.attractors)
    assert sum(a.basin_count for a in found.attractors) + found.unresolved + found.known <= found.samples + 1
    # deduplicated: no two orbits share a Poincare point
    sigma = TransmissionProblem(standard).scale()
    ys = [a.point.y / sigma for a in found.attractors if a.multiple == 1]
    for i in range(len(ys)):
        for j in range(i):
            assert np.linalg.norm(ys[i] - ys[j]) > 1e-3 * np.linalg.norm(ys[i])


def test_survey_table_and_deterministic_samples(standard):
    settings = AttractorSettings(samples=2)
    a = attractor_survey(standard, [2.1], settings=settings).to_dataframe()
    b = attractor_survey(standard, [2.1], settings=settings).to_dataframe()
    pd.testing.assert_frame_equal(a, b)
    assert {"omega_h", "period_multiple", "basin_fraction", "from_rest", "odte1_um", "kv1"} <= set(a.columns)
    assert ((a.basin_fraction >= 0) & (a.basin_fraction <= 1)).all()


def test_default_seed_grid_is_every_tenth_inside_the_range():
    assert default_seed_grid(0.1, 2.5) == pytest.approx(np.arange(2, 25) / 10)
    assert default_seed_grid(1.25, 1.75) == pytest.approx([1.3, 1.4, 1.5, 1.6, 1.7])


def test_bad_settings_name_the_field():
    with pytest.raises(ValueError, match="samples"):
        AttractorSettings(samples=-1)
    with pytest.raises(ValueError, match="amplitude"):
        AttractorSettings(amplitude=float("nan"))


@pytest.mark.slow
def test_continue_finds_the_large_branch_by_default(tmp_path):
    out = tmp_path / "cont"
    env = {**os.environ, "MPLBACKEND": "Agg"}
    r = subprocess.run([sys.executable, "-m", "twospeed", "continue", "--omega-h", "1.25", "1.75", "0.01",
                        "--no-seeds", "--no-plots", "--out", str(out)], capture_output=True, text=True,
                       timeout=900, env=env)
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
    # without the attractor search only the branch from the start is found
    r = subprocess.run([sys.executable, "-m", "twospeed", "continue", "--omega-h", "1.25", "1.75", "0.01",
                        "--no-seeds", "--no-attractors", "--no-plots", "--out", str(out)], capture_output=True,
                       text=True, timeout=900, env=env)
    assert r.returncode == 0, r.stderr
    assert pd.read_csv(out / "continuation.csv").odte1_um.max() < SMALL_ODTE1_MAX_UM


@pytest.mark.slow
def test_the_large_branch_is_an_isola(standard):
    problem = TransmissionProblem(standard)
    large = max(search_attractors(standard, 1.7, problem=problem).attractors, key=lambda a: a.metrics["odte1_um"])
    once_round = ContinuationSettings(follow_period_doubling=False)  # the isola itself, not its offshoots
    res = continue_branch(problem, large.point, 1.0, 2.3, settings=once_round)  # range around the orbit at 1.7
    branch = res.branches[0]
    assert branch.stop_reason.startswith(CLOSED_LOOP)
    assert branch.lam.min() == pytest.approx(1.103, abs=0.005) and branch.lam.max() == pytest.approx(2.044, abs=0.005)
