"""Compiled kernels of the shooting method: the RK4 map over whole excitation periods and its exact Jacobian.

Conventions (as :mod:`twospeed._kernels`): float64 arrays and scalars only, no
Python objects; the model is the packed vector ``v`` of
:func:`twospeed.equations.pack`, the excitation comes from
:func:`twospeed._kernels.excitation_table` (half-step rows, STE rates per
radian of mesh phase).

Reduced coordinates. No force depends on the rigid-body angle, so the periodic
orbit lives in the 10 element coordinates ``y = (p, w)``: the deflections
``p = (u12, s1, d, s2, u34)`` - mesh displacements u = R_ba th_a - R_bb th_b (m),
shaft twists s_1 = th2 - thc1, s_2 = thc2 - th3 and the clutch windup
d = thc1 - thc2 (rad) - and their rates ``w`` (m/s, rad/s). Element ``i``'s
force (N or N m) depends only on ``p[i]``, ``w[i]`` and the time::

    phi = (F_12, T_s1, T_C, T_s2, F_34)
    p'' = a0 + B @ phi                     (5 x 5 matrix B, constants a0)

so the Jacobian of the right-hand side is ``dw'' = B @ (kp * dp + kw * dw)``
with the local slopes kp, kw of each force law (piecewise constant for the
backlash and the one-way clutch). Propagating it through the four RK4 stages
gives the exact derivative of the discrete map (away from steps whose stage
points lie exactly on a switching surface). RK4 commutes with the linear change
of coordinates, so this map equals the sweep kernels' map up to round-off; the
rigid-body angle and rate (their multipliers are exactly 1) are left out.

A second, two-state family (``oscillator_*``) serves the single-degree-of-freedom
backlash oscillator used to validate the continuation machinery.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ._kernels import X_DE1, X_DE2, X_E1, X_E2, X_K1, X_K2, backlash
from .equations import (
    P_B1,
    P_B2,
    P_BOUND1,
    P_BOUND2,
    P_BOUND_WINDUP,
    P_C12,
    P_C34,
    P_CA1,
    P_CA2,
    P_CC,
    P_EXP_A,
    P_EXP_B,
    P_EXP_C,
    P_I1,
    P_I2,
    P_I3,
    P_I4,
    P_IC1,
    P_IC2,
    P_KA1,
    P_KA2,
    P_KC,
    P_LAW,
    P_RB1,
    P_RB2,
    P_RB3,
    P_RB4,
)

__all__ = ["N_REDUCED", "chain_matrices", "chain_period", "oscillator_period"]

#: Number of reduced states (5 deflections + 5 rates).
N_REDUCED = 10
N_EL = 5
E_U12, E_S1, E_D, E_S2, E_U34 = range(N_EL)


def chain_matrices(v: np.ndarray, torque_drive_Nm: float, torque_load_Nm: float) -> tuple[np.ndarray, np.ndarray]:
    """Constant accelerations a0 (5,) and force-to-acceleration matrix B (5, 5, tridiagonal) of the reduced coordinates.

    From the body equations: u12'' = R_b1 a_1 - R_b2 a_2, s_1'' = a_2 - a_c1,
    d'' = a_c1 - a_c2, s_2'' = a_c2 - a_3, u34'' = R_b3 a_3 - R_b4 a_4.
    """
    rb1, rb2, rb3, rb4 = v[P_RB1], v[P_RB2], v[P_RB3], v[P_RB4]
    i1, i2, ic1, ic2, i3, i4 = v[P_I1], v[P_I2], v[P_IC1], v[P_IC2], v[P_I3], v[P_I4]
    a0 = np.array([rb1 * torque_drive_Nm / i1, 0.0, 0.0, 0.0, rb4 * torque_load_Nm / i4])
    b = np.zeros((N_EL, N_EL))
    b[0, 0], b[0, 1] = -(rb1 * rb1 / i1 + rb2 * rb2 / i2), rb2 / i2
    b[1, 0], b[1, 1], b[1, 2] = rb2 / i2, -(1.0 / i2 + 1.0 / ic1), 1.0 / ic1
    b[2, 1], b[2, 2], b[2, 3] = 1.0 / ic1, -(1.0 / ic1 + 1.0 / ic2), 1.0 / ic2
    b[3, 2], b[3, 3], b[3, 4] = 1.0 / ic2, -(1.0 / ic2 + 1.0 / i3), rb3 / i3
    b[4, 3], b[4, 4] = rb3 / i3, -(rb3 * rb3 / i3 + rb4 * rb4 / i4)
    return a0, b


@njit(cache=True, inline="always")
def _pow(x, e):
    if e == 1.0:
        return x
    if e == 0.0:
        return 1.0
    return x**e


@njit(cache=True, inline="always")
def _clutch(d, dd, law, kc, cc, ea, eb, ec):
    """Clutch torque T_C (N m) and its slopes dT/dd, dT/dd' (the law of MODEL.md, eq. 2)."""
    if law == 0.0:
        engaged = d > 0.0
    elif law == 1.0:
        engaged = dd > 0.0
    else:
        engaged = True
    if not engaged:
        return 0.0, 0.0, 0.0
    ad = abs(d)
    add = abs(dd)
    sd = 1.0 if d >= 0.0 else -1.0
    sdd = 1.0 if dd >= 0.0 else -1.0
    if ea == 1.0 and eb == 1.0 and ec == 0.0:
        return kc * d + cc * dd, kc, cc
    spring = kc * sd * _pow(ad, ea)
    kspring = kc * ea * _pow(ad, ea - 1.0) if ad > 0.0 or ea == 1.0 else 0.0
    damper = 0.0
    kd_d = 0.0
    kd_w = 0.0
    if dd != 0.0:
        dpow = _pow(add, eb)
        cpow = _pow(ad, ec)
        damper = cc * sdd * dpow * cpow
        kd_w = cc * eb * _pow(add, eb - 1.0) * cpow if (add > 0.0 or eb == 1.0) else 0.0
        if ec != 0.0 and ad > 0.0:
            kd_d = cc * sdd * dpow * ec * _pow(ad, ec - 1.0) * sd
    return spring + damper, kspring + kd_d, kd_w


