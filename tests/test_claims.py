"""The claims table's numbers and verdicts are computed from study tables: they follow the data, count only
differences above the noise floor, offer every fair reading, and the rows corrected in issue 22 stay corrected."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from twospeed import SweepSettings, study
from twospeed.analysis.claim_relations import (
    INSENSITIVE_SPREAD,
    KINDS,
    RESOLUTION,
    SCALE_FREE_KINDS,
    VERDICTS,
    Claim,
    evaluate,
    judge,
    readings_of,
    spearman,
    with_windup_length,
)
from twospeed.analysis.claims import DECIDES, PAPER_CLAIMS, claim, claims_table
from twospeed.analysis.settled import settled_columns
from twospeed.analysis.sweep import CLUTCH_STIFFNESS_FACTORS, clutch_stiffness_variants, module_variants

DATA = Path(__file__).resolve().parents[1] / "docs" / "data"
HIGH_BAND = SweepSettings(omega_h_start=2.0, omega_h_stop=2.1, omega_h_step=0.05)
"""One stable branch: up and down sweeps land on the same orbit."""
JUMP_BAND = SweepSettings(omega_h_start=0.6, omega_h_stop=0.8, omega_h_step=0.01)
"""Mesh 12 leaves its upper branch here on the up sweep (m = 4 mm at 0.74, 5 mm at 0.71)."""


def _module_study(standard, modules_mm, settings):
    variants = module_variants(standard, modules_mm)
    frame = study(variants, directions=("up", "down"), settings=settings, workers=1).to_dataframe()
    radius = {label: p.derived.base_radius_m[1] for label, p in variants.items()}
    return with_windup_length(frame, radius), {label: p.module_m * 1e3 for label, p in variants.items()}


@pytest.fixture(scope="module")
def small_study(standard):
    return _module_study(standard, (3.0, 5.0), HIGH_BAND)


@pytest.fixture(scope="module")
def jump_study(standard):
    return _module_study(standard, (4.0, 5.0), JUMP_BAND)


def test_numbers_come_from_the_table_and_follow_it(small_study):
    frame, parameter = small_study
    c = Claim("kv_grows", "5", "Kv of pair 1 grows with the module", "module", "kv1", (2.0, 2.1), "with_parameter", +1)
    res = evaluate(c, frame, parameter)
    wide = frame[frame.direction == "up"].pivot_table(index="omega_h", columns="variant", values="kv1")
    expected = float(np.median(wide["m = 5 mm"] / wide["m = 3 mm"] - 1.0))
    assert res.values["median_change"] == pytest.approx(expected, rel=1e-12)
    assert res.points == len(wide)
    # reversing the data reverses the verdict: nothing in the row is typed in
    flipped = frame.copy()
    big = flipped["variant"] == "m = 5 mm"
    flipped.loc[big, "kv1"] = flipped.loc[~big, "kv1"].to_numpy() * (1.5 if expected < 0 else 0.5)
    other = evaluate(c, flipped, parameter)
    assert {res.verdict, other.verdict} == {"reproduced", "not reproduced"}


def test_not_affected_is_measured_against_the_mean_and_against_the_figure(small_study):
    frame, parameter = small_study
    c = Claim("same", "7", "same", "module", "rms_windup_mrad", (2.0, 2.1), "insensitive")
    by_mean, by_figure = (evaluate(r, frame, parameter) for r in readings_of(c)[:2])
    up = frame[frame.direction == "up"]
    wide = up.pivot_table(index="omega_h", columns="variant", values="rms_windup_mrad").to_numpy()
    figure = up["rms_windup_mrad"].max() - up["rms_windup_mrad"].min()
    assert by_mean.values["max_spread"] == pytest.approx((np.ptp(wide, axis=1) / wide.mean(axis=1)).max())
    assert by_figure.values["max_spread"] == pytest.approx(np.ptp(wide, axis=1).max() / figure)
    assert by_mean.verdict == ("reproduced" if (np.ptp(wide, axis=1) / wide.mean(axis=1) < INSENSITIVE_SPREAD).mean()
                               >= 0.6 else "not reproduced")


def test_an_ordering_below_the_noise_floor_is_no_ordering(small_study):
    frame, parameter = small_study
    larger = Claim("down_larger", "3", "down larger", "module", "rms_dte1_um", (2.0, 2.1), "down_vs_up", +1)
    same = dataclasses.replace(larger, kind="agrees")
    # one branch: the sweeps agree to far below the floor, so 'down larger' is not reproduced whatever the signs
    assert evaluate(larger, frame, parameter).share == 0.0
    assert evaluate(same, frame, parameter).share == 1.0
    for factor, agree in ((1 + 0.5 * RESOLUTION, True), (1 + 3 * RESOLUTION, False)):
        moved = frame.copy()
        down = moved.direction == "down"
        moved.loc[down, "rms_dte1_um"] *= factor
        assert (evaluate(same, moved, parameter).verdict == "reproduced") is agree
        assert (evaluate(larger, moved, parameter).verdict == "reproduced") is not agree


def test_a_trend_is_judged_on_the_branch_and_across_the_jump(jump_study):
    frame, parameter = jump_study
    rise = Claim("rise", "3", "rises", "module", "rms_dte1_um", (0.6, 0.8), "trend", +1, on_branch=True)
    across = dataclasses.replace(rise, on_branch=False)
    on_branch = evaluate(rise, frame, parameter)
    assert on_branch.verdict == "reproduced" and "on the branches between the jumps" in on_branch.numbers
    # across the range the jump down outweighs the rise: the curve ends lower than it starts
    res = evaluate(across, frame, parameter)
    assert res.values["median_change"] < -RESOLUTION and res.share < on_branch.share and res.verdict != "reproduced"
    flat = frame.copy()
    flat["rms_dte1_um"] = 50.0 * (1.0 + 1e-4 * np.sin(np.arange(len(flat))))  # wiggles far below the floor
    res = evaluate(across, flat, parameter)
    assert res.points == 0 and res.verdict == "not reproduced"


def test_a_peak_at_the_model_jump_is_taken_next_to_each_variant_jump(jump_study):
    frame, parameter = jump_study
    at_jump = Claim("peak", "12", "peak", "module", "odte1_um", (0.6, 0.8), "peak_with_parameter", -1,
                    at_model_jump=True)
    res = evaluate(at_jump, frame, parameter)
    up = frame[frame.direction == "up"]
    for label in parameter:
        g = up[up.variant == label].sort_values("omega_h")
        step = int(np.argmax(np.abs(np.diff(g["odte1_um"].to_numpy()))))
        lo, hi = g.omega_h.iloc[step] - 0.03, g.omega_h.iloc[step + 1] + 0.03
        assert f"{label}: {g.omega_h.iloc[step]:.2f}->{g.omega_h.iloc[step + 1]:.2f}" in res.numbers
        peak = g[(g.omega_h >= lo - 1e-9) & (g.omega_h <= hi + 1e-9)]["odte1_um"].max()
        assert f"{peak:.3g}" in res.numbers


def test_windup_as_a_length_on_the_line_of_action(small_study, standard):
    frame, parameter = small_study
    radius = {label: p.derived.base_radius_m[1] for label, p in module_variants(standard, (3.0, 5.0)).items()}
    for label, r_b2 in radius.items():
        g = frame[frame.variant == label]
        assert np.allclose(g.rms_windup_um, g.rms_windup_mrad * 1e-3 * r_b2 * 1e6, rtol=1e-12)
    grows = Claim("windup_m", "9", "grows with m", "module", "rms_windup_mrad", (2.0, 2.1), "with_parameter", +1)
    angle, length = judge(grows, frame, parameter)
    # the same static windup angle for both modules, R_b2 proportional to the module
    assert angle.verdict == "not reproduced" and length.verdict == "reproduced"
    assert length.values["median_change"] == pytest.approx(5.0 / 3.0 - 1.0, rel=0.01)
    assert [r.metric for r in readings_of(dataclasses.replace(grows, kind="trend"))] == ["rms_windup_mrad"]
    with pytest.raises(ValueError, match="lacks the variants"):
        with_windup_length(frame, {"m = 3 mm": 0.1})
    with pytest.raises(ValueError, match="with_windup_length"):
        evaluate(length.claim, frame.drop(columns="rms_windup_um"), parameter)


def test_rank_correlation_is_scipys():
    x, y = [1.0, 2.0, 3.0, 4.0], [3.0, 5.0, 4.0, 9.0]
    assert spearman(x, y) == pytest.approx(stats.spearmanr(x, y).statistic)
    assert np.isnan(spearman(x, [2.0] * 4))


def test_every_paper_claim_is_well_formed():
    keys = [c.key for c in PAPER_CLAIMS]
    assert len(keys) == len(set(keys))
    columns = {"rms_dte1_um", "odte1_um", "kv1", "rms_dte2_um", "odte2_um", "kv2", "kind"} | set(settled_columns())
    for c in PAPER_CLAIMS:
        assert 0.1 <= c.omega_h[0] < c.omega_h[1] <= 2.5, c.key
        assert c.figure in ("abstract", "concl. 1", "concl. 2", "concl. 3") or 3 <= int(c.figure) <= 16, c.key
        assert c.metric in columns, c.key
        assert c.decides in DECIDES, c.key
        assert c.kind in KINDS, c.key
        assert len({r.reading_name() for r in readings_of(c)}) == len(readings_of(c)), c.key
    assert {c.figure for c in PAPER_CLAIMS} >= {str(f) for f in range(3, 17)} | {"abstract"}
    assert set(VERDICTS) == {"reproduced", "differs", "not reproduced"}
    assert set(SCALE_FREE_KINDS) <= set(KINDS)
    with pytest.raises(KeyError, match="allowed"):
        claim("nope")


# ---- guards: the rows of the seed paper's table that issue 22 corrected, on the study tables of the report
# (docs/data/*_study.csv, written by docs/make_report.py section studies). Each asserts the corrected verdict; the
# old reading gave the verdict in the comment.

@pytest.fixture(scope="module")
def paper_table(standard) -> pd.DataFrame:
    variants = module_variants(standard)
    radius = {label: p.derived.base_radius_m[1] for label, p in variants.items()}
    tables = {"module": with_windup_length(pd.read_csv(DATA / "module_study.csv"), radius),
              "clutch_stiffness": pd.read_csv(DATA / "clutch_stiffness_study.csv")}
    parameter = {"module": {label: p.module_m * 1e3 for label, p in variants.items()},
                 "clutch_stiffness": dict(zip(clutch_stiffness_variants(standard), CLUTCH_STIFFNESS_FACTORS))}
    return claims_table(tables, parameter, classification=pd.read_csv(DATA / "bifurcation_up.csv"))


def _readings(table: pd.DataFrame, key: str) -> dict[str, pd.Series]:
    return {r.reading: r for _, r in table[table.key == key].iterrows()}


def test_the_table_has_every_reading_of_every_claim(paper_table):
    assert list(paper_table.key.unique()) == [c.key for c in PAPER_CLAIMS]
    for c in PAPER_CLAIMS:
        rows = paper_table[paper_table.key == c.key]
        assert rows.reading.tolist() == [r.reading_name() for r in readings_of(c)]
        assert rows.reading_index.tolist() == list(range(len(rows)))
    assert set(paper_table.verdict) <= set(VERDICTS)
    with pytest.raises(ValueError, match="needs the 'clutch_stiffness' study"):
        claims_table({"module": pd.DataFrame()}, {}, claims=[claim("f11_low")])


GUARDS = [
    # key, reading, corrected verdict                          old reading and its verdict
    ("f3_down_hi", "pointwise, within 1%", "reproduced"),       # down > up at 52 % of points: differs
    ("f3_down_low", "pointwise, beyond 1%", "not reproduced"),  # signs of sub-1 % differences: differs
    ("f9_fall", "across the range (mrad or um alike)", "not reproduced"),  # signs of 1e-4 steps: differs
    ("f3_rise", "on each branch", "reproduced"),                # only reading: steps across the jump counted
    ("f3_rise", "across the range", "differs"),                 # 218 of 245 steps rising: reproduced
    ("f4_hi", "spread / figure range", "differs"),              # only the spread / mean: not reproduced
    ("f7_hi", "spread / figure range", "reproduced"),           # not reproduced
    ("f10_hi", "spread / figure range (mrad)", "reproduced"),   # not reproduced
    ("f13_low", "peak over the band", "reproduced"),            # only pointwise: not reproduced
    ("f16_low", "peak over the band", "reproduced"),            # only pointwise: differs
    ("f12_085", "peak at the model's jump in 0.58-0.88", "reproduced"),  # only at the paper's 0.85: not reproduced
    ("c2_osc", "peak over the band (mrad)", "not reproduced"),  # only pointwise: reproduced
    ("f9_m", "pointwise (um on the line of action)", "reproduced"),       # only the angle: not reproduced
    ("f9_down", "pointwise (um on the line of action)", "reproduced"),    # not reproduced
    ("c2_windup", "pointwise (um on the line of action)", "reproduced"),  # not reproduced
]


@pytest.mark.parametrize(("key", "reading", "verdict"), GUARDS, ids=[f"{k}:{r}" for k, r, _ in GUARDS])
def test_corrected_row_keeps_its_verdict(paper_table, key, reading, verdict):
    results = _readings(paper_table, key)
    assert reading in results, f"{key} has the readings {list(results)}"
    assert results[reading].verdict == verdict, results[reading].our_numbers


def test_corrected_rows_say_why(paper_table):
    rise = _readings(paper_table, "f3_rise")
    assert rise["across the range"].value_median_change < 0  # the jump takes the curve below its start
    assert np.isnan(_readings(paper_table, "f9_fall")["across the range (mrad or um alike)"].share)  # flat
    assert _readings(paper_table, "f3_down_hi")["pointwise, within 1%"].share >= 0.95
    jump = _readings(paper_table, "f12_085")["peak at the model's jump in 0.58-0.88"]
    assert jump.our_numbers.count("0.71->0.72") == 4  # every K_c variant jumps there, not at the paper's 0.85
    assert _readings(paper_table, "c2_osc")["peak over the band (mrad)"].value_rho < 0  # the peaks fall with m


def test_added_rows_measure_what_the_paper_says(paper_table):
    peak_at = _readings(paper_table, "f5_peak_at")["omega_h of the peak"]
    assert peak_at.verdict == "not reproduced"  # the paper: the Kv1 peak moves up with m; ours moves down
    assert peak_at.value_first_peak_omega_h > peak_at.value_last_peak_omega_h
    # the abstract and conclusion 1 say opposite things about Kv1 below omega_h 1; the data side with one
    assert _readings(paper_table, "abs1_kv")["pointwise"].verdict != _readings(paper_table, "c1_kv_low")[
        "pointwise"].verdict
