"""Settings of the nonlinear tools: how long to integrate and how a response's period and kind are decided."""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["SectionSettings"]


@dataclass(frozen=True)
class SectionSettings:
    """How long to integrate and how to decide a response's period and kind; defaults used by every tool."""

    window_common_periods: int = 32
    """Common periods in one test window (its mesh section has q times as many samples)."""
    max_subharmonic: int = 8
    """Largest period tested, in common periods (the window must hold it twice)."""
    rel_tol: float = 1e-3
    """Cluster radius allowed, relative to the RMS oscillation of the response (energy norm)."""
    min_separation: float = 10.0
    """Cluster means of an accepted subharmonic lie at least this many tolerances apart (before the budget ends)."""
    max_settle_s: float = 30.0
    """Simulated time (s) after the transient within which the response must repeat, else non-periodic."""
    lyapunov_min_s: float = 1.0
    """Shortest simulated time (s) the exponent is averaged over: the second half of the time after the
    transient (so a decision takes at least twice this)."""
    lyapunov_align_s: float = 0.05
    """Time (s) the separation vector is given to align with the most unstable direction before averaging."""
    separation_m: float = 1e-10
    """Separation of the two trajectories (energy norm, m of pair-12 deflection)."""
    lyapunov_tol_per_s: float | None = None
    """|lambda| at or below this (1/s) counts as zero; None = half the least damped linear decay rate."""
    seed: int = 12345
    """Seed of the initial separation direction."""

    def __post_init__(self) -> None:
        for name in ("window_common_periods", "max_subharmonic"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} = {getattr(self, name)} is out of range; allowed: >= 1")
        if self.window_common_periods < 2 * self.max_subharmonic:
            raise ValueError(
                f"window_common_periods = {self.window_common_periods} is out of range; allowed: >= "
                f"2 * max_subharmonic = {2 * self.max_subharmonic}"
            )
        for name in ("rel_tol", "separation_m", "max_settle_s", "lyapunov_min_s", "min_separation"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} = {value} is out of range; allowed: finite and > 0")
        if not (math.isfinite(self.lyapunov_align_s) and self.lyapunov_align_s >= 0):
            raise ValueError(f"lyapunov_align_s = {self.lyapunov_align_s} is out of range; allowed: >= 0")
        if self.lyapunov_tol_per_s is not None and not self.lyapunov_tol_per_s > 0:
            raise ValueError(f"lyapunov_tol_per_s = {self.lyapunov_tol_per_s} is out of range; allowed: > 0 or None")
