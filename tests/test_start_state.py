"""The start-state convention of docs/model.md section 9.6: the static start state includes the static transmission
errors at phase 0, e(0), and that decides the protocol's oscillating windup on the first points of the down sweep."""

from __future__ import annotations

import math

import pytest

from twospeed import SweepSettings
from twospeed.analysis.point_runner import Carry, StepGrid
from twospeed.analysis.settled import Settler
from twospeed.model.equations import static_state


def _first_down_point(p, start) -> tuple[float, float]:
    """(protocol, settled) oscillating windup (mrad) at the down sweep's first point, omega_h 2.5, from start."""
    settings = SweepSettings()
    grid = StepGrid(p, settings)
    carry = Carry(state=start.copy(), period_index=0)
    row = grid.at(settings.omega_h_stop).record(carry, settings.record_periods,
                                                skip_periods=settings.first_transient_periods)
    settled = Settler(grid).settle(settings.omega_h_stop, carry)
    return row["osc_windup_mrad"], settled["settled_osc_windup_mrad"]


def test_static_start_state_holds_the_ste_at_phase_0(standard):
    d = standard.derived
    rb1, rb2, rb3, rb4 = d.base_radius_m
    with_e0 = static_state(standard)
    without = static_state(standard.replace(ste_amplitude_1_m=0.0, ste_amplitude_2_m=0.0))
    e1 = standard.ste_amplitude_1_m * math.cos(standard.ste_phase_1_rad)
    e2 = standard.ste_amplitude_2_m * math.cos(standard.ste_phase_2_rad)
    dte = lambda x: (rb1 * x[0] - rb2 * x[1], rb3 * x[4] - rb4 * x[5])  # noqa: E731
    assert dte(with_e0)[0] - dte(without)[0] == pytest.approx(e1, rel=1e-9)
    assert dte(with_e0)[1] - dte(without)[1] == pytest.approx(e2, rel=1e-9)


def test_e0_in_the_start_state_decides_the_first_down_points_windup(standard):
    protocol, settled = _first_down_point(standard, static_state(standard))
    protocol_0, settled_0 = _first_down_point(
        standard, static_state(standard.replace(ste_amplitude_1_m=0.0, ste_amplitude_2_m=0.0)))
    assert settled == pytest.approx(settled_0, rel=1e-6)  # the settled orbit does not remember the start
    # with e(0) the start sits e(0) off the fast orbit's mean deflection and kicks the slow clutch mode
    assert protocol / settled > 50.0
    assert 2.0 < protocol_0 / settled_0 < protocol / settled / 5.0
