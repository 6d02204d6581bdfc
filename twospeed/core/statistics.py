"""The running statistics of the recorded steps and their summary: the one rule behind every metric.

The loop accumulates, at the end of every recorded step (:func:`_recorded`; the
ensemble kernel of :mod:`twospeed.core.ensemble` adds the same, per member),
the DTEs u_12, u_34 (m) and the clutch windup (rad) as shifted sums (shift:
the first sample; sums of x - shift and (x - shift)^2, so a large mean does
not cancel the variance), the extreme mesh forces (N) and the counts of steps
with contact loss (|q| <= b), back-flank contact (q < -b) and the clutch
overrunning (disengaged under its law). :func:`summarize` turns them into the
values every table and output reports: RMS, oscillating RMS (the RMS of x
minus its mean) and mean, the force extremes, and the fractions. The library's
sweep metrics (:func:`twospeed.core.metrics.point_metrics`), the FMU's window
outputs (:func:`twospeed.core.drive.communication_step`) and the FMU-driven
sweep tables (the window outputs merged back into statistics,
:func:`twospeed.core.metrics.merge_window`) all come from these two functions.
A step's contribution is its sample (:func:`_sample`: mesh forces, contact and
clutch flags) added to the sums (:func:`_added`); the FMU's instantaneous
outputs read the same sample, and a window of no step adds it once
(:func:`twospeed.core.drive.drive_outputs`).

:func:`summarize` and :func:`rms_oscillating_mean` are plain Python functions
that the kernels compile into themselves (numba's ``register_jitable``, with
``fastmath=False``: no fused multiply-add, so compiled they round as they do
interpreted): a Python caller, such as the sweep metrics, runs them without
compiling anything, which keeps them out of the sweep's cold start.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numba import njit
from numba.extending import register_jitable

from ..model.dofs import E_CLUTCH, E_MESH12, E_MESH34
from ..model.laws import clutch_engaged, mesh_force
from .excitation import X_DE12, X_DE34, X_E12, X_E34, X_K12, X_K34
from .model_constants import M_B12, M_B34, M_C12, M_C34, M_ENGAGEMENT

__all__ = ["S_SIZE", "Summary", "new_statistics", "rms_oscillating_mean", "summarize"]

# ---- statistics accumulated over the recorded steps (in this order) ----
(
    S_COUNT,
    S_SHIFT_DTE12, S_SUM_DTE12, S_SQ_DTE12,
    S_SHIFT_DTE34, S_SUM_DTE34, S_SQ_DTE34,
    S_SHIFT_WINDUP, S_SUM_WINDUP, S_SQ_WINDUP,
    S_MAX_F12, S_MIN_F12, S_MAX_F34, S_MIN_F34,
    S_LOSS12, S_LOSS34, S_BACK12, S_BACK34, S_OVERRUN,
    S_SIZE,
) = range(20)


def new_statistics() -> np.ndarray:
    """An empty statistics accumulator (S_SIZE zeros) for the loops."""
    return np.zeros(S_SIZE)


#: Statistics before the first recorded step, as the tuple :func:`_recorded` updates.
_NO_RECORD = (0.0,) * S_SIZE
assert S_SIZE == 19, "_statistics_at spells out nineteen statistics"


@njit(cache=True)
def _statistics_at(stats, start, stride):
    """The statistics stored at stats[start + s * stride], s in the S_* order, as the tuple :func:`_recorded`
    updates (stats flat: stride 1 for one accumulator, the lane count for the ensemble's blocks).

    Not inlined by numba: it takes an array (LLVM inlines it, without the reference counting)."""
    return (stats[start], stats[start + stride], stats[start + 2 * stride], stats[start + 3 * stride],
            stats[start + 4 * stride], stats[start + 5 * stride], stats[start + 6 * stride],
            stats[start + 7 * stride], stats[start + 8 * stride], stats[start + 9 * stride],
            stats[start + 10 * stride], stats[start + 11 * stride], stats[start + 12 * stride],
            stats[start + 13 * stride], stats[start + 14 * stride], stats[start + 15 * stride],
            stats[start + 16 * stride], stats[start + 17 * stride], stats[start + 18 * stride])


@njit(cache=True)
def _store_statistics(stats, start, stride, acc):
    """Write the statistics tuple acc to stats[start + s * stride] (see :func:`_statistics_at`)."""
    (stats[start], stats[start + stride], stats[start + 2 * stride], stats[start + 3 * stride],
     stats[start + 4 * stride], stats[start + 5 * stride], stats[start + 6 * stride],
     stats[start + 7 * stride], stats[start + 8 * stride], stats[start + 9 * stride],
     stats[start + 10 * stride], stats[start + 11 * stride], stats[start + 12 * stride],
     stats[start + 13 * stride], stats[start + 14 * stride], stats[start + 15 * stride],
     stats[start + 16 * stride], stats[start + 17 * stride], stats[start + 18 * stride]) = acc


@njit(cache=True, inline="always")
def _sample(p, w, ex, c):
    """What the state (p, w) at excitation ex adds to the statistics besides its DTEs and windup (p): the mesh
    forces f12, f34 (N), contact loss (|q| <= b) and back-flank contact (q < -b) of each mesh, and whether the
    clutch is engaged under its law. The FMU's instantaneous outputs read the same (drive.drive_outputs)."""
    b12 = c[M_B12]
    b34 = c[M_B34]
    q12 = p[E_MESH12] - ex[X_E12]
    q34 = p[E_MESH34] - ex[X_E34]
    f12, _, _ = mesh_force(q12, w[E_MESH12] - ex[X_DE12], ex[X_K12], b12, c[M_C12])
    f34, _, _ = mesh_force(q34, w[E_MESH34] - ex[X_DE34], ex[X_K34], b34, c[M_C34])
    return (f12, f34, abs(q12) <= b12, abs(q34) <= b34, q12 < -b12, q34 < -b34,
            clutch_engaged(p[E_CLUTCH], w[E_CLUTCH], c[M_ENGAGEMENT]))


@njit(cache=True, fastmath={"contract"})
def _added(acc, p, sample, on):
    """The statistics tuple acc (S_* order) with the state of positions p and :func:`_sample` sample added when on.

    DTEs and windup are accumulated as sums and squares shifted by their first
    recorded value (no cancellation over long records), the mesh forces (N) by
    their extremes, contact loss, back-flank contact and overrunning (clutch
    disengaged) as counts. on False returns acc unchanged (an ensemble member
    that blew up), by selects, not a branch, so that a loop over members still
    vectorises. Added to :data:`_NO_RECORD` (a window of one sample) it rounds
    nothing: the differences from the first value are 0.
    """
    f12, f34, loss12, loss34, back12, back34, engaged = sample
    dte12 = p[E_MESH12]
    dte34 = p[E_MESH34]
    windup = p[E_CLUTCH]
    first = acc[S_COUNT] == 0.0
    start = on and first
    sh12 = dte12 if start else acc[S_SHIFT_DTE12]
    sh34 = dte34 if start else acc[S_SHIFT_DTE34]
    shw = windup if start else acc[S_SHIFT_WINDUP]
    a12 = dte12 - sh12 if on else 0.0
    a34 = dte34 - sh34 if on else 0.0
    aw = windup - shw if on else 0.0
    return (
        acc[S_COUNT] + (1.0 if on else 0.0),
        sh12, acc[S_SUM_DTE12] + a12, acc[S_SQ_DTE12] + a12 * a12,
        sh34, acc[S_SUM_DTE34] + a34, acc[S_SQ_DTE34] + a34 * a34,
        shw, acc[S_SUM_WINDUP] + aw, acc[S_SQ_WINDUP] + aw * aw,
        f12 if on and (first or f12 > acc[S_MAX_F12]) else acc[S_MAX_F12],
        f12 if on and (first or f12 < acc[S_MIN_F12]) else acc[S_MIN_F12],
        f34 if on and (first or f34 > acc[S_MAX_F34]) else acc[S_MAX_F34],
        f34 if on and (first or f34 < acc[S_MIN_F34]) else acc[S_MIN_F34],
        acc[S_LOSS12] + (1.0 if on and loss12 else 0.0),
        acc[S_LOSS34] + (1.0 if on and loss34 else 0.0),
        acc[S_BACK12] + (1.0 if on and back12 else 0.0),
        acc[S_BACK34] + (1.0 if on and back34 else 0.0),
        acc[S_OVERRUN] + (1.0 if on and not engaged else 0.0),
    )


@njit(cache=True, fastmath={"contract"})
def _recorded(acc, p, w, ex, c, on):
    """The statistics tuple acc with the step ending at (p, w) and excitation ex added when on (:func:`_added`).

    Compiled on its own with the loops' flags (LLVM inlines it into them), not
    inlined by numba, which re-translated it, the mesh forces and the clutch
    law at each call site: the FMU kernel's cold compile took 1.06-1.18x
    414d090's that way (benchmarks/README.md).
    """
    return _added(acc, p, _sample(p, w, ex, c), on)


class Summary(NamedTuple):
    """The summary of a window of samples (:func:`summarize`): DTEs in m, windup in rad, forces in N,
    fractions of the samples in 1."""

    rms_dte12_m: float
    osc_dte12_m: float
    mean_dte12_m: float
    rms_dte34_m: float
    osc_dte34_m: float
    mean_dte34_m: float
    rms_windup_rad: float
    osc_windup_rad: float
    mean_windup_rad: float
    max_force12_N: float
    min_force12_N: float
    max_force34_N: float
    min_force34_N: float
    contact_loss12: float
    contact_loss34: float
    back_contact12: float
    back_contact34: float
    overrun: float


@register_jitable(fastmath=False)
def rms_oscillating_mean(count, shift, total, squares):
    """(RMS, oscillating RMS, mean) of count samples given as shifted sums: sum(x - shift), sum((x - shift)^2)."""
    mean_shifted = total / count
    variance = max(squares / count - mean_shifted * mean_shifted, 0.0)
    mean = shift + mean_shifted
    return math.sqrt(variance + mean * mean), math.sqrt(variance), mean


@register_jitable(fastmath=False)
def summarize(stats):
    """The :class:`Summary` of accumulated statistics (S_COUNT > 0)."""
    n = stats[S_COUNT]
    rms12, osc12, mean12 = rms_oscillating_mean(n, stats[S_SHIFT_DTE12], stats[S_SUM_DTE12], stats[S_SQ_DTE12])
    rms34, osc34, mean34 = rms_oscillating_mean(n, stats[S_SHIFT_DTE34], stats[S_SUM_DTE34], stats[S_SQ_DTE34])
    rmsw, oscw, meanw = rms_oscillating_mean(n, stats[S_SHIFT_WINDUP], stats[S_SUM_WINDUP], stats[S_SQ_WINDUP])
    return Summary(rms12, osc12, mean12, rms34, osc34, mean34, rmsw, oscw, meanw,
                   stats[S_MAX_F12], stats[S_MIN_F12], stats[S_MAX_F34], stats[S_MIN_F34],
                   stats[S_LOSS12] / n, stats[S_LOSS34] / n, stats[S_BACK12] / n, stats[S_BACK34] / n,
                   stats[S_OVERRUN] / n)
