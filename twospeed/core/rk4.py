"""The classical RK4 step of the chain and its tangent: one step serves the sweeps, the FMU and shooting.

The Butcher tableau is named once (as scipy.integrate's ``_ivp`` names its
tableaux): :data:`RK4_NODES` c_i, whose entries are also the only non-zero
coefficients a_{i,i-1} = c_i of the classical method, and the weights
b_i = :data:`RK4_WEIGHTS`\\ [i] / :data:`RK4_WEIGHT_SUM`. The loops multiply by
h / RK4_WEIGHT_SUM once and sum the integer weights, in the order
((k1 + 2 k2) + 2 k3) + k4 (:func:`_weighted`), so every user of the tableau
(the step, the phase rotation of its angles, the tangent, the oscillator of
:mod:`twospeed.core.shooting`) rounds alike. tests/test_rk4.py checks the
order conditions up to order 4 and the convergence order.

Conventions: those of :mod:`twospeed.core.kernels`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..model.dofs import N_ELEMENTS
from .chain import _stage, _stage_tangent
from .excitation import _excitation_at, _mesh_rates, _rotated

__all__ = ["RK4_NODES", "RK4_WEIGHTS", "RK4_WEIGHT_SUM", "butcher_tableau"]

#: Nodes c_i of the classical RK4 (the step fraction of each stage's point); a_{i,i-1} = c_i, every other a_ij = 0.
RK4_NODES = (0.0, 0.5, 0.5, 1.0)
#: Weights b_i times RK4_WEIGHT_SUM: integers, summed exactly.
RK4_WEIGHTS = (1.0, 2.0, 2.0, 1.0)
#: Divisor of RK4_WEIGHTS: b_i = RK4_WEIGHTS[i] / RK4_WEIGHT_SUM.
RK4_WEIGHT_SUM = 6.0


def butcher_tableau() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, b, c) of the method the kernels step, built from the named constants (for tests and documentation)."""
    c = np.array(RK4_NODES)
    a = np.zeros((len(c), len(c)))
    a[np.arange(1, len(c)), np.arange(len(c) - 1)] = c[1:]
    return a, np.array(RK4_WEIGHTS) / RK4_WEIGHT_SUM, c


@njit(cache=True, inline="always")
def _weighted(k1, k2, k3, k4):
    """sum_i RK4_WEIGHTS[i] k_i of four stage values (scalars), in the order ((k1 + 2 k2) + 2 k3) + k4."""
    b = RK4_WEIGHTS
    return b[0] * k1 + b[1] * k2 + b[2] * k3 + b[3] * k4


@njit(cache=True, inline="always")
def _axpy6(x, a, y):
    return (x[0] + a * y[0], x[1] + a * y[1], x[2] + a * y[2],
            x[3] + a * y[3], x[4] + a * y[4], x[5] + a * y[5])


@njit(cache=True, inline="always")
def _rk4_sum6(x, a, k1, k2, k3, k4):
    """x + a sum_i RK4_WEIGHTS[i] k_i for 6-tuples (a = h / RK4_WEIGHT_SUM)."""
    return (
        x[0] + a * _weighted(k1[0], k2[0], k3[0], k4[0]),
        x[1] + a * _weighted(k1[1], k2[1], k3[1], k4[1]),
        x[2] + a * _weighted(k1[2], k2[2], k3[2], k4[2]),
        x[3] + a * _weighted(k1[3], k2[3], k3[3], k4[3]),
        x[4] + a * _weighted(k1[4], k2[4], k3[4], k4[4]),
        x[5] + a * _weighted(k1[5], k2[5], k3[5], k4[5]),
    )