@njit(cache=True, inline="always")
def _stage(y, ex0, ex1, ex2, ex3, ex4, ex5, a0, bm, el, law, acc, kp, kw, phi):
    """Accelerations of y into acc and the local force slopes into kp, kw (element order)."""
    q12 = y[E_U12] - ex1
    q34 = y[E_U34] - ex4
    b1 = el[0]
    b2 = el[1]
    phi[0] = ex0 * backlash(q12, b1) + el[2] * (y[5 + E_U12] - ex2)
    kp[0] = ex0 if abs(q12) > b1 else 0.0
    kw[0] = el[2]
    phi[1] = el[4] * y[E_S1] + el[5] * y[5 + E_S1]
    kp[1] = el[4]
    kw[1] = el[5]
    tc, kd, kdd = _clutch(y[E_D], y[5 + E_D], law, el[8], el[9], el[10], el[11], el[12])
    phi[2] = tc
    kp[2] = kd
    kw[2] = kdd
    phi[3] = el[6] * y[E_S2] + el[7] * y[5 + E_S2]
    kp[3] = el[6]
    kw[3] = el[7]
    phi[4] = ex3 * backlash(q34, b2) + el[3] * (y[5 + E_U34] - ex5)
    kp[4] = ex3 if abs(q34) > b2 else 0.0
    kw[4] = el[3]
    for r in range(N_EL):
        s = a0[r]
        for i in range(N_EL):
            s += bm[r, i] * phi[i]
        acc[r] = s


@njit(cache=True, inline="always")
def _stage_sens(s_in, kp, kw, bm, out, ncol, dphi):
    """out = Jf @ s_in for the current slopes (rows 0..4 = rate rows of s_in, 5..9 = B (kp dp + kw dw)).

    B is tridiagonal (each body joins two neighbouring elements of the chain; see chain_matrices).
    """
    for c in range(ncol):
        for i in range(N_EL):
            out[i, c] = s_in[5 + i, c]
            dphi[i] = kp[i] * s_in[i, c] + kw[i] * s_in[5 + i, c]
        out[5, c] = bm[0, 0] * dphi[0] + bm[0, 1] * dphi[1]
        for r in range(1, N_EL - 1):
            out[5 + r, c] = bm[r, r - 1] * dphi[r - 1] + bm[r, r] * dphi[r] + bm[r, r + 1] * dphi[r + 1]
        out[9, c] = bm[4, 3] * dphi[3] + bm[4, 4] * dphi[4]


