"""The RK4 tableau the kernels step (twospeed.core.rk4): its invariants and its convergence order.

The order conditions of a Runge-Kutta method up to order 4 (Butcher) on the
named constants, and the order itself on the compiled loops: on a smooth run
(no backlash, a locked linear clutch, the stiffness variation and the
transmission error on) halving the step divides the error by 2^4, so the
differences of successive halvings shrink by 16. Both loops are checked: the
constant-speed one (excitation from the table) and the variable-speed one of
the FMU (phases rotated through each stage's angle increment).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from twospeed import Parameters, SweepSettings
from twospeed.analysis.point_runner import Carry, StepGrid
from twospeed.core import drive as D
from twospeed.core.rk4 import RK4_NODES, RK4_WEIGHT_SUM, RK4_WEIGHTS, butcher_tableau
from twospeed.model.equations import pack, static_state

SMOOTH = Parameters(backlash_half_1_m=0.0, backlash_half_2_m=0.0, clutch_law="locked", stiffness_variation=1.0,
                    ste_amplitude_1_m=2e-6, ste_amplitude_2_m=2e-6)


def test_weights_sum_to_one_and_nodes_are_the_row_sums():
    a, b, c = butcher_tableau()
    assert sum(RK4_WEIGHTS) == RK4_WEIGHT_SUM and b.sum() == pytest.approx(1.0, rel=1e-15)
    np.testing.assert_array_equal(a.sum(axis=1), c)
    assert np.all(np.triu(a) == 0.0) and c[0] == 0.0 and RK4_NODES == tuple(c)  # explicit


def test_order_conditions_up_to_order_four():
    a, b, c = butcher_tableau()
    conditions = {
        "b.1 = 1": (b.sum(), 1.0),
        "b.c = 1/2": (b @ c, 1 / 2),
        "b.c^2 = 1/3": (b @ c**2, 1 / 3),
        "b.Ac = 1/6": (b @ a @ c, 1 / 6),
        "b.c^3 = 1/4": (b @ c**3, 1 / 4),
        "b.(c*Ac) = 1/8": (b @ (c * (a @ c)), 1 / 8),
        "b.Ac^2 = 1/12": (b @ a @ c**2, 1 / 12),
        "b.AAc = 1/24": (b @ a @ a @ c, 1 / 24),
    }
    for name, (value, expected) in conditions.items():
        assert value == pytest.approx(expected, rel=1e-15), name
    assert b @ c**4 != pytest.approx(1 / 5)  # and not of order 5


def _halving_ratio(start: np.ndarray, ends: list[np.ndarray]) -> float:
    """|x_h - x_h/2| / |x_h/2 - x_h/4| of the end states at h, h/2, h/4, each component scaled by how far it
    moved (a single component's error may pass through zero; the norm does not)."""
    scale = np.abs(ends[2] - start)
    return float(np.linalg.norm((ends[0] - ends[1]) / scale) / np.linalg.norm((ends[1] - ends[2]) / scale))


def test_constant_speed_loop_converges_at_order_four():
    grid = StepGrid(SMOOTH, SweepSettings())
    start = grid.initial_carry().state
    start[6:] += np.array([3.0, -4.0, 6.0, -6.0, 2.0, -3.0])  # rad/s: every mode rings
    ends = []
    for n in (128, 256, 512):
        carry = Carry(start.copy(), 0)
        grid.at(1.2, n=n).advance(carry, 4)
        ends.append(carry.state)
    assert 15.0 < _halving_ratio(start, ends) < 17.0


def test_variable_speed_loop_converges_at_order_four():
    v = pack(SMOOTH)
    omega_1 = 1.2 * SMOOTH.derived.omega_n_rad_s / SMOOTH.teeth_1
    x0 = static_state(SMOOTH)
    x0[6:] = D.rigid_speeds(v, omega_1) + np.array([3.0, -4.0, 6.0, -6.0, 2.0, -3.0])
    duration = 4 * 2 * math.pi / (SMOOTH.teeth_1 * omega_1)
    ends = []
    for n in (256, 512, 1024):
        x = x0.copy()
        assert D.advance(x, v.copy(), (SMOOTH.torque_drive_Nm, SMOOTH.derived.torque_load_Nm), h_s=duration / n,
                         n_steps=n, statistics=np.zeros(D.S_SIZE), instant=np.zeros(D.O_SIZE)) == 0
        ends.append(x)
    assert 15.0 < _halving_ratio(x0, ends) < 17.0
