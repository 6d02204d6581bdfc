"""Sweep-point metrics of docs/model.md section 8 from the kernels' statistics: the one table row of every sweep.

DTE = R_ba th_a - R_bb th_b (reported in um); RMS DTE; ODTE = RMS of the DTE
minus its mean; dynamic load factor Kv = max(F_mesh) / F_static; clutch
windup RMS and oscillating RMS (mrad); fractions of the recorded samples with
contact loss (|q| <= b), back-flank contact (q < -b) and the clutch
overrunning (disengaged under the chosen clutch law). The values come from
:func:`twospeed.core.statistics.summarize`, the rule the FMU's window outputs
follow too; a sweep driven through the FMU merges those outputs back into
statistics (:func:`merge_window`), so library and FMU sweep tables have the
same columns from the same arithmetic.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..model.parameters import Parameters
from .statistics import (
    S_BACK12,
    S_BACK34,
    S_COUNT,
    S_LOSS12,
    S_LOSS34,
    S_MAX_F12,
    S_MAX_F34,
    S_MIN_F12,
    S_MIN_F34,
    S_OVERRUN,
    S_SQ_DTE12,
    S_SQ_DTE34,
    S_SQ_WINDUP,
    S_SUM_DTE12,
    S_SUM_DTE34,
    S_SUM_WINDUP,
    Summary,
    new_statistics,
    summarize,
)

__all__ = ["METRIC_COLUMNS", "WINDOW_FIELDS", "merge_window", "new_statistics", "point_metrics"]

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


def point_metrics(stats: np.ndarray, p: Parameters, omega_h: float) -> dict[str, float]:
    """The metrics of one sweep point from its accumulated statistics (columns :data:`METRIC_COLUMNS`)."""
    if stats[S_COUNT] <= 0:
        raise ValueError("no recorded samples: n_record must be > 0")
    s = summarize(stats)
    f1, f2 = p.derived.static_force_N
    return {
        "omega_h": omega_h,
        "rms_dte1_um": s.rms_dte12_m * 1e6,
        "odte1_um": s.osc_dte12_m * 1e6,
        "kv1": s.max_force12_N / f1,
        "contact_loss1": s.contact_loss12,
        "rms_dte2_um": s.rms_dte34_m * 1e6,
        "odte2_um": s.osc_dte34_m * 1e6,
        "kv2": s.max_force34_N / f2,
        "contact_loss2": s.contact_loss34,
        "rms_windup_mrad": s.rms_windup_rad * 1e3,
        "osc_windup_mrad": s.osc_windup_rad * 1e3,
        "overrun": s.overrun,
        "mean_dte1_um": s.mean_dte12_m * 1e6,
        "mean_dte2_um": s.mean_dte34_m * 1e6,
        "mean_windup_mrad": s.mean_windup_rad * 1e3,
        "min_force1_N": s.min_force12_N,
        "max_force1_N": s.max_force12_N,
        "min_force2_N": s.min_force34_N,
        "max_force2_N": s.max_force34_N,
        "back_contact1": s.back_contact12,
        "back_contact2": s.back_contact34,
    }


#: The :class:`~twospeed.core.statistics.Summary` fields a window reports (the FMU's window outputs): all but
#: the oscillating RMS, which follows from RMS and mean.
WINDOW_FIELDS: tuple[str, ...] = tuple(f for f in Summary._fields if not f.startswith("osc_"))

#: Summary field of a window -> (statistic it sums, times the window's samples; the sum of squares for an RMS).
_SUMMED = {
    "rms_dte12_m": S_SQ_DTE12, "mean_dte12_m": S_SUM_DTE12, "rms_dte34_m": S_SQ_DTE34, "mean_dte34_m": S_SUM_DTE34,
    "rms_windup_rad": S_SQ_WINDUP, "mean_windup_rad": S_SUM_WINDUP,
    "contact_loss12": S_LOSS12, "contact_loss34": S_LOSS34, "back_contact12": S_BACK12, "back_contact34": S_BACK34,
    "overrun": S_OVERRUN,
}
_EXTREMES = {"max_force12_N": (S_MAX_F12, max), "min_force12_N": (S_MIN_F12, min),
             "max_force34_N": (S_MAX_F34, max), "min_force34_N": (S_MIN_F34, min)}
assert set(_SUMMED) | set(_EXTREMES) == set(WINDOW_FIELDS)


def merge_window(stats: np.ndarray, window: Mapping[str, float], samples: float) -> None:
    """Add a window of ``samples`` samples, given by its summary values (:data:`WINDOW_FIELDS`), to stats.

    The sums are kept unshifted (shift 0): sum of x = samples * mean, sum of x^2 = samples * RMS^2, counts =
    samples * fraction; so :func:`point_metrics` of the merged statistics reports the windows together.
    """
    first = stats[S_COUNT] == 0.0
    stats[S_COUNT] += samples
    for field, slot in _SUMMED.items():
        value = window[field]
        stats[slot] += samples * (value * value if field.startswith("rms_") else value)
    for field, (slot, pick) in _EXTREMES.items():
        stats[slot] = window[field] if first else pick(stats[slot], window[field])