@njit(cache=True)
def element_constants(v):
    """Element constants in the order the stage kernel reads them (see _stage)."""
    el = np.empty(13)
    el[0], el[1], el[2], el[3] = v[P_B1], v[P_B2], v[P_C12], v[P_C34]
    el[4], el[5], el[6], el[7] = v[P_KA1], v[P_CA1], v[P_KA2], v[P_CA2]
    el[8], el[9], el[10], el[11], el[12] = v[P_KC], v[P_CC], v[P_EXP_A], v[P_EXP_B], v[P_EXP_C]
    return el


@njit(cache=True)
def chain_period(y, tab, j_start, n_steps, h, omega_m1, omega_m2, a0, bm, v, sens, ncol):
    """Advance the reduced state y in place by n_steps RK4 steps at constant speed.

    tab: excitation table (rows at half steps, wrapping), j_start: first step's
    index into it; omega_m1, omega_m2 (rad/s) scale the stored STE rates.
    sens (10, >= ncol): the sensitivity dy/dy0 of the first ncol columns is
    propagated in place (pass the identity to get the Jacobian of the map;
    ncol = 0 skips it). Returns 0, or -(1 + i) if step i blew up (non-finite
    or beyond the bounds of v); y then holds the state after that step.
    """
    el = element_constants(v)
    law = v[P_LAW]
    bound1 = v[P_BOUND1]
    bound2 = v[P_BOUND2]
    bound_w = v[P_BOUND_WINDUP]
    n = N_REDUCED
    m = tab.shape[0]
    steps_in_table = m // 2
    j = j_start % steps_in_table
    y2 = np.empty(n)
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    acc = np.empty(N_EL)
    kp = np.empty(N_EL)
    kw = np.empty(N_EL)
    phi = np.empty(N_EL)
    dphi = np.empty(N_EL)
    s2 = np.empty((n, max(ncol, 1)))
    d1 = np.empty((n, max(ncol, 1)))
    d2 = np.empty((n, max(ncol, 1)))
    d3 = np.empty((n, max(ncol, 1)))
    d4 = np.empty((n, max(ncol, 1)))
    hh = 0.5 * h
    h6 = h / 6.0
    for i in range(n_steps):
        j0 = 2 * j
        j2 = j0 + 2
        if j2 == m:
            j2 = 0
        # stage 1
        _stage(y, tab[j0, X_K1], tab[j0, X_E1], tab[j0, X_DE1] * omega_m1,
               tab[j0, X_K2], tab[j0, X_E2], tab[j0, X_DE2] * omega_m2, a0, bm, el, law, acc, kp, kw, phi)
        for r in range(N_EL):
            k1[r] = y[5 + r]
            k1[5 + r] = acc[r]
        if ncol > 0:
            _stage_sens(sens, kp, kw, bm, d1, ncol, dphi)
        # stage 2
        for r in range(n):
            y2[r] = y[r] + hh * k1[r]
        j1 = j0 + 1
        _stage(y2, tab[j1, X_K1], tab[j1, X_E1], tab[j1, X_DE1] * omega_m1,
               tab[j1, X_K2], tab[j1, X_E2], tab[j1, X_DE2] * omega_m2, a0, bm, el, law, acc, kp, kw, phi)
        for r in range(N_EL):
            k2[r] = y2[5 + r]
            k2[5 + r] = acc[r]
        if ncol > 0:
            for r in range(n):
                for c in range(ncol):
                    s2[r, c] = sens[r, c] + hh * d1[r, c]
            _stage_sens(s2, kp, kw, bm, d2, ncol, dphi)
        # stage 3
        for r in range(n):
            y2[r] = y[r] + hh * k2[r]
        _stage(y2, tab[j1, X_K1], tab[j1, X_E1], tab[j1, X_DE1] * omega_m1,
               tab[j1, X_K2], tab[j1, X_E2], tab[j1, X_DE2] * omega_m2, a0, bm, el, law, acc, kp, kw, phi)
        for r in range(N_EL):
            k3[r] = y2[5 + r]
            k3[5 + r] = acc[r]
        if ncol > 0:
            for r in range(n):
                for c in range(ncol):
                    s2[r, c] = sens[r, c] + hh * d2[r, c]
            _stage_sens(s2, kp, kw, bm, d3, ncol, dphi)
        # stage 4
        for r in range(n):
            y2[r] = y[r] + h * k3[r]
        _stage(y2, tab[j2, X_K1], tab[j2, X_E1], tab[j2, X_DE1] * omega_m1,
               tab[j2, X_K2], tab[j2, X_E2], tab[j2, X_DE2] * omega_m2, a0, bm, el, law, acc, kp, kw, phi)
        for r in range(N_EL):
            k4[r] = y2[5 + r]
            k4[5 + r] = acc[r]
        if ncol > 0:
            for r in range(n):
                for c in range(ncol):
                    s2[r, c] = sens[r, c] + h * d3[r, c]
            _stage_sens(s2, kp, kw, bm, d4, ncol, dphi)
            for r in range(n):
                for c in range(ncol):
                    sens[r, c] += h6 * (d1[r, c] + 2.0 * d2[r, c] + 2.0 * d3[r, c] + d4[r, c])
        for r in range(n):
            y[r] += h6 * (k1[r] + 2.0 * k2[r] + 2.0 * k3[r] + k4[r])
        # blow-up check (as the sweep kernels: mesh deflection bounds, windup bound, finiteness)
        ok = abs(y[E_U12] - tab[j2, X_E1]) <= bound1 and abs(y[E_U34] - tab[j2, X_E2]) <= bound2
        ok = ok and y[E_D] <= bound_w
        if not ok:
            return -(1 + i)
        for r in range(n):
            if not math.isfinite(y[r]):
                return -(1 + i)
        j += 1
        if j == steps_in_table:
            j = 0
    return 0


