"""Settings of the attractor atlas: the sampled box, the settling budget, the classification tolerances."""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["AttractorSettings", "CONFIDENCE_LEVEL"]

CONFIDENCE_LEVEL = 0.95
"""Level of the basin-fraction intervals (Clopper-Pearson, exact binomial)."""


@dataclass(frozen=True)
class AttractorSettings:
    """How many starts, where they are drawn, how long each is integrated and how it is classified.

    Periods are excitation periods (the common period of both meshes: 16 pair-12 mesh periods for the
    standard set). Distances are max-norms of the reduced state divided by the problem's state scale.
    """

    states: int = 64
    """Starts sampled uniformly in the box (the basin fractions are shares of these)."""
    amplitude: float = 3.0
    """Half-width of the box in units of the state scale in each sampled coordinate (mesh deflections:
    max(static deflection, backlash half) = 50 um for the standard set, so +-150 um; rates: that times
    omega_n)."""
    seed: int = 20261216
    """Seed of the box samples; with the omega_h (and the plane's parameter) it fixes every start."""
    transient_periods: int = 32
    """Periods integrated before the first capture test: the fast modes (decay >= 150 1/s) settle, the
    drive-line mode (0.91 1/s on the standard set) does not and need not (the capture test predicts it)."""
    settle_decays: float = 6.0
    """Budget: a start not captured by a stable periodic orbit after this many decay times of the model's
    least damped linear mode is non-periodic (6.6 s simulated for the standard set's drive-line mode,
    1/0.91 s: 12,000 mesh periods at omega_h 1.1, 22,000 at 2.06; its transient is down to e^-6 then)."""
    max_periods: int = 4000
    """The budget in periods is at most this."""
    test_periods: int = 16
    """Horizon of the capture test: several periods of the drive-line mode (15 ms) at every omega_h."""
    capture_radius: float = 2.0
    """Largest scaled distance from an orbit at which the capture test is tried."""
    prediction_tol: float = 0.1
    """Capture: the deviation after test_periods matches the monodromy's prediction to this fraction of
    the initial deviation."""
    newton_checkpoints: int = 3
    """Newton is tried at the first this-many test points (after transient_periods, then 4x, 16x)."""
    newton_misses: int = 3
    """At one test point Newton stops after this many uncaptured starts in a row found no orbit that captures
    them; the others wait to be captured by the orbits found (most starts land on a few attractors)."""
    multiples: tuple[int, ...] = (1, 2, 3, 4)
    """Period multiples Newton tries, shortest first."""
    duplicate_tol: float = 1e-4
    """Two periodic orbits are one when a Poincare point of one lies this close to one of the other's."""
    near_tol: float = 0.02
    """A start still contracting after the budget (negative exponent) whose last window_periods / 2 Poincare
    points lie within this of a stable orbit settles on it (1 um of mesh deflection for the standard set)."""
    window_periods: int = 256
    """Poincare points kept of a non-periodic start after the budget: its cloud."""
    cloud_tol: float = 4.0
    """Two clouds are one attractor when their median nearest-neighbour distance is at most this many
    times the spacing within either cloud (its two halves compared)."""
    lyapunov_periods: int = 256
    """Periods the largest Lyapunov exponent is averaged over (after 32 of alignment)."""
    metric_periods: int = 256
    """Periods the metrics of a non-periodic attractor are recorded over (after the budget: settled). Kv is the
    largest mesh force of the record, so on a chaotic attractor it grows with the record's length: 5.38 at
    omega_h 1.14 over these 4,096 mesh periods, where shorter records of others read about 5.26."""
    basin_threshold: float = 0.01
    """Design chart: attractors with a basin fraction below this count only when a sweep or the start
    from rest reaches them."""

    def __post_init__(self) -> None:
        for name in ("states", "transient_periods", "max_periods", "test_periods", "newton_misses",
                     "window_periods", "lyapunov_periods", "metric_periods"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} = {getattr(self, name)} is out of range; allowed: >= 1")
        if self.newton_checkpoints < 0:
            raise ValueError(f"newton_checkpoints = {self.newton_checkpoints} is out of range; allowed: >= 0")
        if self.max_periods < self.transient_periods:
            raise ValueError(f"max_periods = {self.max_periods} is out of range; allowed: >= transient_periods "
                             f"= {self.transient_periods}")
        for name in ("amplitude", "capture_radius", "prediction_tol", "duplicate_tol", "cloud_tol", "settle_decays",
                     "near_tol"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} = {value} is out of range; allowed: finite and > 0")
        if not 0.0 <= self.basin_threshold < 1.0:
            raise ValueError(f"basin_threshold = {self.basin_threshold} is out of range; allowed: 0 <= t < 1")
        if not self.multiples or any(k < 1 for k in self.multiples) or list(self.multiples) != sorted(
                set(self.multiples)):
            raise ValueError(f"multiples = {self.multiples} is out of range; allowed: increasing, each >= 1")
