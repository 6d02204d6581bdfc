"""Compiled kernels of the shooting method: the RK4 map over whole excitation periods and its exact Jacobian.

Conventions (as :mod:`twospeed.core.kernels`): float64 arrays and scalars only, no
Python objects; the model is the packed vector ``v`` of
:func:`twospeed.model.equations.pack`, the excitation comes from
:func:`twospeed.core.excitation.excitation_table` (half-step rows, STE rates per
radian of mesh phase).

Reduced coordinates. No force depends on the rigid-body angle, so the periodic
orbit lives in the 10 element coordinates ``y = (p, w)``: the deflections
``p = G theta`` of the chain's incidence matrix (:mod:`twospeed.model.dofs`, in the
order of its ELEMENTS: u12, s1, d, s2, u34; m and rad) and their rates ``w``
(m/s, rad/s). The map is the one RK4 step of :mod:`twospeed.core.rk4`
(``_rk4_step``, constant-speed excitation), so it equals the sweep kernels'
map; its derivative comes from the same step's force slopes through
``_rk4_tangent``: the exact
derivative of the discrete map, away from steps whose stage points lie
exactly on a switching surface. The rigid-body angle and rate (their
multipliers are exactly 1) are left out, and no ratchet acts (a
torque-driven feature; the sweeps refuse a ratcheting law).

A second, two-state family (``oscillator_*``) serves the single-degree-of-freedom
backlash oscillator used to validate the continuation machinery.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..model.dofs import N_ELEMENTS, N_STATES
from ..model.equations import P_TD, P_TL
from ..model.laws import mesh_force
from .chain import _blown_up, _to_absolute, _to_relative
from .excitation import _step_rows, _table_start
from .kernels import ExcitationTable
from .model_constants import ZERO_MESH_ROW, clutch_exponents, model_constants
from .rk4 import RK4_NODES, RK4_WEIGHT_SUM, _rk4_step, _rk4_tangent, _weighted

__all__ = ["N_REDUCED", "absolute_state", "chain_period", "chain_segments", "oscillator_period", "reduced_state"]

#: Number of reduced states (5 deflections + 5 rates).
N_REDUCED = 2 * N_ELEMENTS
#: The step's phases and mesh constants, unused at constant speed (the table holds the excitation).
NO_PHASES = (0.0, 0.0, 0.0, 0.0)
NO_MESH_ROWS = (ZERO_MESH_ROW, ZERO_MESH_ROW)


@njit(cache=True)
def reduced_state(x, v):
    """The 10 reduced coordinates (deflections, rates; m, rad, m/s, rad/s) of an absolute 12-state x."""
    c = model_constants(v, v[P_TD], v[P_TL])
    p, w = _to_relative(x, 0.0, c)
    y = np.empty(N_REDUCED)
    for e in range(N_ELEMENTS):
        y[e] = p[e]
        y[N_ELEMENTS + e] = w[e]
    return y


@njit(cache=True)
def absolute_state(y, v, theta1, omega1):
    """The absolute 12-state with reduced coordinates y and gear 1 at angle theta1 (rad), speed omega1 (rad/s)."""
    c = model_constants(v, v[P_TD], v[P_TL])
    x = np.empty(N_STATES)
    _to_absolute((y[0], y[1], y[2], y[3], y[4], theta1), (y[5], y[6], y[7], y[8], y[9], omega1), 0.0, c, x)
    return x


@njit(cache=True, fastmath={"contract"})
def _chain_period(y, v, excitation, steps, sensitivity, clutch_exponents):
    """:func:`chain_period`: excitation are the fields of :class:`~twospeed.core.kernels.ExcitationTable`,
    steps = (h in s, n_steps), sensitivity = (sens, ncol), clutch_exponents as in laws.clutch_torque."""
    table, first_step, omega_m12, omega_m34 = excitation
    h, n_steps = steps
    sens, ncol = sensitivity
    c = model_constants(v, v[P_TD], v[P_TL])
    p = (y[0], y[1], y[2], y[3], y[4], 0.0)
    w = (y[5], y[6], y[7], y[8], y[9], 0.0)
    steps_in_table, j, ex = _table_start(table, first_step, omega_m12, omega_m34)
    cols = max(ncol, 1)
    work = (np.empty((N_REDUCED, cols)), np.empty((N_REDUCED, cols)), np.empty((N_REDUCED, cols)),
            np.empty((N_REDUCED, cols)), np.empty((N_REDUCED, cols)))
    code = 0
    for i in range(n_steps):
        rows = _step_rows(table, j, omega_m12, omega_m34)
        p, w, ex, _, slopes = _rk4_step(p, w, ex, h, c, clutch_exponents, rows, NO_PHASES, NO_MESH_ROWS, False)
        if ncol > 0:
            _rk4_tangent(sens, slopes, h, c, ncol, work)
        if _blown_up(p, w, ex, c):
            code = -(1 + i)
            break
        j += 1
        if j == steps_in_table:
            j = 0
    for e in range(N_ELEMENTS):
        y[e] = p[e]
        y[N_ELEMENTS + e] = w[e]
    return code


def chain_period(y: np.ndarray, v: np.ndarray, excitation: ExcitationTable, *, h_s: float, n_steps: int,
                 sens: np.ndarray, ncol: int) -> int:
    """Advance the reduced state y in place by n_steps RK4 steps of h_s (s) at constant speed, v's torques.

    excitation: the table, its first step and the mesh frequencies (:class:`~twospeed.core.kernels.
    ExcitationTable`). sens (10, >= ncol): the sensitivity dy/dy0 of the first ncol columns is propagated in
    place (pass the identity to get the Jacobian of the map; ncol = 0 skips it). Returns 0, or -(1 + i) if
    step i blew up (non-finite or beyond the bounds of v); y then holds the state after that step.
    """
    return _chain_period(y, v, tuple(excitation), (h_s, n_steps), (sens, ncol), clutch_exponents(v))


# ---- single-degree-of-freedom backlash oscillator (validation) ----
#
#     x'' + 2 zeta x' + f(x; b) = F_m + F_a cos(Omega tau)        (dimensionless, tau = omega_n t)
#
# with f the dead zone of docs/model.md: the restoring and damping force is the mesh law of
# twospeed.model.laws with unit stiffness and damping 2 zeta. The state is (x, x'); one period
# 2 pi / Omega is n_steps RK4 steps; the forcing is evaluated at the stage times.

@njit(cache=True, inline="always")
def _oscillator_stage(x, xd, tau, omega, b, damping, f_mean, f_amp):
    """x'' at (x, x', tau) and its slopes d x''/dx, d x''/dx' (the mesh law's, negated)."""
    force, kp, kw = mesh_force(x, xd, 1.0, b, damping)
    return f_mean + f_amp * math.cos(omega * tau) - force, -kp, -kw


@njit(cache=True)
def oscillator_period(y, n_steps, omega, zeta, b, f_mean, f_amp, sens, ncol, samples):
    """Advance (x, x') in place over one forcing period (from tau = 0) by n_steps RK4 steps.

    sens (2, >= ncol) is propagated as in :func:`chain_period`; when samples has
    n_steps entries, samples[i] is x after step i (pass an empty array to skip).
    Returns 0, or -(1 + i) if step i gave a non-finite state.
    """
    h = 2.0 * math.pi / (omega * n_steps)
    hb = h / RK4_WEIGHT_SUM
    damping = 2.0 * zeta
    keep_samples = samples.shape[0] == n_steps
    kk = np.empty(4)
    kv = np.empty(4)
    dk = np.empty((4, 2, max(ncol, 1)))
    s_x = np.empty(max(ncol, 1))
    s_v = np.empty(max(ncol, 1))
    for i in range(n_steps):
        t0 = i * h
        x = y[0]
        xd = y[1]
        for col in range(ncol):
            s_x[col] = sens[0, col]
            s_v[col] = sens[1, col]
        for st in range(4):
            a_h = RK4_NODES[st] * h  # the stage's node, also its coefficient a_{st,st-1}, times h
            if st == 0:
                tx, tv, ts = x, xd, t0
            else:
                tx, tv, ts = x + a_h * kk[st - 1], xd + a_h * kv[st - 1], t0 + a_h
            kk[st] = tv
            kv[st], slope_x, slope_v = _oscillator_stage(tx, tv, ts, omega, b, damping, f_mean, f_amp)
            for col in range(ncol):
                if st == 0:
                    ax, av = s_x[col], s_v[col]
                else:
                    ax, av = s_x[col] + a_h * dk[st - 1, 0, col], s_v[col] + a_h * dk[st - 1, 1, col]
                dk[st, 0, col] = av
                dk[st, 1, col] = slope_x * ax + slope_v * av
        y[0] = x + hb * _weighted(kk[0], kk[1], kk[2], kk[3])
        y[1] = xd + hb * _weighted(kv[0], kv[1], kv[2], kv[3])
        for col in range(ncol):
            sens[0, col] = s_x[col] + hb * _weighted(dk[0, 0, col], dk[1, 0, col], dk[2, 0, col], dk[3, 0, col])
            sens[1, col] = s_v[col] + hb * _weighted(dk[0, 1, col], dk[1, 1, col], dk[2, 1, col], dk[3, 1, col])
        if keep_samples:
            samples[i] = y[0]
        if not (math.isfinite(y[0]) and math.isfinite(y[1])):
            return -(1 + i)
    return 0


def chain_segments(ys: np.ndarray, v: np.ndarray, excitation: ExcitationTable, *, h_s: float,
                   steps_per_segment: int, sens: np.ndarray, ncol: int) -> int:
    """Advance every row ys[k] in place over its own segment of the orbit (multiple shooting).

    Segment k starts at step excitation.first_step + k * steps_per_segment of the orbit; sens[k] (10 x >= ncol)
    is propagated as in :func:`chain_period`. Returns 0, or -(1 + i) if step i of the orbit blew up.
    """
    exponents = clutch_exponents(v)
    table, first_step, omega_m12, omega_m34 = excitation
    for k in range(ys.shape[0]):
        code = _chain_period(ys[k], v, (table, first_step + k * steps_per_segment, omega_m12, omega_m34),
                             (h_s, steps_per_segment), (sens[k], ncol), exponents)
        if code < 0:
            return code - k * steps_per_segment
    return 0