@njit(cache=True, inline="always")
def _rk4_step(p, w, ex1, h, c, exponents, rows, ph, mesh_rows, follow_angles):
    """One classical RK4 step of (p, w) of size h (s).

    ex1 is the excitation at the step's start; exponents are the clutch law's
    (see laws.clutch_torque). follow_angles, a compile-time constant of the
    caller (see :mod:`twospeed.core.kernels`), False (constant speed): rows =
    (ex_mid, ex_end), the table's excitation of stages 2 and 3 and of stage 4
    and the step's end; ph and mesh_rows are ignored. True (variable speed):
    every stage's excitation comes from its own angles with the mesh constants
    mesh_rows = (m12, m34); ph holds the phases at the step's start (see
    excitation._phases) and each stage rotates them through its angle
    increment, its node times h times the previous stage's phase rates
    (excitation._rotated; no trigonometry), the step's end through the RK4
    increment; rows is ignored.
    Returns the new positions, rates, the excitation and phases at the new
    state and the force slopes of the four stages (kp1, kw1, ..., kp4, kw4)
    for :func:`_rk4_tangent`.
    """
    ex_mid, ex_end = rows
    h2 = RK4_NODES[1] * h
    h3 = RK4_NODES[2] * h
    h4 = RK4_NODES[3] * h
    a1, kp1, kw1 = _stage(p, w, ex1, c, exponents)
    p2 = _axpy6(p, h2, w)
    w2 = _axpy6(w, h2, a1)
    if follow_angles:
        m12, m34 = mesh_rows
        r1 = _mesh_rates(w, c)
        r2 = _mesh_rates(w2, c)
        ex_mid = _excitation_at(_rotated(ph, h2, r1), r2, m12, m34)
    a2, kp2, kw2 = _stage(p2, w2, ex_mid, c, exponents)
    p3 = _axpy6(p, h3, w2)
    w3 = _axpy6(w, h3, a2)
    if follow_angles:
        r3 = _mesh_rates(w3, c)
        ex_mid = _excitation_at(_rotated(ph, h3, r2), r3, m12, m34)
    a3, kp3, kw3 = _stage(p3, w3, ex_mid, c, exponents)
    p4 = _axpy6(p, h4, w3)
    w4 = _axpy6(w, h4, a3)
    if follow_angles:
        r4 = _mesh_rates(w4, c)
        ex_end = _excitation_at(_rotated(ph, h4, r3), r4, m12, m34)
    a4, kp4, kw4 = _stage(p4, w4, ex_end, c, exponents)
    hb = h / RK4_WEIGHT_SUM
    p_new = _rk4_sum6(p, hb, w, w2, w3, w4)
    w_new = _rk4_sum6(w, hb, a1, a2, a3, a4)
    if follow_angles:
        # the angles' RK4 increment: the weighted sum of the stages' phase rates
        ph = _rotated(ph, hb, (_weighted(r1[0], r2[0], r3[0], r4[0]), _weighted(r1[1], r2[1], r3[1], r4[1])))
        ex_end = _excitation_at(ph, _mesh_rates(w_new, c), m12, m34)
    return p_new, w_new, ex_end, ph, (kp1, kw1, kp2, kw2, kp3, kw3, kp4, kw4)


@njit(cache=True, inline="always")
def _rk4_tangent(sens, slopes, h, c, ncol, work):
    """Advance the sensitivity sens (10 x >= ncol, element coordinates) through the RK4 step of slopes.

    The exact derivative of the discrete map for constant-speed excitation
    (the slopes are piecewise constant; see :mod:`twospeed.model.laws`). work is
    a tuple of five arrays shaped like sens.
    """
    s2, d1, d2, d3, d4 = work
    rows = 2 * N_ELEMENTS
    h2 = RK4_NODES[1] * h
    h3 = RK4_NODES[2] * h
    h4 = RK4_NODES[3] * h
    _stage_tangent(sens, slopes[0], slopes[1], c, d1, ncol)
    for r in range(rows):
        for col in range(ncol):
            s2[r, col] = sens[r, col] + h2 * d1[r, col]
    _stage_tangent(s2, slopes[2], slopes[3], c, d2, ncol)
    for r in range(rows):
        for col in range(ncol):
            s2[r, col] = sens[r, col] + h3 * d2[r, col]
    _stage_tangent(s2, slopes[4], slopes[5], c, d3, ncol)
    for r in range(rows):
        for col in range(ncol):
            s2[r, col] = sens[r, col] + h4 * d3[r, col]
    _stage_tangent(s2, slopes[6], slopes[7], c, d4, ncol)
    hb = h / RK4_WEIGHT_SUM
    for r in range(rows):
        for col in range(ncol):
            sens[r, col] += hb * _weighted(d1[r, col], d2[r, col], d3[r, col], d4[r, col])
