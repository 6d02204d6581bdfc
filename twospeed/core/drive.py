"""Torque-driven runs (the FMU): the variable-speed use of the one compiled loop of :mod:`twospeed.core.kernels`.

The angles are absolute (rad): the rigid-body rotation is free, the speed
follows the torques, and the mesh phases come from the rotation angles at
every RK4 stage (see :mod:`twospeed.core.excitation`: the constant-speed sweeps
and these runs differ only in how the excitation phases are produced). Under
the sprag clutch law the loop ratchets the clutch spring's zero
v[P_WINDUP_REF] after every step that ends overrunning.

:func:`communication_step` is the compiled communication step of the FMU:
it backs up the state for :func:`roll_back`, takes a fixed number of RK4
steps, accumulates the statistics of every step's end
(:mod:`twospeed.core.statistics`) and writes every output of the step into the
window array the FMU's getReal reads: the instantaneous values of the end
state, the window's summary (:func:`twospeed.core.statistics.summarize`, the
rule of the sweep metrics), speeds and angles. Its inputs come in groups
(:class:`DriveModel`: what it reads of a parameter set, kept by the caller, so a
call spends no trigonometry on the mesh constants; :class:`DriveBuffers`: what it
writes besides the window). :func:`advance` is the same step for tests and
benchmarks. Tests compare them with the plain-Python oracle for every clutch
law (tests/fmu/test_drive.py).
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from ..model.dofs import E_CLUTCH, E_MESH12, E_MESH34, N_BODIES, N_STATES, TH1, TH4, W1, W4
from ..model.equations import P_I1, P_I4, P_RB1, P_RB2, P_RB3, P_RB4, P_WINDUP_REF, P_Z1
from .chain import _to_relative, clutch_state
from .excitation import N_EXC, _angle_excitation
from .kernels import VARIABLE_SPEED_LOOP
from .model_constants import _mesh_row, clutch_exponents, mesh_array, model_constants
from .statistics import _NO_RECORD, S_SIZE, _added, _sample, _store_statistics, summarize

__all__ = [
    "BACKUP_SIZE",
    "C_SIZE",
    "O_SIZE",
    "S_SIZE",
    "DriveBuffers",
    "DriveModel",
    "advance",
    "communication_step",
    "drive_buffers",
    "drive_model",
    "drive_outputs",
    "effective_inertia_kgm2",
    "mean_speed_rad_s",
    "mean_speed_weights",
    "rigid_speeds",
    "roll_back",
    "speed_ratios",
]

# ---- instantaneous outputs (``instant``) of a state ----
(
    O_F12, O_F34, O_DTE12, O_DTE34, O_WINDUP, O_TC, O_ENGAGED, O_LOSS12, O_LOSS34,
    O_SIZE,
) = range(10)

# ---- the outputs of a communication step (``window``) ----
(
    C_F12, C_F34, C_DTE12, C_DTE34, C_WINDUP, C_TC,
    C_F12_MAX, C_F12_MIN, C_F34_MAX, C_F34_MIN,
    C_DTE12_RMS, C_DTE12_MEAN, C_DTE34_RMS, C_DTE34_MEAN, C_WINDUP_RMS, C_WINDUP_MEAN,
    C_LOSS_FRACTION12, C_LOSS_FRACTION34, C_OVERRUN_FRACTION,
    C_OMEGA1, C_OMEGA4, C_THETA1, C_THETA4, C_MESH_FREQUENCY12, C_OMEGA_RIGID, C_STEP_SIZE,
    C_BACK_FRACTION12, C_BACK_FRACTION34,
    C_ENGAGED, C_LOSS12, C_LOSS34, C_STEPS,
    C_SIZE,
) = range(33)
"""Layout of the window: forces N, DTEs m, windup rad, torque N m, fractions 1, speeds and mesh frequency rad/s,
angles rad, the internal step s; then flags 1.0/0.0 (three) and the number of internal steps. The real-valued
outputs are ``window[:C_ENGAGED]``."""

#: Length of the backup of a communication step: the state, then the clutch spring's zero v[P_WINDUP_REF].
BACKUP_SIZE = N_STATES + 1


class DriveModel(NamedTuple):
    """What a communication step reads of one parameter set, kept by the caller (:func:`drive_model`)."""

    vector: np.ndarray
    """The packed model (pack); the sprag law ratchets its clutch zero, so it belongs to one instance."""
    mesh: np.ndarray
    """:func:`twospeed.core.model_constants.mesh_array` of vector."""
    speed_weights: np.ndarray
    """:func:`mean_speed_weights` of vector (1)."""
    clutch_exponents: tuple[float, float, float] | None
    """:func:`twospeed.core.model_constants.clutch_exponents` of vector."""


class DriveBuffers(NamedTuple):
    """What a communication step writes besides its window (:func:`drive_buffers`)."""

    backup: np.ndarray
    """BACKUP_SIZE: the state and the clutch zero before the step, for :func:`roll_back`."""
    statistics: np.ndarray
    """S_SIZE: the statistics of the step's samples (twospeed.core.statistics)."""
    instant: np.ndarray
    """O_SIZE: the instantaneous outputs of the end state."""


