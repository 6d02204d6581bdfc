"""The one jump detector (twospeed.analysis.jumps): each of its two rules, its limits, and a real sweep's jump."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from twospeed import SweepSettings, sweep
from twospeed.analysis.jumps import Jump, branch_segments, find_jumps, jumps_in, sweep_jumps

W = np.round(np.arange(8) / 100 + 0.5, 2)


def test_a_step_out_of_line_is_a_jump():
    y = np.array([1.0, 1.01, 1.02, 2.0, 2.01, 2.02, 2.03, 2.04])
    assert find_jumps(W, y) == [Jump(0.52, 0.53, pytest.approx(0.98 / 1.02))]
    assert find_jumps(W, np.linspace(1, 2, 8)) == []


def test_a_landing_after_a_steep_approach_is_a_jump():
    # the curve climbs steeply to a fold and lands on a lower branch that climbs again: the landing step is
    # only as large as three approach steps, so only the turning-back rule sees it
    y = np.array([1.0, 1.2, 1.4, 1.6, 1.0, 1.1, 1.2, 1.3])
    found = find_jumps(W, y)
    assert [(j.omega_h_before, j.omega_h_after) for j in found] == [(0.53, 0.54)]
    assert found[0].relative_change == pytest.approx(-0.375)


def test_wiggles_and_small_steps_are_not_jumps():
    zigzag = np.array([1.0, 1.1, 1.0, 1.1, 1.0, 1.1, 1.0, 1.1])  # every step turns back, none is larger
    assert find_jumps(W, zigzag) == []
    tiny = np.array([1.0, 1.0, 1.0, 1.004, 1.004, 1.004, 1.004, 1.004])  # out of line, but 0.4 % of the value
    assert find_jumps(W, tiny) == []
    assert find_jumps(W, tiny, min_rel=0.001) != []
    with pytest.raises(ValueError, match="must match"):
        find_jumps(W, tiny[:-1])


def test_run_order_ranges_and_branches():
    down = W[::-1]
    y = np.array([2.02, 2.01, 2.0, 1.02, 1.01, 1.0, 0.99, 0.98])
    (j,) = find_jumps(down, y)
    assert (j.omega_h_before, j.omega_h_after) == (0.55, 0.54)  # before -> after in run order
    assert jumps_in([j], (0.54, 0.55)) == [j] and jumps_in([j], (0.55, 0.6)) == []
    # the same cut whether the curve is given in run order or in rising omega_h
    assert [s.tolist() for s in branch_segments(down, [j])] == [[0, 1, 2], [3, 4, 5, 6, 7]]
    assert [s.tolist() for s in branch_segments(W, [j])] == [[0, 1, 2, 3, 4], [5, 6, 7]]
    assert [s.tolist() for s in branch_segments(W, [Jump(0.9, 0.91, 1.0)])] == [list(range(8))]


def test_a_real_sweep_jumps_where_its_curve_steps():
    # up sweep of the standard set across 0.72: mesh 12 leaves the upper branch (docs/validation.md section 3)
    frame = sweep(settings=SweepSettings(omega_h_start=0.6, omega_h_stop=0.8, omega_h_step=0.01)).to_dataframe()
    found = sweep_jumps(frame, ("odte1_um", "kv1"))
    assert found, "the sweep has a jump"
    big = max(found, key=lambda j: abs(j.relative_change))
    rows = frame.set_index("omega_h")
    change = rows.loc[big.omega_h_after, big.metric] / rows.loc[big.omega_h_before, big.metric] - 1.0
    assert big.relative_change == pytest.approx(change)
    steps = np.abs(np.diff(frame[big.metric].to_numpy()))
    assert steps.max() == pytest.approx(abs(rows.loc[big.omega_h_after, big.metric]
                                            - rows.loc[big.omega_h_before, big.metric]))
    assert len({j.omega_h_before for j in found}) == len(found)  # one entry per step, whatever the metric
    assert sweep_jumps(pd.DataFrame({"omega_h": W, "kv1": np.linspace(1, 2, 8)}), ("kv1",)) == []
