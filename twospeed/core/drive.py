"""Torque-driven runs (the FMU): the variable-speed use of the one compiled loop of :mod:`twospeed.core.kernels`.

The angles are absolute (rad): the rigid-body rotation is free, the speed
follows the torques, and the mesh phases come from the rotation angles at
every RK4 stage (see :mod:`twospeed.core.kernels`: the constant-speed sweeps and
these runs differ only in how the excitation phases are produced). Under the
sprag clutch law the loop ratchets the clutch spring's zero v[P_WINDUP_REF]
after every step that ends overrunning.

:func:`advance` takes a fixed number of RK4 steps, accumulates window
statistics of every step's end (the sweep metrics of docs/model.md over one
communication step, in the layout S_* of :mod:`twospeed.core.kernels`) and writes
the instantaneous outputs after the last step; :func:`communication_step`
does the same and computes every output of the FMU's communication step in
the same compiled call, into the array the FMU's getReal reads, after backing
up the state for :func:`roll_back`. A caller that steps one parameter set
repeatedly keeps its mesh constants (:func:`mesh_array`), so a call spends no
trigonometry on them. Tests compare them with the plain-Python oracle for
every clutch law (tests/fmu/test_drive.py).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..model.dofs import E_CLUTCH, E_MESH12, E_MESH34, N_BODIES, N_STATES, TH1, TH4, W1, W4
from ..model.equations import P_B1, P_B2, P_C12, P_C34, P_I1, P_I4, P_RB1, P_RB2, P_RB3, P_RB4, P_WINDUP_REF, P_Z1
from ..model.laws import mesh_force
from .kernels import (
    S_COUNT,
    S_LOSS1,
    S_LOSS2,
    S_MAX_F1,
    S_MAX_F2,
    S_MIN_F1,
    S_MIN_F2,
    S_OVERRUN,
    S_SHIFT_DTE1,
    S_SHIFT_DTE2,
    S_SHIFT_WINDUP,
    S_SIZE,
    S_SQ_DTE1,
    S_SQ_DTE2,
    S_SQ_WINDUP,
    S_SUM_DTE1,
    S_SUM_DTE2,
    S_SUM_WINDUP,
    X_DE1,
    X_DE2,
    X_E1,
    X_E2,
    X_K1,
    X_K2,
    _angle_excitation,
    _integrate,
    _mesh_row,
    _to_relative,
    clutch_specialization,
    clutch_state,
    mesh_array,
    model_constants,
)

__all__ = [
    "BACKUP_SIZE",
    "C_SIZE",
    "O_SIZE",
    "S_SIZE",
    "advance",
    "clutch_specialization",
    "communication_step",
    "drive_outputs",
    "effective_inertia_kgm2",
    "mesh_array",
    "mean_speed_rad_s",
    "mean_speed_weights",
    "rigid_speeds",
    "roll_back",
    "speed_ratios",
]

# ---- instantaneous outputs (``out``) after the last step ----
(
    O_F1, O_F2, O_DTE1, O_DTE2, O_WINDUP, O_TC, O_ENGAGED, O_LOSS1, O_LOSS2,
    O_SIZE,
) = range(10)


@njit(cache=True)
def drive_outputs(x, v, mesh, out):
    """Write mesh forces (N), DTEs (m), windup (rad), clutch torque (N m) and flags (1.0/0.0) of x into out.

    mesh is :func:`twospeed.core.kernels.mesh_array` of v.
    """
    c = model_constants(v, 0.0, 0.0)
    wref = v[P_WINDUP_REF]
    p, w = _to_relative(x, wref, c)
    ex = _angle_excitation(p, w, wref, c, _mesh_row(mesh, 0), _mesh_row(mesh, 1))
    q12 = p[E_MESH12] - ex[X_E1]
    q34 = p[E_MESH34] - ex[X_E2]
    f12, _, _ = mesh_force(q12, w[E_MESH12] - ex[X_DE1], ex[X_K1], v[P_B1], v[P_C12])
    f34, _, _ = mesh_force(q34, w[E_MESH34] - ex[X_DE2], ex[X_K2], v[P_B2], v[P_C34])
    tc, engaged = clutch_state(p[E_CLUTCH], w[E_CLUTCH], v)
    out[O_F1] = f12
    out[O_F2] = f34
    out[O_DTE1] = p[E_MESH12]
    out[O_DTE2] = p[E_MESH34]
    out[O_WINDUP] = p[E_CLUTCH]
    out[O_TC] = tc
    out[O_ENGAGED] = 1.0 if engaged else 0.0
    out[O_LOSS1] = 1.0 if abs(q12) <= v[P_B1] else 0.0
    out[O_LOSS2] = 1.0 if abs(q34) <= v[P_B2] else 0.0


@njit(cache=True)
def _advance(x, h, n_steps, torque_drive, torque_load, v, mesh, acc, out, general):
    """:func:`advance` with the mesh constants of v and the clutch specialisation general (see
    :func:`clutch_specialization`)."""
    acc[:] = 0.0
    code = _integrate(x, v, mesh, torque_drive, torque_load, h, 0, n_steps, acc, np.empty((0, N_STATES)),
                      np.empty((0, 6)), 0, 0.0, 0.0, True, general)
    if code < 0:
        return code
    if n_steps > 0:
        drive_outputs(x, v, mesh, out)
    return 0


def advance(x, h, n_steps, torque_drive, torque_load, v, acc, out):
    """n_steps RK4 steps of size h (s) from the absolute state x, in place.

    Under the sprag clutch law, v[P_WINDUP_REF] (the zero of the clutch
    spring, rad) is ratcheted down after every step in which the clutch
    overruns: v is then part of the state and must belong to one instance.

    acc (S_SIZE) is reset and accumulates the end of every step; out (O_SIZE)
    receives the instantaneous outputs after the last step. Returns 0, or
    -(1 + i) if step i blew up (non-finite state or a bound of v exceeded); x
    then holds the state right after that step, acc the steps before it, and
    out is left unchanged.

    A plain-Python dispatcher: it compiles (or loads) only the specialisation
    of the clutch law of v (see :func:`clutch_specialization`); a caller that
    steps the same parameters repeatedly calls :func:`communication_step`
    with :func:`mesh_array` kept.
    """
    return _advance(x, h, n_steps, torque_drive, torque_load, v, mesh_array(v), acc, out, clutch_specialization(v))


# ---- one communication step of the FMU: advance plus every output, in one compiled call ----
(
    C_F1, C_F2, C_DTE1, C_DTE2, C_WINDUP, C_TC,
    C_F1_MAX, C_F1_MIN, C_F2_MAX, C_F2_MIN,
    C_DTE1_RMS, C_DTE1_MEAN, C_DTE2_RMS, C_DTE2_MEAN, C_WINDUP_RMS, C_WINDUP_MEAN,
    C_LOSS_FRACTION1, C_LOSS_FRACTION2, C_OVERRUN_FRACTION,
    C_OMEGA1, C_OMEGA4, C_THETA1, C_THETA4, C_MESH_FREQUENCY1, C_OMEGA_RIGID, C_STEP_SIZE,
    C_ENGAGED, C_LOSS1, C_LOSS2, C_STEPS,
    C_SIZE,
) = range(31)
"""Layout of the outputs of :func:`communication_step` (``window``): forces N, DTEs m, windup rad, torque N m,
fractions 1, speeds and mesh frequency rad/s, angles rad, the internal step s; then flags 1.0/0.0 (three) and
the number of internal steps. The real-valued outputs are ``window[:C_ENGAGED]``."""

#: Length of the backup of :func:`communication_step`: the state, then the clutch spring's zero v[P_WINDUP_REF].
BACKUP_SIZE = N_STATES + 1


@njit(cache=True, inline="always")
def _rms_mean(count, shift, total, squares):
    """(RMS, mean) of samples given as shifted sums: :func:`twospeed.core.metrics.rms_and_oscillating`."""
    mean_shifted = total / count
    variance = max(squares / count - mean_shifted * mean_shifted, 0.0)
    mean = shift + mean_shifted
    return math.sqrt(variance + mean * mean), mean


@njit(cache=True)
def communication_step(x, backup, h, n_steps, torques, v, mesh, acc, out, weights, window, general):
    """:func:`advance` (mesh from :func:`mesh_array`, general from :func:`clutch_specialization`) at the torques
    (T_D, T_L in N m), with the outputs of the window into window: one compiled call per communication step.

    backup (BACKUP_SIZE) first receives x and v[P_WINDUP_REF], for
    :func:`roll_back` after a blow-up. window (C_SIZE) receives the
    instantaneous outputs of the end state, the statistics of the n_steps
    step ends (max/min forces, RMS and mean of DTEs and windup, fractions of
    steps with contact loss and overrun), the speeds and angles of gears 1
    and 4, the pair-12 mesh frequency, the rigid-body speed (weights:
    :func:`mean_speed_weights`), h and n_steps. n_steps = 0 takes no step and
    gives the outputs of x as a window of one sample. Returns the code of
    advance; on blow-up window is left unchanged.
    """
    for i in range(N_STATES):
        backup[i] = x[i]
    backup[N_STATES] = v[P_WINDUP_REF]
    if n_steps > 0:
        code = _advance(x, h, n_steps, torques[0], torques[1], v, mesh, acc, out, general)
        if code < 0:
            return code
        count = acc[S_COUNT]
        window[C_F1_MAX] = acc[S_MAX_F1]
        window[C_F1_MIN] = acc[S_MIN_F1]
        window[C_F2_MAX] = acc[S_MAX_F2]
        window[C_F2_MIN] = acc[S_MIN_F2]
        window[C_DTE1_RMS], window[C_DTE1_MEAN] = _rms_mean(count, acc[S_SHIFT_DTE1], acc[S_SUM_DTE1], acc[S_SQ_DTE1])
        window[C_DTE2_RMS], window[C_DTE2_MEAN] = _rms_mean(count, acc[S_SHIFT_DTE2], acc[S_SUM_DTE2], acc[S_SQ_DTE2])
        window[C_WINDUP_RMS], window[C_WINDUP_MEAN] = _rms_mean(count, acc[S_SHIFT_WINDUP], acc[S_SUM_WINDUP],
                                                                acc[S_SQ_WINDUP])
        window[C_LOSS_FRACTION1] = acc[S_LOSS1] / count
        window[C_LOSS_FRACTION2] = acc[S_LOSS2] / count
        window[C_OVERRUN_FRACTION] = acc[S_OVERRUN] / count
    else:
        code = 0
        drive_outputs(x, v, mesh, out)
        window[C_F1_MAX] = window[C_F1_MIN] = out[O_F1]
        window[C_F2_MAX] = window[C_F2_MIN] = out[O_F2]
        window[C_DTE1_RMS], window[C_DTE1_MEAN] = abs(out[O_DTE1]), out[O_DTE1]
        window[C_DTE2_RMS], window[C_DTE2_MEAN] = abs(out[O_DTE2]), out[O_DTE2]
        window[C_WINDUP_RMS], window[C_WINDUP_MEAN] = abs(out[O_WINDUP]), out[O_WINDUP]
        window[C_LOSS_FRACTION1] = out[O_LOSS1]
        window[C_LOSS_FRACTION2] = out[O_LOSS2]
        window[C_OVERRUN_FRACTION] = 1.0 - out[O_ENGAGED]
    window[C_F1] = out[O_F1]
    window[C_F2] = out[O_F2]
    window[C_DTE1] = out[O_DTE1]
    window[C_DTE2] = out[O_DTE2]
    window[C_WINDUP] = out[O_WINDUP]
    window[C_TC] = out[O_TC]
    window[C_ENGAGED] = out[O_ENGAGED]
    window[C_LOSS1] = out[O_LOSS1]
    window[C_LOSS2] = out[O_LOSS2]
    window[C_OMEGA1] = x[W1]
    window[C_OMEGA4] = x[W4]
    window[C_THETA1] = x[TH1]
    window[C_THETA4] = x[TH4]
    window[C_MESH_FREQUENCY1] = v[P_Z1] * x[W1]
    omega = weights[0] * x[N_BODIES]  # in the order of mean_speed_rad_s
    for i in range(1, N_BODIES):
        omega += weights[i] * x[N_BODIES + i]
    window[C_OMEGA_RIGID] = omega
    window[C_STEP_SIZE] = h
    window[C_STEPS] = n_steps
    return code


def roll_back(x: np.ndarray, backup: np.ndarray, v: np.ndarray) -> None:
    """Restore the state x and the clutch spring's zero v[P_WINDUP_REF] saved in backup by communication_step."""
    x[:] = backup[:N_STATES]
    v[P_WINDUP_REF] = backup[N_STATES]