def drive_model(v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[float, float, float] | None]:
    """The :class:`DriveModel` of the packed vector v (v itself, not a copy), as the plain tuple the kernel takes."""
    return tuple(DriveModel(v, mesh_array(v), mean_speed_weights(v), clutch_exponents(v)))


def drive_buffers() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Fresh :class:`DriveBuffers`, as the plain tuple the kernel takes."""
    return tuple(DriveBuffers(np.zeros(BACKUP_SIZE), np.zeros(S_SIZE), np.zeros(O_SIZE)))


@njit(cache=True)
def drive_outputs(x, v, mesh, out):
    """Write mesh forces (N), DTEs (m), windup (rad), clutch torque (N m) and flags (1.0/0.0) of x into out.

    mesh is :func:`twospeed.core.model_constants.mesh_array` of v. Returns the statistics of x as a window of
    one sample (the tuple of :mod:`twospeed.core.statistics`), from the same values as out.
    """
    c = model_constants(v, 0.0, 0.0)
    wref = v[P_WINDUP_REF]
    p, w = _to_relative(x, wref, c)
    sample = _sample(p, w, _angle_excitation(p, w, wref, c, _mesh_row(mesh, 0), _mesh_row(mesh, 1)), c)
    f12, f34, loss12, loss34, _, _, _ = sample
    tc, engaged = clutch_state(p[E_CLUTCH], w[E_CLUTCH], v)
    out[O_F12] = f12
    out[O_F34] = f34
    out[O_DTE12] = p[E_MESH12]
    out[O_DTE34] = p[E_MESH34]
    out[O_WINDUP] = p[E_CLUTCH]
    out[O_TC] = tc
    out[O_ENGAGED] = 1.0 if engaged else 0.0
    out[O_LOSS12] = 1.0 if loss12 else 0.0
    out[O_LOSS34] = 1.0 if loss34 else 0.0
    return _added(_NO_RECORD, p, sample, True)


@njit(cache=True)
def communication_step(x, torques, window, model, buffers, h_s, n_steps):
    """One communication step of the FMU, in one compiled call: n_steps RK4 steps of h_s (s) from x, in place.

    torques = (T_D, T_L) in N m (an array); model and buffers are :func:`drive_model` and
    :func:`drive_buffers`. buffers' backup first receives x and v[P_WINDUP_REF], for :func:`roll_back`;
    window (C_SIZE) receives the instantaneous outputs of the end state, the summary of the n_steps step
    ends (max/min forces, RMS and mean of DTEs and windup, the fractions of steps with contact loss,
    back-flank contact and overrun), the speeds and angles of gears 1 and 4, the pair-12 mesh frequency, the
    rigid-body speed, h_s and n_steps. n_steps = 0 takes no step and gives the outputs of x as a window of
    one sample. Returns 0, or -(1 + i) if step i blew up (non-finite state or a bound of v exceeded): x then
    holds the state right after that step, the statistics the steps before it, and window is left unchanged.
    """
    v, mesh, weights, exponents = model
    backup, stats, out = buffers
    for i in range(N_STATES):
        backup[i] = x[i]
    backup[N_STATES] = v[P_WINDUP_REF]
    if n_steps > 0:
        stats[:] = 0.0
        no_table = (np.empty((0, N_EXC)), 0, 0.0, 0.0)  # the phases follow the angles
        code = VARIABLE_SPEED_LOOP(x, v, mesh, (torques[0], torques[1]), (h_s, 0, n_steps), no_table,
                                   (stats, np.empty((0, N_STATES))), exponents)
        if code < 0:
            return code
    one_sample = drive_outputs(x, v, mesh, out)
    if n_steps == 0:
        _store_statistics(stats, 0, 1, one_sample)
    s = summarize(stats)
    window[C_F12] = out[O_F12]
    window[C_F34] = out[O_F34]
    window[C_DTE12] = out[O_DTE12]
    window[C_DTE34] = out[O_DTE34]
    window[C_WINDUP] = out[O_WINDUP]
    window[C_TC] = out[O_TC]
    window[C_ENGAGED] = out[O_ENGAGED]
    window[C_LOSS12] = out[O_LOSS12]
    window[C_LOSS34] = out[O_LOSS34]
    window[C_F12_MAX] = s.max_force12_N
    window[C_F12_MIN] = s.min_force12_N
    window[C_F34_MAX] = s.max_force34_N
    window[C_F34_MIN] = s.min_force34_N
    window[C_DTE12_RMS] = s.rms_dte12_m
    window[C_DTE12_MEAN] = s.mean_dte12_m
    window[C_DTE34_RMS] = s.rms_dte34_m
    window[C_DTE34_MEAN] = s.mean_dte34_m
    window[C_WINDUP_RMS] = s.rms_windup_rad
    window[C_WINDUP_MEAN] = s.mean_windup_rad
    window[C_LOSS_FRACTION12] = s.contact_loss12
    window[C_LOSS_FRACTION34] = s.contact_loss34
    window[C_BACK_FRACTION12] = s.back_contact12
    window[C_BACK_FRACTION34] = s.back_contact34
    window[C_OVERRUN_FRACTION] = s.overrun
    window[C_OMEGA1] = x[W1]
    window[C_OMEGA4] = x[W4]
    window[C_THETA1] = x[TH1]
    window[C_THETA4] = x[TH4]
    window[C_MESH_FREQUENCY12] = v[P_Z1] * x[W1]
    omega = weights[0] * x[N_BODIES]  # in the order of mean_speed_rad_s
    for i in range(1, N_BODIES):
        omega += weights[i] * x[N_BODIES + i]
    window[C_OMEGA_RIGID] = omega
    window[C_STEP_SIZE] = h_s
    window[C_STEPS] = n_steps
    return 0


def advance(x: np.ndarray, v: np.ndarray, torques: tuple[float, float], *, h_s: float, n_steps: int,
            statistics: np.ndarray, instant: np.ndarray) -> int:
    """n_steps >= 1 RK4 steps of size h_s (s) from the absolute state x at torques (T_D, T_L in N m), in place.

    Under the sprag clutch law, v[P_WINDUP_REF] (the zero of the clutch
    spring, rad) is ratcheted down after every step in which the clutch
    overruns: v is then part of the state and must belong to one instance.
    statistics (S_SIZE) is reset and accumulates the end of every step;
    instant (O_SIZE) receives the instantaneous outputs after the last step.
    Returns 0, or -(1 + i) if step i blew up; x then holds the state right
    after that step, statistics the steps before it, and instant is left
    unchanged. :func:`communication_step` for callers that keep nothing
    between calls (tests, benchmarks).
    """
    buffers = (np.zeros(BACKUP_SIZE), statistics, instant)
    return communication_step(x, np.array(torques, dtype=float), np.zeros(C_SIZE), drive_model(v), buffers, h_s,
                              n_steps)


def roll_back(x: np.ndarray, model: tuple, buffers: tuple) -> None:
    """Restore the state x and the clutch spring's zero of the model's vector to the buffers' backup, taken by
    the last communication step."""
    backup = DriveBuffers(*buffers).backup
    x[:] = backup[:N_STATES]
    DriveModel(*model).vector[P_WINDUP_REF] = backup[N_STATES]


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
