"""Sweep-point metrics of docs/model.md section 8 from the kernels' running statistics.

DTE = R_ba th_a - R_bb th_b (reported in um); RMS DTE; ODTE = RMS of the DTE
minus its mean; dynamic load factor Kv = max(F_mesh) / F_static; clutch
windup RMS and oscillating RMS (mrad); fractions of the recorded samples with
contact loss (|q| <= b), back-flank contact (q < -b) and the clutch
overrunning (disengaged under the chosen clutch law).
"""

from __future__ import annotations

import math

import numpy as np

from ..model.parameters import Parameters
from . import kernels as K

__all__ = ["METRIC_COLUMNS", "new_statistics", "point_metrics", "rms_and_oscillating"]

#: Column names of a sweep table, in order (the first twelve are the published interface).
METRIC_COLUMNS: tuple[str, ...] = (
    "omega_h",
    "rms_dte1_um", "odte1_um", "kv1", "contact_loss1",
    "rms_dte2_um", "odte2_um", "kv2", "contact_loss2",
    "rms_windup_mrad", "osc_windup_mrad", "overrun",
    "mean_dte1_um", "mean_dte2_um", "mean_windup_mrad",
    "min_force1_N", "max_force1_N", "min_force2_N", "max_force2_N",
    "back_contact1", "back_contact2",
)


def new_statistics() -> np.ndarray:
    """An empty statistics accumulator for :func:`twospeed.core.kernels.integrate_point`."""
    return np.zeros(K.S_SIZE)


def rms_and_oscillating(count: float, shift: float, total: float, squares: float) -> tuple[float, float, float]:
    """(RMS, oscillating RMS, mean) of samples given as shifted sums: sum(x - shift), sum((x - shift)^2)."""
    mean_shifted = total / count
    variance = max(squares / count - mean_shifted**2, 0.0)
    mean = shift + mean_shifted
    return math.sqrt(variance + mean**2), math.sqrt(variance), mean


def point_metrics(stats: np.ndarray, p: Parameters, omega_h: float) -> dict[str, float]:
    """The metrics of one sweep point from its accumulated statistics."""
    n = stats[K.S_COUNT]
    if n <= 0:
        raise ValueError("no recorded samples: n_record must be > 0")
    f1, f2 = p.derived.static_force_N
    rms1, osc1, mean1 = rms_and_oscillating(n, stats[K.S_SHIFT_DTE1], stats[K.S_SUM_DTE1], stats[K.S_SQ_DTE1])
    rms2, osc2, mean2 = rms_and_oscillating(n, stats[K.S_SHIFT_DTE2], stats[K.S_SUM_DTE2], stats[K.S_SQ_DTE2])
    rmsw, oscw, meanw = rms_and_oscillating(
        n, stats[K.S_SHIFT_WINDUP], stats[K.S_SUM_WINDUP], stats[K.S_SQ_WINDUP]
    )
    return {
        "omega_h": omega_h,
        "rms_dte1_um": rms1 * 1e6,
        "odte1_um": osc1 * 1e6,
        "kv1": stats[K.S_MAX_F1] / f1,
        "contact_loss1": stats[K.S_LOSS1] / n,
        "rms_dte2_um": rms2 * 1e6,
        "odte2_um": osc2 * 1e6,
        "kv2": stats[K.S_MAX_F2] / f2,
        "contact_loss2": stats[K.S_LOSS2] / n,
        "rms_windup_mrad": rmsw * 1e3,
        "osc_windup_mrad": oscw * 1e3,
        "overrun": stats[K.S_OVERRUN] / n,
        "mean_dte1_um": mean1 * 1e6,
        "mean_dte2_um": mean2 * 1e6,
        "mean_windup_mrad": meanw * 1e3,
        "min_force1_N": stats[K.S_MIN_F1],
        "max_force1_N": stats[K.S_MAX_F1],
        "min_force2_N": stats[K.S_MIN_F2],
        "max_force2_N": stats[K.S_MAX_F2],
        "back_contact1": stats[K.S_BACK1] / n,
        "back_contact2": stats[K.S_BACK2] / n,
    }
