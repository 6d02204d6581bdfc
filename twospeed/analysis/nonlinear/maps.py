"""Model-free tools for any map x -> f(x): the period of an orbit's samples, the largest Lyapunov exponent by
two-trajectory renormalization (Benettin) and the kind of response they imply
(see :mod:`twospeed.analysis.nonlinear`)."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

__all__ = ["Kind", "KINDS", "find_period", "decide_kind", "LyapunovEstimate", "Benettin", "largest_lyapunov_map",
           "MapClassification", "classify_map"]

Kind = Literal["periodic", "subharmonic", "quasi-periodic", "chaotic", "unresolved"]
KINDS: tuple[str, ...] = ("periodic", "subharmonic", "quasi-periodic", "chaotic", "unresolved")


def find_period(
    points: np.ndarray,
    max_period: int,
    tol: float,
    *,
    min_separation: float = 0.0,
) -> tuple[int | None, np.ndarray, np.ndarray]:
    """Smallest k <= max_period for which the points form k clusters of radius <= tol (Euclidean).

    points: (N, dim) section points in time order, N >= 2 max_period. Cluster r
    holds the points r, r + k, r + 2k, ...; its radius is the largest distance
    of a member from the cluster mean. For k >= 2 the cluster means must also
    be at least ``min_separation * tol`` apart. Returns (k or None,
    radius[k-1], separation[k-1]) for k = 1..max_period (separation of k = 1 is inf).
    """
    x = np.asarray(points, dtype=float)
    if x.ndim == 1:
        x = x[:, None]
    if not 1 <= max_period <= len(x) // 2:
        raise ValueError(f"max_period = {max_period} is out of range; allowed: 1 .. {len(x) // 2} for {len(x)} points")
    radius = np.empty(max_period)
    separation = np.full(max_period, np.inf)
    for k in range(1, max_period + 1):
        m = (len(x) // k) * k
        groups = x[len(x) - m:].reshape(-1, k, x.shape[1])  # the last m points, cluster r in column r
        means = groups.mean(axis=0)
        radius[k - 1] = float(np.sqrt(np.max(np.sum((groups - means) ** 2, axis=2))))
        if k > 1:
            gaps = means[:, None, :] - means[None, :, :]
            d = np.sqrt(np.sum(gaps**2, axis=2))
            separation[k - 1] = float(np.min(d[~np.eye(k, dtype=bool)]))
    ok = (radius <= tol) & ((separation >= min_separation * tol) | (np.arange(1, max_period + 1) == 1))
    hits = np.nonzero(ok)[0]
    return (int(hits[0]) + 1 if hits.size else None), radius, separation


def decide_kind(period: int | None, lyapunov: float, tol: float) -> Kind:
    """The kind of response from its section period (None = none found) and largest exponent (see module doc)."""
    if period is not None:
        return "periodic" if period == 1 else "subharmonic"
    if lyapunov > tol:
        return "chaotic"
    if lyapunov >= -tol:
        return "quasi-periodic"
    return "unresolved"


@dataclass(frozen=True)
class LyapunovEstimate:
    """Largest Lyapunov exponent from two-trajectory renormalization."""

    exponent_per_s: float
    """Per unit time (1/s, or per unit of the map's time step for a generic map)."""
    stderr_per_s: float
    """Standard error from 8 consecutive blocks of the averaging time (nan if fewer than 8 intervals)."""
    duration_s: float
    """Time the log growth was averaged over."""
    renormalizations: int
    """Renormalization intervals in that time."""
    separation: float
    max_log_growth: float
    """Largest log growth in one interval (a large value means the separation left the linear range)."""
    running: np.ndarray = field(repr=False, default_factory=lambda: np.empty(0))
    """Running estimate from the end of the alignment time, after each interval."""


class Benettin:
    """Accumulates the log growth of the separation per interval; the caller renormalizes."""

    def __init__(self, separation: float, align_time: float):
        self.separation = separation
        self.align_time = align_time
        self.elapsed = 0.0
        self._dt: list[float] = []
        self._log: list[float] = []

    def add(self, distance: float, dt: float) -> float:
        """Record the separation after an interval of length dt; returns the factor to scale it back by."""
        if not (math.isfinite(distance) and distance > 0.0):
            raise FloatingPointError(f"separation of the two trajectories = {distance}; cannot renormalize")
        self.elapsed += dt
        if self.elapsed > self.align_time + 1e-9 * dt:
            self._dt.append(dt)
            self._log.append(math.log(distance / self.separation))
        return self.separation / distance

    @property
    def time(self) -> float:
        """Time recorded after the alignment."""
        return float(sum(self._dt))

    def estimate(self, last_fraction: float = 1.0) -> LyapunovEstimate:
        """The exponent over the last fraction of the recorded time (1 = all of it)."""
        dt = np.array(self._dt)
        lg = np.array(self._log)
        if dt.size:
            keep = np.cumsum(dt[::-1])[::-1] <= last_fraction * dt.sum() * (1 + 1e-12)
            keep[-1] = True
            dt, lg = dt[keep], lg[keep]
        total = float(dt.sum())
        exponent = float(lg.sum()) / total if total > 0 else math.nan
        stderr = math.nan
        if dt.size >= 8:
            blocks = np.array_split(np.arange(dt.size), 8)
            rates = np.array([lg[b].sum() / dt[b].sum() for b in blocks])
            stderr = float(rates.std(ddof=1) / math.sqrt(len(rates)))
        running = np.cumsum(lg) / np.cumsum(dt) if dt.size else np.empty(0)
        return LyapunovEstimate(exponent, stderr, total, int(dt.size), self.separation,
                                float(lg.max()) if lg.size else math.nan, running)


def largest_lyapunov_map(
    f: Callable[[np.ndarray], np.ndarray],
    x0: np.ndarray,
    iterations: int,
    *,
    separation: float = 1e-8,
    align: int = 50,
    dt: float = 1.0,
    norm: Callable[[np.ndarray], float] | None = None,
    seed: int = 12345,
) -> LyapunovEstimate:
    """Largest Lyapunov exponent of the map x -> f(x) by two trajectories with renormalization.

    Iterates ``iterations`` times after ``align`` iterations of alignment; each
    iteration stands for dt units of time (exponent per unit time = per iteration / dt).
    """
    return _iterate_map(f, x0, iterations, separation=separation, align=align, dt=dt, norm=norm, seed=seed)[1]


def _iterate_map(f, x0, iterations, *, separation, align, dt, norm, seed):
    norm = norm or (lambda d: float(np.sqrt(np.dot(d, d))))
    x = np.array(x0, dtype=float).ravel()
    rng = np.random.default_rng(seed)
    direction = rng.standard_normal(x.size)
    y = x + separation * direction / norm(direction)
    bench = Benettin(separation, (align + 0.5) * dt)  # the first `align` intervals are not averaged
    samples = np.empty((iterations, x.size))
    for i in range(align + iterations):
        x = np.asarray(f(x), dtype=float).ravel()
        y = np.asarray(f(y), dtype=float).ravel()
        d = y - x
        y = x + d * bench.add(norm(d), dt)
        if i >= align:
            samples[i - align] = x
    return samples, bench.estimate()


@dataclass(frozen=True)
class MapClassification:
    """Period, kind and largest exponent of the orbit of a generic map."""

    kind: Kind
    period: int | None
    """In iterations of the map (None: none up to max_period)."""
    residual: float
    """Cluster radius at the period found (or the smallest of any period tested), over the RMS spread."""
    lyapunov: LyapunovEstimate
    samples: np.ndarray = field(repr=False)


def classify_map(
    f: Callable[[np.ndarray], np.ndarray],
    x0: np.ndarray,
    *,
    transient: int = 1000,
    iterations: int = 2000,
    max_period: int = 16,
    rel_tol: float = 1e-6,
    min_separation: float = 10.0,
    lyapunov_tol: float = 1e-3,
    separation: float = 1e-8,
    dt: float = 1.0,
    norm: Callable[[np.ndarray], float] | None = None,
    seed: int = 12345,
) -> MapClassification:
    """Classify the orbit of a map (e.g. a Poincare map) by the rules of the gearbox tools.

    Iterates ``transient`` times (also the alignment time of the exponent), then
    ``iterations`` times, samples every point, finds the smallest period up to
    max_period within rel_tol times the RMS spread of the samples (at least 1e-8
    times their RMS size, so a fixed point is found despite round-off), and decides
    the kind with the exponent per unit time (tolerance lyapunov_tol, same unit).
    Distances are Euclidean in the map's coordinates (norm only measures the separation).
    """
    if iterations < 2 * max_period:
        raise ValueError(f"iterations = {iterations} is out of range; allowed: >= 2 * max_period = {2 * max_period}")
    samples, lyap = _iterate_map(f, x0, iterations, separation=separation, align=transient, dt=dt, norm=norm,
                                 seed=seed)
    spread = samples - samples.mean(axis=0)
    size = float(np.sqrt(np.mean(np.sum(samples**2, axis=1))))
    amplitude = max(float(np.sqrt(np.mean(np.sum(spread**2, axis=1)))), 1e-8 * size, 1e-300)
    period, radius, _ = find_period(samples, max_period, rel_tol * amplitude, min_separation=min_separation)
    res = radius[period - 1] if period else float(radius.min())
    return MapClassification(decide_kind(period, lyap.exponent_per_s, lyapunov_tol), period,
                             res / amplitude, lyap, samples)