# ---- rigid-body helpers (plain Python, called once per communication step) ----

def speed_ratios(v: np.ndarray) -> np.ndarray:
    """Rigid speed of each body per unit speed of gear 1 (1, z1/z2, z1/z2, z1/z2, z1/z2, z1 z3/(z2 z4))."""
    r2 = v[P_RB1] / v[P_RB2]
    r4 = r2 * v[P_RB3] / v[P_RB4]
    return np.array([1.0, r2, r2, r2, r2, r4])


def _inertias(v: np.ndarray) -> np.ndarray:
    return np.array(v[P_I1:P_I4 + 1])


def effective_inertia_kgm2(v: np.ndarray) -> float:
    """Inertia of the whole chain referred to gear 1, I_eff = sum I_i r_i^2 (kg m^2)."""
    r = speed_ratios(v)
    return float(np.sum(_inertias(v) * r * r))


def mean_speed_weights(v: np.ndarray) -> np.ndarray:
    """Weights w_i with mean speed = w . omega: the rigid-body (momentum) speed of gear 1.

    I_eff d(w . omega)/dt = T_D - r_4 T_L holds exactly, whatever the vibration.
    """
    r = speed_ratios(v)
    return _inertias(v) * r / effective_inertia_kgm2(v)


def mean_speed_rad_s(x: np.ndarray, weights: np.ndarray) -> float:
    """Rigid-body speed of gear 1 (rad/s) of the absolute state x (summed in body order, as communication_step)."""
    w = weights.tolist()
    s = x[N_BODIES:].tolist()
    total = w[0] * s[0]
    for i in range(1, N_BODIES):
        total += w[i] * s[i]
    return total


def rigid_speeds(v: np.ndarray, omega_1: float) -> np.ndarray:
    """Speeds of the six bodies (rad/s) in rigid rotation at omega_1 (rad/s) of gear 1."""
    return speed_ratios(v) * omega_1
