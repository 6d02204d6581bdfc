"""Sweeps and studies: hysteresis across the pair-12 resonance, tables, sidecars, faults, workers."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from twospeed import IntegrationError, Parameters, SweepSettings, study, sweep
from twospeed.analysis.sweep import clutch_stiffness_variants, module_variants
from twospeed.core.metrics import METRIC_COLUMNS
from twospeed.core.step_rule import STEP_RULE_ROUNDING, steps_per_mesh_period
from twospeed.model.dofs import ANGLE

PUBLISHED = ["omega_h", "rms_dte1_um", "odte1_um", "kv1", "contact_loss1", "rms_dte2_um", "odte2_um", "kv2",
             "contact_loss2", "rms_windup_mrad", "osc_windup_mrad", "overrun"]
RESONANCE = SweepSettings(omega_h_start=0.8, omega_h_stop=1.1, omega_h_step=0.02)
DETERMINISTIC = settings(derandomize=True, database=None, deadline=None)


@pytest.fixture(scope="module")
def up_down(standard):
    return sweep(standard, "up", settings=RESONANCE), sweep(standard, "down", settings=RESONANCE)


def test_up_and_down_sweeps_differ_across_the_resonance_with_contact_loss(up_down):
    up, down = (r.to_dataframe().set_index("omega_h").sort_index() for r in up_down)
    assert list(up.index) == list(down.index)
    gap = (up["kv1"] - down["kv1"]).abs() / up["kv1"]
    assert gap.max() > 0.03  # hysteresis: up and down follow different branches below the jump
    assert gap.loc[0.96:].max() < 0.01  # and the same branch above it, so the difference is not noise
    hysteretic = gap[gap > 0.03].index
    assert (up.loc[hysteretic, "contact_loss1"] > 0).all() and (down.loc[hysteretic, "contact_loss1"] > 0).all()
    # pair 34 jumps too: its oscillating DTE differs several-fold between the branches
    assert (down.loc[hysteretic, "odte2_um"] > 2 * up.loc[hysteretic, "odte2_um"]).all()


def test_table_columns_order_and_points(up_down):
    up, down = up_down
    df = up.to_dataframe()
    assert list(df.columns[: len(PUBLISHED)]) == PUBLISHED
    assert list(df.columns[: len(METRIC_COLUMNS)]) == list(METRIC_COLUMNS)
    np.testing.assert_allclose(df["omega_h"], np.round(np.arange(0.8, 1.1001, 0.02), 12))
    np.testing.assert_allclose(down.to_dataframe()["omega_h"], df["omega_h"][::-1])
    assert ((df["contact_loss1"] >= 0) & (df["contact_loss1"] <= 1)).all()
    assert (df["odte1_um"] <= df["rms_dte1_um"]).all()


def test_csv_and_json_sidecar(tmp_path, up_down):
    up, _ = up_down
    path = up.to_csv(tmp_path / "sweep_up.csv")
    back = pd.read_csv(path)
    np.testing.assert_allclose(back["kv1"], up.column("kv1"), rtol=1e-9)
    meta = json.loads(path.with_suffix(".json").read_text())
    assert meta["parameters"]["module_m"] == 5e-3
    assert meta["procedure"]["transient_periods"] == 100 and meta["procedure"]["first_transient_periods"] == 400
    assert meta["version"] and meta["wall_time_s"] > 0 and meta["points_finished"] == len(up.rows)
    assert meta["derived"]["contact_ratio"][0] == pytest.approx(1.8113, abs=1e-4)


def test_fresh_mode_starts_each_point_from_static_state(standard):
    settings = SweepSettings(omega_h_start=0.9, omega_h_stop=1.0, omega_h_step=0.05)
    fresh = sweep(standard, "up", settings=settings, fresh=True).to_dataframe()
    single = sweep(standard, "up", settings=SweepSettings(omega_h_start=1.0, omega_h_stop=1.0)).to_dataframe()
    assert fresh["rms_dte1_um"].iloc[-1] == pytest.approx(single["rms_dte1_um"].iloc[0], rel=1e-12)


def test_interrupted_sweep_keeps_finished_points(tmp_path, standard):
    path = tmp_path / "sweep_up.csv"
    seen = []

    def interrupt_after_three(row):
        seen.append(row)
        if len(seen) == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        sweep(standard, "up", settings=RESONANCE, csv_path=path, on_point=interrupt_after_three)
    df = pd.read_csv(path)
    assert len(df) == 3 and list(df.columns[:12]) == PUBLISHED
    assert json.loads(path.with_suffix(".json").read_text())["points_finished"] == 3


def test_blow_up_raises_with_time_frequency_and_state(tmp_path):
    p = Parameters(torque_drive_Nm=1e7)  # static mesh deflection beyond the tooth depth
    with pytest.raises(IntegrationError) as info:
        sweep(p, "up", settings=RESONANCE, csv_path=tmp_path / "s.csv")
    message = str(info.value)
    assert "omega_h = 0.8" in message and "t = " in message and "theta_gear1=" in message
    assert info.value.partial is not None and info.value.partial.rows == []
    # the run stopped at the deflection bound (the tooth depth), not at a NaN: the state is finite and its
    # pair-12 mesh deflection beyond the bound, so the error shows where the model left its validity
    state = info.value.state
    assert np.all(np.isfinite(state)), message
    rb = p.derived.base_radius_m
    assert abs(rb[0] * state[ANGLE["gear1"]] - rb[1] * state[ANGLE["gear2"]]) > p.derived.mesh_deflection_bound_m[0]


def test_direction_and_settings_validation(standard):
    with pytest.raises(ValueError, match="direction = 'sideways'"):
        sweep(standard, "sideways")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="omega_h_step = 0.0 is out of range"):
        SweepSettings(omega_h_step=0.0)
    with pytest.raises(ValueError, match="omega_h_stop = 0.05 is out of range"):
        SweepSettings(omega_h_stop=0.05)
    with pytest.raises(ValueError, match="record_periods = 0"):
        SweepSettings(record_periods=0)
    with pytest.raises(ValueError, match="omega_h_start = nan"):
        SweepSettings(omega_h_start=math.nan)


def test_study_variants_in_worker_processes(standard):
    variants = module_variants(standard, (4.0, 5.0))
    assert list(variants) == ["m = 4 mm", "m = 5 mm"]
    assert set(clutch_stiffness_variants(standard)) == {"K_c x 0.1", "K_c x 1", "K_c x 5", "K_c x 10"}
    settings = SweepSettings(omega_h_start=0.9, omega_h_stop=1.0, omega_h_step=0.05)
    parallel = study(variants, settings=settings, workers=2)
    serial = study(variants, settings=settings, workers=1)
    assert len(parallel.results) == 4 and not parallel.errors
    pd.testing.assert_frame_equal(parallel.to_dataframe(), serial.to_dataframe())
    direct = sweep(variants["m = 4 mm"], "down", settings=settings).to_dataframe()
    np.testing.assert_array_equal(parallel.results[("m = 4 mm", "down")].to_dataframe()["kv1"], direct["kv1"])
    m4 = parallel.to_dataframe().query("variant == 'm = 4 mm' and direction == 'up'")
    m5 = parallel.to_dataframe().query("variant == 'm = 5 mm' and direction == 'up'")
    assert not np.allclose(m4["rms_dte1_um"], m5["rms_dte1_um"])


def test_failed_variant_keeps_its_partial_points_and_the_others_finish(standard):
    variants = {"ok": standard, "broken": standard.replace(torque_drive_Nm=1e7)}
    settings = SweepSettings(omega_h_start=0.9, omega_h_stop=1.0, omega_h_step=0.05)
    result = study(variants, settings=settings, directions=("up",), workers=2)
    assert ("broken", "up") in result.errors and "blew up" in result.errors[("broken", "up")]
    assert len(result.results[("ok", "up")].rows) == 3


# ---- the step rule (properties) ------------------------------------------------------------------


@given(omega_m1=st.floats(1.0, 1e5), w_max=st.floats(1.0, 1e5), min_steps=st.integers(4, 256),
       per_wmax=st.floats(4.0, 64.0))
@DETERMINISTIC
def test_step_rule_resolves_the_highest_mode_with_the_fewest_steps(omega_m1, w_max, min_steps, per_wmax):
    """n >= min_steps; the step h = 2 pi / (n omega_m1) gives per_wmax steps per period of w_max (up to the
    rounding slack STEP_RULE_ROUNDING of the ceiling), and n - 1 would not unless min_steps decides."""
    n = steps_per_mesh_period(omega_m1, w_max, min_steps=min_steps, steps_per_wmax_period=per_wmax)
    assert n >= min_steps
    # slack: the rule's own STEP_RULE_ROUNDING plus the float error of the ratio (< 1e-15 relative of at most
    # 64 * 1e5 here, below STEP_RULE_ROUNDING): twice STEP_RULE_ROUNDING, in units of omega_m1
    assert n * omega_m1 >= per_wmax * w_max - 2 * STEP_RULE_ROUNDING * omega_m1
    assert n == min_steps or (n - 1) * omega_m1 < per_wmax * w_max


@given(omega_m1=st.sampled_from([0.0, -1.0, math.nan, math.inf]))
@DETERMINISTIC
def test_step_rule_refuses_a_speed_that_has_no_period(omega_m1):
    with pytest.raises(ValueError, match="omega_m1_rad_s = .* is out of range; allowed: finite and > 0"):
        steps_per_mesh_period(omega_m1, 1000.0)


POSITIVE_FIELDS = ("omega_h_start", "omega_h_stop", "omega_h_step", "steps_per_wmax_period")


@given(name=st.sampled_from(POSITIVE_FIELDS),
       value=st.one_of(st.floats(max_value=0.0), st.sampled_from([math.nan, math.inf, -math.inf])))
@DETERMINISTIC
def test_sweep_settings_refuse_nonpositive_or_nonfinite_values_naming_the_field(name, value):
    with pytest.raises(ValueError, match=f"{name} = .* is out of range"):
        SweepSettings(**{name: value})