# ---- single-degree-of-freedom backlash oscillator (validation) ----
#
#     x'' + 2 zeta x' + f(x; b) = F_m + F_a cos(Omega tau)        (dimensionless, tau = omega_n t)
#
# with f the dead zone of MODEL.md. The state is (x, x'); one period 2 pi / Omega
# is n_steps RK4 steps; the forcing is evaluated at the stage times.

@njit(cache=True)
def oscillator_period(y, n_steps, omega, zeta, b, f_mean, f_amp, sens, ncol):
    """Advance (x, x') in place over one forcing period; sens (2, ncol) propagated as in :func:`chain_period`."""
    h = 2.0 * math.pi / (omega * n_steps)
    hh = 0.5 * h
    h6 = h / 6.0
    c = 2.0 * zeta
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
            if st == 0:
                tx, tv, ts = x, xd, t0
            elif st == 3:
                tx, tv, ts = x + h * kk[2], xd + h * kv[2], t0 + h
            else:
                tx, tv, ts = x + hh * kk[st - 1], xd + hh * kv[st - 1], t0 + hh
            kk[st] = tv
            kv[st] = f_mean + f_amp * math.cos(omega * ts) - c * tv - backlash(tx, b)
            slope = 1.0 if abs(tx) > b else 0.0
            for col in range(ncol):
                if st == 0:
                    ax, av = s_x[col], s_v[col]
                elif st == 3:
                    ax, av = s_x[col] + h * dk[2, 0, col], s_v[col] + h * dk[2, 1, col]
                else:
                    ax, av = s_x[col] + hh * dk[st - 1, 0, col], s_v[col] + hh * dk[st - 1, 1, col]
                dk[st, 0, col] = av
                dk[st, 1, col] = -c * av - slope * ax
        y[0] = x + h6 * (kk[0] + 2.0 * kk[1] + 2.0 * kk[2] + kk[3])
        y[1] = xd + h6 * (kv[0] + 2.0 * kv[1] + 2.0 * kv[2] + kv[3])
        for col in range(ncol):
            sens[0, col] = s_x[col] + h6 * (dk[0, 0, col] + 2.0 * dk[1, 0, col] + 2.0 * dk[2, 0, col] + dk[3, 0, col])
            sens[1, col] = s_v[col] + h6 * (dk[0, 1, col] + 2.0 * dk[1, 1, col] + 2.0 * dk[2, 1, col] + dk[3, 1, col])
        if not (math.isfinite(y[0]) and math.isfinite(y[1])):
            return -(1 + i)
    return 0


@njit(cache=True)
def chain_segments(ys, tab, steps_per_segment, h, omega_m1, omega_m2, a0, bm, v, sens, ncol):
    """Advance every row ys[k] in place over its own segment of the orbit (multiple shooting).

    Segment k starts at step k * steps_per_segment of the orbit; sens[k] (10 x >= ncol) is propagated as
    in :func:`chain_period`. Returns 0, or -(1 + i) if step i of the orbit blew up.
    """
    for k in range(ys.shape[0]):
        code = chain_period(ys[k], tab, k * steps_per_segment, steps_per_segment, h, omega_m1, omega_m2,
                            a0, bm, v, sens[k], ncol)
        if code < 0:
            return code - k * steps_per_segment
    return 0
