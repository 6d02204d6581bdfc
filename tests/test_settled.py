"""Settled-response metrics: the periodic orbit by Newton agrees with a long integration, where the
sweep protocol's 100-period transient does not; non-periodic points get a band."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twospeed import SweepSettings, sweep
from twospeed.analysis.nonlinear import least_damped_decay_rate_per_s
from twospeed.analysis.point_runner import StepGrid
from twospeed.analysis.settled import SETTLED_METHOD_CODE, SETTLED_METRICS, SettledSettings, Settler, settled_columns

LONG_PERIODS = 20_000
"""Mesh periods of the reference integration."""
OMEGA_H = 0.8
"""A periodic point of the up sweep (period 1 from 0.10 to 0.85)."""
COMPARED = ("rms_dte1_um", "odte1_um", "kv1", "rms_dte2_um", "odte2_um", "kv2", "rms_windup_mrad",
            "osc_windup_mrad")


def test_settled_point_agrees_with_a_20000_period_integration(standard):
    grid = StepGrid(standard, SweepSettings())
    carry = grid.initial_carry()
    protocol = grid.at(OMEGA_H).record(carry, 50, skip_periods=400)  # a sweep's first point: 400 periods
    settled = Settler(grid).settle(OMEGA_H, carry)
    assert settled["settled_method"] == SETTLED_METHOD_CODE["newton"]
    assert settled["settled_period_multiple"] == 1
    reference = grid.at(OMEGA_H).record(carry, 50, skip_periods=LONG_PERIODS)
    # The reference still holds exp(-zeta omega t) of the clutch mode's leftover: t = 20,000 periods at
    # omega_h 0.8 is 14 s, zeta omega = 0.91 1/s, so 3e-6 of it - nothing at 1 %. What remains between the
    # two is the reference's 50-period record against the orbit's 48 (3 excitation periods): at most 0.3 %
    # in ODTE2 (docs/validation.md, record window), so 1 % is the tolerance.
    t_s = LONG_PERIODS * 2 * math.pi / (OMEGA_H * standard.derived.omega_n_rad_s)
    assert math.exp(-least_damped_decay_rate_per_s(standard) * t_s) < 1e-4
    for m in COMPARED:
        assert settled[f"settled_{m}"] == pytest.approx(reference[m], rel=0.01), m
    # the protocol's oscillating windup is not settled: the test could fail for it
    assert abs(protocol["osc_windup_mrad"] / reference["osc_windup_mrad"] - 1.0) > 0.05


def test_sweep_option_adds_settled_columns_beside_the_protocol(standard):
    res = sweep(standard, "up", settings=SweepSettings(omega_h_start=2.0, omega_h_stop=2.02), settled=True)
    df = res.to_dataframe()
    assert set(settled_columns()) <= set(df.columns)
    assert (df["settled_method"] == SETTLED_METHOD_CODE["newton"]).all()
    for m in SETTLED_METRICS:  # a periodic point's band is the value itself
        assert np.array_equal(df[f"settled_{m}_min"], df[f"settled_{m}"])
        assert np.array_equal(df[f"settled_{m}_max"], df[f"settled_{m}"])
    plain = sweep(standard, "up", settings=SweepSettings(omega_h_start=2.0, omega_h_stop=2.02)).to_dataframe()
    assert np.array_equal(plain["odte1_um"], df["odte1_um"])  # the protocol's columns are untouched


@pytest.mark.slow
def test_chaotic_point_is_flagged_non_periodic_with_a_band(standard):
    grid = StepGrid(standard, SweepSettings())
    carry = grid.initial_carry()
    grid.at(1.12).advance(carry, 400)
    row = Settler(grid, SettledSettings(max_periods=100)).settle(1.12, carry)
    assert row["settled_method"] == SETTLED_METHOD_CODE["non_periodic"]
    assert row["settled_period_multiple"] == 0
    assert row["settled_odte1_um_min"] < row["settled_odte1_um"] < row["settled_odte1_um_max"]


def test_bad_settings_name_the_field():
    with pytest.raises(ValueError, match="repeat_tol"):
        SettledSettings(repeat_tol=0.0)
    with pytest.raises(ValueError, match="band_windows"):
        SettledSettings(band_windows=0)
