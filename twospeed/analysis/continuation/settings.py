"""Settings of the pseudo-arclength continuation, with their validation."""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["ContinuationSettings"]


@dataclass(frozen=True)
class ContinuationSettings:
    """Pseudo-arclength procedure. Steps ds are in the weighted norm ds^2 = |dy/scale|^2 / dim + (dlam/L)^2.

    ``scale`` is the problem's state scale, dim the number of unknowns (all segment starts) and L its
    ``parameter_scale`` (1 for omega_h, the start value for other parameters), so steps are relative for
    parameters such as the clutch stiffness (1e8 N m/rad) or the backlash (5e-5 m)."""

    ds_initial: float = 0.01
    ds_min: float = 1e-5
    ds_max: float = 0.05
    dlam_max: float = 0.01
    """Largest change of the parameter per step, in units of parameter_scale (for omega_h: at least as fine
    as a 0.01 sweep)."""
    newton_tol: float = 1e-9
    """Convergence: max |P(y) - y| / scale below this."""
    max_newton: int = 12
    stagnation_ratio: float = 0.5
    """Newton gives up after three iterations in a row that do not cut the best residual by this factor."""
    target_newton: int = 4
    max_points: int = 4000
    locate_bifurcations: bool = True
    duplicate_event_tol: float = 1e-4
    """Events of one kind on one branch closer than this (relative to max(parameter_scale, |parameter|)) are
    one event."""
    bisection_steps: int = 10
    follow_period_doubling: bool = True
    max_multiple: int = 4
    """Largest period multiple followed after period doublings."""
    unit_tol: float = 1e-7
    """|mu| - 1 below this counts as on the unit circle (not unstable)."""
    corner_tol: float = 1e-6
    """A Newton iteration that stalls above newton_tol but below this is accepted, its orbit flagged non-smooth.

    The RK4 map is only piecewise smooth - and with the clutch damping switched off at d = 0 even
    discontinuous - where a stage point crosses a switching surface (backlash, clutch), so near such a
    crossing Newton can cycle at a residual of the size of the jump; 1e-6 of the static deflection is far
    below any metric's resolution."""
    hop_below: float = 0.0
    """When a failing step has been halved below this, hop past the corner (see ``hop_steps``); 0 = never.

    Off by default: on the standard set the corners where branches stop lead into grazing orbits whose
    multiplier grows without bound, so hopping doubled the cost without extending the coverage."""
    hop_steps: tuple[float, ...] = (1e-3, 3e-3, 1e-2)
    """Arclength steps tried, along the tangent and the secant, to pass a corner of the map."""
    stall_arclength: float = 2e-3
    """A branch whose last 30 orbits span less arclength than this is stopped (0 disables)."""
    max_turn_deg: float = 20.0
    """Largest angle between the tangents of consecutive orbits (weighted norm) where one of them is stable; a
    step that turns more is halved (down to turn_ds_min), so that the curve a sweep can follow is resolved where
    it bends (unstable orbits with huge multipliers bend everywhere in the state space; they are not refined)."""
    turn_ds_min: float = 1e-3
    locate_events: bool = True
    """Track each orbit's event signature and locate the switching events that appear or vanish along a branch
    (problems with ``switching`` samples only)."""
    event_solves: int = 3
    """Corrector solves that locate one switching event (regula falsi on its grazing test function along the
    arclength) in a step where a stable orbit ends, and every event when not ``interpolate_events``."""
    interpolate_events: bool = True
    """Place the other events by interpolating their test function linearly between the two orbits (no solve;
    an error of the order of the step squared), at the metrics of the nearer orbit."""
    event_reach: float = 2e-3
    """A +1 crossing whose multiplier jumps (a corner of the map) is named after a switching event of the same
    branch within this in the parameter before it (:func:`.nonsmooth.merge_with_stability`)."""
    switch_branches: bool = True
    """At a real multiplier passing +1 without a fold between a stable and an unstable orbit, follow the branch
    born there: from the critical eigenvector, or else from the attractor a perturbed unstable orbit settles on."""
    switch_depth: int = 3
    """Generations of branches born at +1 crossings that are followed: 1 follows those born on the branches
    continued from the start and the seeds, 2 also those born on these in turn, and so on. On the standard
    set's isola the orbit's 2-mesh-period pattern doubles to 4 mesh periods (generation 1, at 1.804 and 1.980),
    to 8 (generation 2, 1.821 and 1.957) and to 16 (generation 3, 1.828 and 1.947), whose orbits are stable up
    to the Neimark-Sacker point at 1.830 where the cascade goes on into chaos; each generation costs about as
    much as the ones before together."""
    escape_periods: int = 400
    """Periods a perturbed unstable orbit is integrated at most before it counts as settled nowhere."""
    fold_multiplier_tol: float = 0.1
    """A turning point is a ``fold`` when a real multiplier lies within this of +1 there; a turning point
    where the multiplier jumps across +1 (a corner of the piecewise-smooth map) is a ``nonsmooth_fold``."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.hop_below) and self.hop_below >= 0):
            raise ValueError(f"hop_below = {self.hop_below} is out of range; allowed: finite and >= 0")
        for name in ("ds_initial", "ds_min", "ds_max", "dlam_max", "newton_tol", "corner_tol",
                     "fold_multiplier_tol", "turn_ds_min", "event_reach"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} = {value} is out of range; allowed: finite and > 0")
        if not 0.0 < self.max_turn_deg <= 180.0:
            raise ValueError(f"max_turn_deg = {self.max_turn_deg} is out of range; allowed: 0 < angle <= 180")
        if not 0.0 < self.stagnation_ratio < 1.0:
            raise ValueError(f"stagnation_ratio = {self.stagnation_ratio} is out of range; allowed: 0 < r < 1")
        if self.ds_min > self.ds_max:
            raise ValueError(f"ds_min = {self.ds_min} is out of range; allowed: <= ds_max = {self.ds_max}")
        for name in ("event_solves", "switch_depth"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} = {getattr(self, name)} is out of range; allowed: >= 0")
        for name in ("max_newton", "target_newton", "max_points", "bisection_steps", "max_multiple",
                     "escape_periods"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} = {getattr(self, name)} is out of range; allowed: >= 1")
