"""The attractors at one parameter value: the ensemble of starts, where each settles, basins and metrics.

The ensemble is the start from rest (the static state), the extra starts the caller passes (the states the
sweeps reach, continued orbits perturbed along their unstable directions), and ``states`` starts drawn
uniformly in the box of :meth:`AtlasModel.half_widths` about :meth:`AtlasModel.center`. Rest and the box
are settled first and on their own (:func:`box_part`), the extra starts then knowing the orbits and groups
found (:func:`point_of`), so the box needs nothing the extra starts cost; a box start the box part leaves
undecided (in a group at the end of its budget) is then tried on the orbits the extra starts found. Basin
fractions count the box starts only; their interval is Clopper-Pearson's (exact binomial) at
:data:`~.settings.CONFIDENCE_LEVEL`. The samples come from a generator seeded by (seed, round(1e6 lam),
*seed_key), so each point is reproducible on its own, in any order and on any worker.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy.stats import binomtest

from ..continuation import ContinuationSettings
from .models import AtlasModel
from .settings import CONFIDENCE_LEVEL, AttractorSettings
from .settle import BLEW_UP, NEWTON, CloudGroup, PeriodicOrbit, Settled, Settling

__all__ = ["Attractor", "AtlasPoint", "atlas_point", "box_part", "point_of", "ATTRACTOR_KINDS", "box_starts", "BOX",
           "REST"]

ATTRACTOR_KINDS: tuple[str, ...] = ("periodic", "quasi_periodic", "chaotic", "unresolved")
BOX = "box"
REST = "rest"


@dataclass
class Attractor:
    """One attractor at the parameter value (or one group of unresolved starts), with its basin and metrics."""

    kind: str
    period_multiple: int | None
    """Excitation periods per orbit (periodic only)."""
    box_count: int
    """Box starts that settled here."""
    reached_from: tuple[str, ...]
    """Origins of the other starts that settled here (rest, sweep_up, ...)."""
    metrics: dict[str, float]
    centroid: np.ndarray
    """Mean of its scaled Poincare points (phase-independent: the families are matched by it)."""
    spread: float
    """RMS distance of those points from the centroid (scaled)."""
    max_multiplier: float = math.nan
    mu_plus: float = math.nan
    """Largest real positive multiplier (a fold is near where it reaches +1)."""
    mu_minus: float = math.nan
    """Most negative real multiplier (a period doubling is near where it reaches -1)."""
    lyapunov: float = math.nan
    """Largest Lyapunov exponent per model time unit (1/s) of a non-periodic attractor."""
    reason: str = ""
    orbit: PeriodicOrbit | None = field(default=None, repr=False)


@dataclass
class AtlasPoint:
    """Every attractor found at one parameter value."""

    parameter: str
    lam: float
    states: int
    """Box starts (the denominator of the basin fractions)."""
    attractors: list[Attractor]
    newton_calls: int = 0
    state_names: tuple[str, ...] = ()

    def basin(self, attractor: Attractor) -> tuple[float, float, float]:
        """(fraction, low, high) of the box starts that settled on the attractor."""
        if self.states == 0:
            return math.nan, math.nan, math.nan
        ci = binomtest(attractor.box_count, self.states).proportion_ci(confidence_level=CONFIDENCE_LEVEL,
                                                                       method="exact")
        return attractor.box_count / self.states, float(ci.low), float(ci.high)

    def rows(self) -> list[dict[str, object]]:
        """One row per attractor: parameter, index, kind, period, basin with interval, metrics, the rest (the
        Poincare centroid, scaled, and a periodic orbit's state at excitation phase 0, poincare_*, unscaled)."""
        out = []
        for i, a in enumerate(self.attractors):
            fraction, low, high = self.basin(a)
            row: dict[str, object] = {self.parameter: self.lam, "attractor": i, "kind": a.kind,
                                      "period_multiple": a.period_multiple if a.period_multiple else math.nan,
                                      "basin_fraction": fraction, "basin_fraction_low": low,
                                      "basin_fraction_high": high}
            row.update({k: v for k, v in a.metrics.items() if k != self.parameter})
            row.update({"box_count": a.box_count, "states": self.states, "reached_from": ";".join(a.reached_from),
                        "max_multiplier": a.max_multiplier, "mu_plus": a.mu_plus, "mu_minus": a.mu_minus,
                        "lyapunov_per_s": a.lyapunov, "reason": a.reason,
                        "spread": a.spread})
            row.update({f"centroid_{n}": float(c) for n, c in zip(self.state_names, a.centroid)})
            y = a.orbit.point.y if a.orbit is not None else np.full(len(self.state_names), math.nan)
            row.update({f"poincare_{n}": float(c) for n, c in zip(self.state_names, y)})
            out.append(row)
        return out


def box_starts(model: AtlasModel, lam: float, settings: AttractorSettings, seed_key: Sequence[int] = ()) -> np.ndarray:
    """The ``states`` box samples at lam (rows)."""
    rng = np.random.default_rng([settings.seed, int(round(float(lam) * 1e6)), *map(int, seed_key)])
    center = model.center(lam)
    half = model.half_widths(settings.amplitude)
    return center + rng.uniform(-1.0, 1.0, size=(settings.states, center.size)) * half


def _real_multipliers(mu: np.ndarray) -> np.ndarray:
    return mu.real[np.abs(mu.imag) <= 1e-9 * np.maximum(np.abs(mu), 1e-300)]


def _orbit_attractor(model: AtlasModel, lam: float, orbit: PeriodicOrbit) -> Attractor:
    pt = orbit.point
    problem = model.problem(orbit.multiple)
    pt.metrics = problem.metrics(pt.y, lam, problem.grid_key(lam))
    real = _real_multipliers(pt.multipliers)
    return Attractor(kind="periodic", period_multiple=orbit.multiple, box_count=0, reached_from=(),
                     metrics=pt.metrics, centroid=orbit.phases.mean(axis=0),
                     spread=float(np.sqrt(np.mean(np.sum((orbit.phases - orbit.phases.mean(axis=0)) ** 2, axis=1)))),
                     max_multiplier=pt.max_multiplier, orbit=orbit,
                     mu_plus=float(real[real > 0].max()) if (real > 0).any() else math.nan,
                     mu_minus=float(real[real < 0].min()) if (real < 0).any() else math.nan)


def _cloud_attractor(model: AtlasModel, lam: float, group: CloudGroup, periods: int) -> Attractor:
    metrics: dict[str, float] = {}
    if group.reason != BLEW_UP:
        metrics = model.window_metrics(group.state, lam, model.problem(1).grid_key(lam), periods)
    cloud = group.cloud
    return Attractor(kind=group.kind, period_multiple=None, box_count=0, reached_from=(), metrics=metrics,
                     centroid=cloud.mean(axis=0),
                     spread=float(np.sqrt(np.mean(np.sum((cloud - cloud.mean(axis=0)) ** 2, axis=1)))),
                     lyapunov=group.lyapunov, reason=group.reason)


def _checked(model: AtlasModel, lam: float) -> float:
    lam = float(lam)
    if not (math.isfinite(lam) and lam > 0):
        raise ValueError(f"{model.problem(1).parameter} = {lam} is out of range; allowed: finite and > 0")
    return lam


def box_part(model: AtlasModel, lam: float, *, settings: AttractorSettings | None = None,
             seed_key: Sequence[int] = (), newton: ContinuationSettings | None = None) -> Settled:
    """Where the start from rest and the ``states`` box starts at lam settle: the part of a point that needs no
    other start (an atlas runs it while the sweeps and the continuation compute the extra starts)."""
    s = AttractorSettings() if settings is None else settings
    lam = _checked(model, lam)
    starts = np.vstack([model.center(lam)[None], box_starts(model, lam, s, seed_key)])
    return Settling(model, lam, s, NEWTON if newton is None else newton).settled((REST,) + (BOX,) * s.states, starts)


def point_of(model: AtlasModel, lam: float, box: Settled, extra_starts: Sequence[tuple[str, np.ndarray]] = (), *,
             settings: AttractorSettings | None = None, newton: ContinuationSettings | None = None) -> AtlasPoint:
    """The point from its box part and its extra starts, settled knowing the box's orbits and groups (an
    extra start that reaches one of them joins it), deduplicated, with metrics. A box start the box part left
    in a group is tried on the orbits the extra starts found (:meth:`.settle.Settling.join`); every other box
    start keeps the label the box alone gave it."""
    s = AttractorSettings() if settings is None else settings
    lam = _checked(model, lam)
    if box.lam != lam:
        name = model.problem(1).parameter
        raise ValueError(f"box is the box part of {name} = {box.lam:g}; allowed: the box part of {name} = {lam:g}, "
                         f"from box_part(model, {lam:g})")
    origins = tuple(o for o, _ in extra_starts)
    box_labels = box.labels
    if extra_starts:
        starts = np.vstack([np.asarray(y, dtype=float)[None] for _, y in extra_starts])
        settling = Settling(model, lam, s, NEWTON if newton is None else newton, known=box)
        extra = settling.settled(origins, starts)
        box_labels = settling.join(box)
    else:
        extra = Settled(lam=lam, origins=(), labels=[], orbits=box.orbits, groups=box.groups, newton_calls=0)
    found: dict[object, Attractor] = {}
    settled = [(box.origins[0], box_labels[0]), *zip(extra.origins, extra.labels),
               *zip(box.origins[1:], box_labels[1:])]  # rest, the extra starts, the box: who names an attractor
    for origin, label in settled:
        if label not in found:
            if label == BLEW_UP:
                found[label] = Attractor(kind="unresolved", period_multiple=None, box_count=0, reached_from=(),
                                         metrics={}, centroid=np.full(len(model.state_names), math.nan),
                                         spread=math.nan, reason=BLEW_UP)
            elif isinstance(label, int) and label >= 0:
                found[label] = _orbit_attractor(model, lam, extra.orbits[label])
            else:
                found[label] = _cloud_attractor(model, lam, extra.groups[-1 - int(label)], s.metric_periods)
        a = found[label]
        if origin == BOX:
            a.box_count += 1
        elif origin not in a.reached_from:
            a.reached_from += (origin,)
    order = sorted(found.values(), key=lambda a: (ATTRACTOR_KINDS.index(a.kind), a.period_multiple or 0,
                                                  -a.box_count, a.reason))
    return AtlasPoint(parameter=model.problem(1).parameter, lam=lam, states=s.states, attractors=order,
                      newton_calls=box.newton_calls + extra.newton_calls, state_names=tuple(model.state_names))


def atlas_point(model: AtlasModel, lam: float, *, settings: AttractorSettings | None = None,
                extra_starts: Sequence[tuple[str, np.ndarray]] = (), seed_key: Sequence[int] = (),
                newton: ContinuationSettings | None = None) -> AtlasPoint:
    """Every attractor the ensemble reaches at lam, with basin fractions for the box and metrics.

    ``extra_starts``: (origin, state) pairs tried besides rest and the box (not counted in the fractions).
    ``newton``: Newton settings of the orbit solves (default :data:`.settle.NEWTON`).
    """
    box = box_part(model, lam, settings=settings, seed_key=seed_key, newton=newton)
    return point_of(model, lam, box, extra_starts, settings=settings, newton=newton)
