"""The sweep procedure's settings (docs/model.md section 7): the omega_h grid, transient and record periods, step rule.

Every analysis that runs constant-speed points (sweeps, the settled response,
continuation, sections, attractors) is configured by one :class:`SweepSettings`;
it lives here, below all of them, so that none imports another's driver for it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

__all__ = ["Direction", "SweepSettings"]

Direction = Literal["up", "down"]



@dataclass(frozen=True)
class SweepSettings:
    """Sweep procedure of docs/model.md section 7; every default is its convention."""

    omega_h_start: float = 0.1
    omega_h_stop: float = 2.5
    omega_h_step: float = 0.01
    transient_periods: int = 100
    """Pair-12 mesh periods dropped at every point after the first."""
    first_transient_periods: int = 400
    record_periods: int = 50
    min_steps_per_period: int = 64
    steps_per_wmax_period: float = 32.0
    """n = max(min_steps_per_period, ceil(steps_per_wmax_period * w_max / omega_m1))."""
    step_refinement: int = 1
    """Multiplies n (2 = step halving), for convergence checks."""
    steps_per_period: int | None = None
    """Fixed n overriding the grid rule."""

    def __post_init__(self) -> None:
        for name in ("omega_h_start", "omega_h_stop", "omega_h_step", "steps_per_wmax_period"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} = {value} is out of range; allowed: finite and > 0")
        if self.omega_h_stop < self.omega_h_start:
            raise ValueError(
                f"omega_h_stop = {self.omega_h_stop} is out of range; allowed: >= omega_h_start = {self.omega_h_start}"
            )
        for name in ("transient_periods", "first_transient_periods"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} = {getattr(self, name)} is out of range; allowed: >= 0")
        for name in ("record_periods", "min_steps_per_period", "step_refinement"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} = {getattr(self, name)} is out of range; allowed: >= 1")
        if self.steps_per_period is not None and self.steps_per_period < 4:
            raise ValueError(f"steps_per_period = {self.steps_per_period} is out of range; allowed: >= 4 or None")

    def grid(self, direction: Direction = "up") -> np.ndarray:
        """The omega_h points of a sweep in the given direction (from integer counts, no accumulation)."""
        count = int(round((self.omega_h_stop - self.omega_h_start) / self.omega_h_step)) + 1
        points = np.round(self.omega_h_start + self.omega_h_step * np.arange(count), 12)
        return points if direction == "up" else points[::-1].copy()
