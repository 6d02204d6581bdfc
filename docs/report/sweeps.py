"""The standard sweeps with the periodicity of every point, and their jumps by the library's detector (used by
several sections)."""

from __future__ import annotations

import pandas as pd

from twospeed import Parameters, SweepSettings
from twospeed.analysis.frequency_response import sweep_states
from twospeed.analysis.jumps import sweep_jumps

from .common import P

_STATES: dict[tuple, pd.DataFrame] = {}
"""The sweeps of this run, keyed by (id of the parameter set, direction, settings)."""


def sweep_table(p: Parameters, direction: str, settings: SweepSettings | None = None) -> pd.DataFrame:
    """A sweep (exactly twospeed.analysis.sweep) with the periodicity of every end state: period_multiple 1, 2, 4
    or 0 (none of them), computed once per (parameter set, direction, settings) in a run."""
    key = (id(p), direction, settings)
    if key not in _STATES:
        sts = sweep_states(p, direction, settings=settings)
        df = pd.DataFrame([s.row for s in sts])
        df["period_multiple"] = [s.period_multiple or 0 for s in sts]
        df["periodicity_residual"] = [s.periodicity_residual for s in sts]
        _STATES[key] = df
    return _STATES[key]


def standard_sweeps() -> tuple[pd.DataFrame, pd.DataFrame]:
    """The standard set's up and down sweeps (:func:`sweep_table`)."""
    return sweep_table(P, "up"), sweep_table(P, "down")


def jumps(df: pd.DataFrame) -> list[tuple[float, float, str, float]]:
    """Jumps of a sweep (in run order) in ODTE1 or Kv1, by the library's one jump detector
    (:func:`twospeed.analysis.jumps.sweep_jumps`): (omega_h before, after, metric, relative change) per jump."""
    return [(j.omega_h_before, j.omega_h_after, j.metric, round(j.relative_change, 4))
            for j in sweep_jumps(df, ("odte1_um", "kv1"))]
