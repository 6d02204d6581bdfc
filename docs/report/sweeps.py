"""The standard sweeps with the periodicity of every point, and the report's jump detector (used by several
sections)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from twospeed import Parameters, SweepSettings
from twospeed.analysis.frequency_response import sweep_states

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


def jumps(df: pd.DataFrame, factor: float = 3.0, min_rel: float = 0.005) -> list[tuple[float, float, str, float]]:
    """Jumps of a sweep (in run order): a step of ODTE1 or Kv1 above min_rel of the value that is either more
    than factor times both neighbouring steps or against the direction of both.

    Returns (omega_h before, after, metric, relative change) per jump.
    """
    out = []
    x = df["omega_h"].to_numpy()
    for metric in ("odte1_um", "kv1"):
        y = df[metric].to_numpy()
        d = np.diff(y)
        for i in range(1, len(d) - 1):
            big = abs(d[i]) > factor * max(abs(d[i - 1]), abs(d[i + 1]))
            against = np.sign(d[i]) != np.sign(d[i - 1]) and np.sign(d[i]) != np.sign(d[i + 1])
            if (big or against) and abs(d[i]) > min_rel * abs(y[i]):
                out.append((float(x[i]), float(x[i + 1]), metric, round(float(d[i] / y[i]), 4)))
    merged: dict[tuple[float, float], tuple] = {}
    for j in out:
        merged.setdefault((j[0], j[1]), j)
    return sorted(merged.values(), key=lambda j: j[0] if x[0] < x[-1] else -j[0])
