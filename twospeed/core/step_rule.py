"""The step rule of docs/model.md: an integer number of RK4 steps per pair-12 mesh period, shared by every driver.

The constant-speed sweeps run n = max(64, ceil(32 w_max / omega_m1)) steps
per mesh period (:func:`steps_per_mesh_period`); the torque-driven FMU steps
the same rule at its current speed (:func:`step_size_s`).
"""

from __future__ import annotations

import math

__all__ = ["STEP_RULE_ROUNDING", "steps_per_mesh_period", "step_size_s"]

STEP_RULE_ROUNDING = 1e-9
"""Subtracted before the ceiling of the step rule, so that a ratio that is an integer up to round-off stays it."""


def steps_per_mesh_period(omega_m1_rad_s: float, w_max_rad_s: float, *, min_steps: int = 64,
                          steps_per_wmax_period: float = 32.0) -> int:
    """The step rule of docs/model.md: n = max(min_steps, ceil(steps_per_wmax_period * w_max / omega_m1)).

    omega_m1_rad_s: pair-12 mesh frequency (rad/s, > 0); w_max_rad_s: highest natural frequency (rad/s).
    """
    if not (math.isfinite(omega_m1_rad_s) and omega_m1_rad_s > 0.0):
        raise ValueError(f"omega_m1_rad_s = {omega_m1_rad_s} is out of range; allowed: finite and > 0")
    return max(min_steps, math.ceil(steps_per_wmax_period * w_max_rad_s / omega_m1_rad_s - STEP_RULE_ROUNDING))


def step_size_s(omega_m1: float, w_max: float, *, min_steps: int = 64, steps_per_wmax: float = 32.0) -> float:
    """The RK4 step of docs/model.md (s) at mesh frequency omega_m1 (rad/s): 2 pi / (n omega_m1).

    n = max(64, ceil(32 w_max / omega_m1)); at low speed the rule tends to
    2 pi / (32 w_max), which caps it (also at omega_m1 = 0).
    """
    omega_m1 = abs(omega_m1)
    cap = 2.0 * math.pi / (steps_per_wmax * w_max)
    if not omega_m1 > 0.0 or not math.isfinite(omega_m1):
        return cap
    n = steps_per_mesh_period(omega_m1, w_max, min_steps=min_steps, steps_per_wmax_period=steps_per_wmax)
    return min(2.0 * math.pi / (n * omega_m1), cap)
