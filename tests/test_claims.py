"""The claims table's numbers and verdicts are computed from study tables: they follow the data."""

from __future__ import annotations

import numpy as np
import pytest

from twospeed import SweepSettings, study
from twospeed.analysis.claims import DECIDES, PAPER_CLAIMS, VERDICTS, Claim, evaluate, jumps, spearman
from twospeed.analysis.settled import settled_columns
from twospeed.analysis.sweep import module_variants

RANGE = SweepSettings(omega_h_start=2.0, omega_h_stop=2.1, omega_h_step=0.05)
MODULES_MM = (3.0, 5.0)


@pytest.fixture(scope="module")
def small_study(standard):
    variants = module_variants(standard, MODULES_MM)
    res = study(variants, directions=("up",), settings=RANGE, workers=1)
    return res.to_dataframe(), {label: p.module_m * 1e3 for label, p in variants.items()}


def test_numbers_come_from_the_table_and_follow_it(small_study):
    frame, parameter = small_study
    claim = Claim("kv_grows", "5", "Kv of pair 1 grows with the module", "module", "kv1", (2.0, 2.1),
                  "with_parameter", +1)
    res = evaluate(claim, frame, parameter)
    wide = frame.pivot_table(index="omega_h", columns="variant", values="kv1")
    expected = float(np.median(wide["m = 5 mm"] / wide["m = 3 mm"] - 1.0))
    assert res.values["median_change"] == pytest.approx(expected, rel=1e-12)
    assert res.points == len(wide)
    # reversing the data reverses the verdict: nothing in the row is typed in
    flipped = frame.copy()
    big = flipped["variant"] == "m = 5 mm"
    flipped.loc[big, "kv1"] = flipped.loc[~big, "kv1"].to_numpy() * (1.5 if expected < 0 else 0.5)
    other = evaluate(claim, flipped, parameter)
    assert {res.verdict, other.verdict} == {"reproduced", "not reproduced"}


def test_insensitive_claim_measures_the_spread(small_study):
    frame, parameter = small_study
    claim = Claim("same", "7", "same", "module", "rms_windup_mrad", (2.0, 2.1), "insensitive")
    res = evaluate(claim, frame, parameter)
    wide = frame.pivot_table(index="omega_h", columns="variant", values="rms_windup_mrad").to_numpy()
    spread = np.ptp(wide, axis=1) / wide.mean(axis=1)
    assert res.values["max_spread"] == pytest.approx(spread.max(), rel=1e-12)
    assert res.verdict == ("reproduced" if (spread < 0.05).mean() >= 0.6 else res.verdict)


def test_every_paper_claim_is_well_formed():
    keys = [c.key for c in PAPER_CLAIMS]
    assert len(keys) == len(set(keys))
    columns = {"rms_dte1_um", "odte1_um", "kv1", "rms_dte2_um", "odte2_um", "kv2", "kind"} | set(settled_columns())
    for c in PAPER_CLAIMS:
        assert 0.1 <= c.omega_h[0] < c.omega_h[1] <= 2.5, c.key
        assert c.figure.startswith("concl.") or 3 <= int(c.figure) <= 16, c.key
        assert c.metric in columns, c.key
        assert c.decides in DECIDES, c.key
    assert {c.figure for c in PAPER_CLAIMS} >= {str(f) for f in range(3, 17)}
    assert set(VERDICTS) == {"reproduced", "differs", "not reproduced"}


def test_jump_detector_and_rank_correlation():
    w = np.arange(6) / 10
    assert jumps(w, np.array([1.0, 1.01, 1.02, 2.0, 2.01, 2.02])) == [(0.2, 0.3, pytest.approx(0.9607843))]
    assert jumps(w, np.linspace(1, 2, 6)) == []
    assert spearman([1, 2, 3], [3, 5, 9]) == pytest.approx(1.0)
    assert spearman([1, 2, 3], [9, 5, 3]) == pytest.approx(-1.0)
