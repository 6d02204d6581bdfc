"""The one jump detector: where a sweep curve leaves its branch, found from the curve alone.

A sweep (docs/model.md section 7) is a sequence of settled points; where the
branch it follows ends at a fold or loses stability, the next point lands on
another branch and the metric steps by far more than the curve's slope would
give. A step d_i = y_{i+1} - y_i of the curve, in run order, is a **jump** when
it exceeds ``min_rel`` of the value and either

- it is more than ``factor`` times both neighbouring steps (a step out of
  line with a smooth curve), or
- it runs against both neighbouring steps and is larger than both (the curve
  turns back: a steep approach to a fold followed by the landing, where the
  approach itself may be steep).

The first and the last step of a curve have one neighbour only and are never
jumps: detect on the whole sweep and select a range afterwards
(:func:`jumps_in`). The claims table (:mod:`twospeed.analysis.claims`) and the
report's comparison of jumps with bifurcations use this rule and nothing else.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["JUMP_FACTOR", "JUMP_MIN_REL", "Jump", "find_jumps", "jumps_in", "branch_segments", "sweep_jumps"]

JUMP_FACTOR = 3.0
"""A step out of line with the curve is larger than this many times both neighbouring steps."""
JUMP_MIN_REL = 0.005
"""A jump changes the metric by more than this fraction of its value (0.5 %: above the step, transient and record
window effects at periodic points, docs/validation.md section 7)."""


@dataclass(frozen=True)
class Jump:
    """One jump of a sweep curve, in run order."""

    omega_h_before: float
    omega_h_after: float
    relative_change: float
    """(value after - value before) / value before."""
    metric: str = ""

    def text(self) -> str:
        return f"{self.omega_h_before:.2f}->{self.omega_h_after:.2f} ({self.relative_change:+.0%})"


def find_jumps(omega_h: Sequence[float], values: Sequence[float], *, factor: float = JUMP_FACTOR,
               min_rel: float = JUMP_MIN_REL, metric: str = "") -> list[Jump]:
    """The jumps of one sweep curve given in run order (omega_h rising for an up sweep, falling for a down sweep)."""
    x = np.asarray(omega_h, float)
    y = np.asarray(values, float)
    if x.shape != y.shape:
        raise ValueError(f"omega_h has {x.size} points and values {y.size}; they must match")
    d = np.diff(y)
    out = []
    for i in range(1, len(d) - 1):
        size, before, after = abs(d[i]), abs(d[i - 1]), abs(d[i + 1])
        if not size > min_rel * abs(y[i]):
            continue
        out_of_line = size > factor * max(before, after)
        turns_back = np.sign(d[i]) != np.sign(d[i - 1]) and np.sign(d[i]) != np.sign(d[i + 1]) \
            and size > max(before, after)
        if out_of_line or turns_back:
            out.append(Jump(float(x[i]), float(x[i + 1]), float(d[i] / y[i]), metric))
    return out


def jumps_in(jumps: Sequence[Jump], omega_h: tuple[float, float]) -> list[Jump]:
    """The jumps whose two points both lie in the closed range omega_h (lo, hi)."""
    lo, hi = min(omega_h) - 1e-9, max(omega_h) + 1e-9
    return [j for j in jumps if lo <= j.omega_h_before <= hi and lo <= j.omega_h_after <= hi]


def branch_segments(omega_h: Sequence[float], jumps: Sequence[Jump]) -> list[np.ndarray]:
    """Index arrays of the stretches of a curve between its jumps (the points of one branch each), in run order.

    The curve may be in run order or in rising omega_h: each jump cuts between its two points. Jumps whose points
    are not both points of the curve are ignored."""
    x = np.asarray(omega_h, float)
    cuts = set()
    for j in jumps:
        at = [np.flatnonzero(np.abs(x - w) < 1e-9) for w in (j.omega_h_before, j.omega_h_after)]
        if all(len(a) for a in at):
            cuts.add(int(max(at[0][0], at[1][0])))
    cuts = sorted(cuts)
    return [s for s in np.split(np.arange(len(x)), cuts) if len(s)]


def sweep_jumps(frame: pd.DataFrame, metrics: Sequence[str], *, factor: float = JUMP_FACTOR,
                min_rel: float = JUMP_MIN_REL) -> list[Jump]:
    """The jumps of one sweep table (rows in run order) in any of several metrics, one per step, in run order.

    A step that jumps in more than one metric is listed once, with the first metric of ``metrics`` it jumps in.
    """
    x = frame["omega_h"].to_numpy()
    seen: dict[float, Jump] = {}
    for metric in metrics:
        for j in find_jumps(x, frame[metric].to_numpy(), factor=factor, min_rel=min_rel, metric=metric):
            seen.setdefault(j.omega_h_before, j)
    rising = len(x) < 2 or x[0] < x[-1]
    return sorted(seen.values(), key=lambda j: j.omega_h_before if rising else -j.omega_h_before)
