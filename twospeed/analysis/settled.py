"""Metrics of the settled response at a sweep point, beside the sweep protocol's transient-limited ones.

The sweep protocol (``docs/model.md``) records 50 mesh periods after a 100-period
transient. The clutch mode of the standard set (about 66 Hz, damping ratio
0.0022) decays over about a second, far longer than that transient, so the
protocol's oscillating windup - and near jumps ODTE2 and Kv2 - still carry the
leftover of the previous point's free vibration. Here each point's end state is
taken on to the next start of the excitation period (both mesh phases 0) and

1. **periodic points**: when its Poincare point nearly repeats after k = 1, 2
   or 4 excitation periods, Newton on the period map
   (:func:`twospeed.analysis.continuation.solve_orbit`) gives the periodic orbit; it is
   used when it is stable and within ``newton_distance`` of the end state (the
   orbit the response is settling to, not another one). Its metrics are those
   of k whole excitation periods of the orbit;
2. otherwise the response is integrated on, whole excitation periods, until the
   Poincare point repeats to ``repeat_tol`` (at most ``max_periods``), and the
   metrics are recorded over the repeating k periods;
3. a response that does not repeat is **non-periodic**: it is integrated for
   ``band_windows`` further windows of ``band_window_periods`` excitation
   periods; the settled value is the mean over the windows and the band its
   smallest and largest window value.

Columns (added to a sweep row): ``settled_<metric>`` and
``settled_<metric>_min`` / ``_max`` for every metric of :data:`SETTLED_METRICS`
(min = max = value at periodic points), ``settled_period_multiple`` (k; 0 =
non-periodic) and ``settled_method`` (:data:`SETTLED_METHOD_CODE`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .continuation import ContinuationSettings, ShootingError, TransmissionProblem, solve_orbit, to_reduced
from .point_runner import Carry

if TYPE_CHECKING:
    from .point_runner import StepGrid

__all__ = ["SETTLED_METRICS", "SETTLED_METHOD_CODE", "SettledSettings", "Settler", "settled_columns"]

SETTLED_METRICS: tuple[str, ...] = (
    "rms_dte1_um", "odte1_um", "kv1", "contact_loss1",
    "rms_dte2_um", "odte2_um", "kv2", "contact_loss2",
    "rms_windup_mrad", "osc_windup_mrad", "overrun",
)
"""Metrics given on the settled response (the published interface's metrics)."""

SETTLED_METHOD_CODE: dict[str, int] = {"newton": 1, "integrated": 2, "non_periodic": 3}
"""``settled_method`` column: 1 periodic orbit by Newton, 2 integrated until the section repeats, 3 band."""


@dataclass(frozen=True)
class SettledSettings:
    """When a point counts as periodic, how long it is integrated otherwise, and the band windows."""

    newton_below: float = 0.05
    """Newton is tried when max |P^k(y) - y| / scale of the end state is below this for some k."""
    newton_distance: float = 0.1
    """The Newton orbit is used when |y* - y| <= this times |y*| (scaled norm): the orbit being settled to."""
    repeat_tol: float = 1e-6
    """The integrated response repeats when max |P^k(y) - y| / scale falls below this."""
    max_periods: int = 400
    """Excitation periods integrated, checking repetition, before a point counts as non-periodic."""
    check_every: int = 10
    """Excitation periods between two repetition checks."""
    multiples: tuple[int, ...] = (1, 2, 4)
    max_newton_attempts: int = 3
    """Newton tries per point: in a chaotic band the section comes close to repeating again and again."""
    band_windows: int = 8
    band_window_periods: int = 4

    def __post_init__(self) -> None:
        for name in ("newton_below", "newton_distance", "repeat_tol"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} = {value} is out of range; allowed: finite and > 0")
        for name in ("max_periods", "check_every", "band_windows", "band_window_periods", "max_newton_attempts"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} = {getattr(self, name)} is out of range; allowed: >= 1")
        if not self.multiples or any(k < 1 for k in self.multiples):
            raise ValueError(f"multiples = {self.multiples} is out of range; allowed: non-empty, each >= 1")


def settled_columns() -> list[str]:
    """The column names :meth:`Settler.settle` adds, in order."""
    cols = ["settled_period_multiple", "settled_method"]
    for m in SETTLED_METRICS:
        cols += [f"settled_{m}", f"settled_{m}_min", f"settled_{m}_max"]
    return cols


class Settler:
    """Settled metrics at the points of one sweep (shares the sweep's step grid and excitation tables)."""

    def __init__(self, grid: StepGrid, settings: SettledSettings | None = None,
                 newton: ContinuationSettings | None = None):
        self.grid = grid
        self.s = SettledSettings() if settings is None else settings
        self.newton = ContinuationSettings() if newton is None else newton
        self.problem = TransmissionProblem(grid.params, settings=grid.settings)
        self.sigma = self.problem.scale()

    def _phase_zero(self, omega_h: float, carry: Carry) -> np.ndarray:
        """The reduced state at the next start of the excitation period after the carry (carry untouched)."""
        ahead = Carry(state=carry.state.copy(), period_index=carry.period_index)
        self.grid.at(omega_h).to_common_boundary(ahead)
        return to_reduced(ahead.state, self.grid.vector)

    def _residuals(self, y: np.ndarray, omega_h: float) -> tuple[dict[int, float], np.ndarray]:
        """max |P^k(y) - y| / scale for each multiple, and P^kmax(y)."""
        key = self.problem.grid_key(omega_h)
        images = [y]
        for _ in range(max(self.s.multiples)):
            images.append(self.problem.evaluate(images[-1], omega_h, key, False)[0])
        return {k: float(np.max(np.abs(images[k] - y) / self.sigma)) for k in self.s.multiples}, images[-1]

    def _newton(self, y: np.ndarray, omega_h: float) -> tuple[int, dict[str, float]] | None:
        """(k, metrics) of the stable orbit near y by Newton on the k-period map, shortest k first; or None."""
        for k in sorted(self.s.multiples):
            try:
                pt = solve_orbit(self.problem.with_multiple(k), y, omega_h, settings=self.newton, metrics=False)
            except ShootingError:
                continue
            size = float(np.linalg.norm(pt.y / self.sigma))
            if pt.stable and float(np.linalg.norm((pt.y - y) / self.sigma)) <= self.s.newton_distance * size:
                return k, self.problem.with_multiple(k).metrics(pt.y, omega_h, pt.key)
        return None

    def _record(self, y: np.ndarray, omega_h: float, periods: int) -> dict[str, float]:
        """Metrics over ``periods`` excitation periods from the phase-0 reduced state y."""
        return self.problem.with_multiple(periods).metrics(y, omega_h, self.problem.grid_key(omega_h))

    def _advance(self, y: np.ndarray, omega_h: float, periods: int) -> np.ndarray:
        key = self.problem.grid_key(omega_h)
        for _ in range(periods):
            y = self.problem.evaluate(y, omega_h, key, False)[0]
        return y

    def settle(self, omega_h: float, carry: Carry) -> dict[str, float]:
        """The settled columns for the point whose sweep integration ended in ``carry`` (not modified)."""
        s = self.s
        y = self._phase_zero(omega_h, carry)
        periods = attempts = 0
        while periods < s.max_periods:
            residuals, _ = self._residuals(y, omega_h)
            hits = [k for k in sorted(s.multiples) if residuals[k] < s.repeat_tol]
            if hits:
                return _columns(hits[0], "integrated", [self._record(y, omega_h, hits[0])])
            if attempts < s.max_newton_attempts and min(residuals.values()) < s.newton_below:
                attempts += 1  # at the end state first, then as the transient comes closer
                solved = self._newton(y, omega_h)
                if solved is not None:
                    return _columns(solved[0], "newton", [solved[1]])
            y = self._advance(y, omega_h, s.check_every)
            periods += s.check_every + max(s.multiples)
        windows = []
        for _ in range(s.band_windows):
            windows.append(self._record(y, omega_h, s.band_window_periods))
            y = self._advance(y, omega_h, s.band_window_periods)
        return _columns(0, "non_periodic", windows)


def _columns(multiple: int, method: str, windows: list[dict[str, float]]) -> dict[str, float]:
    row: dict[str, float] = {"settled_period_multiple": float(multiple),
                             "settled_method": float(SETTLED_METHOD_CODE[method])}
    for m in SETTLED_METRICS:
        values = np.array([w[m] for w in windows])
        row[f"settled_{m}"] = float(values.mean())
        row[f"settled_{m}_min"] = float(values.min())
        row[f"settled_{m}_max"] = float(values.max())
    return row

