"""Coexisting stable periodic responses at fixed omega_h: a search from rest and from sampled initial states.

A frequency sweep, and a continuation seeded from it, only meet the attractors
its history leads to. Here every start is integrated on its own at one omega_h
(whole excitation periods, the common period of both meshes, see
:mod:`twospeed.analysis.continuation`) until its excitation-period Poincare point
repeats after 1, 2 or 4 periods to ``settle_tol``; Newton on the map
(:func:`twospeed.analysis.continuation.solve_orbit`) then gives the periodic orbit, kept
when it is stable. Orbits are deduplicated by their Poincare points (in every
phase of a subharmonic). The starts are the static state ("from rest") and
``samples`` states whose mesh deflections and rates are drawn uniformly in a
box of +-``amplitude`` times the continuation's state scale (static deflection
or backlash, and that times omega_n for the rates) about the static state; the share of those samples
landing on an orbit is its basin fraction *for that box*.

:func:`attractor_seeds` is what :func:`twospeed.analysis.frequency_response.continue_response`
calls to start branches the sweeps do not visit. Model and step grid:
``docs/model.md``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from ..model.dofs import E_MESH12, E_MESH34, N_ELEMENTS
from ..model.parameters import Parameters
from .continuation import (
    ContinuationSettings,
    OrbitPoint,
    ShootingError,
    TransmissionProblem,
    solve_orbit,
)
from .protocol import SweepSettings

if TYPE_CHECKING:
    import pandas as pd

__all__ = [
    "AttractorSettings",
    "Attractor",
    "AttractorSet",
    "AttractorSurvey",
    "search_attractors",
    "attractor_survey",
    "attractor_seeds",
    "default_seed_grid",
    "DEFAULT_SEED_GRID_STEP",
]

DEFAULT_SEED_GRID_STEP = 0.1
"""omega_h spacing of the attractor search that seeds the continuation (``continue_response``)."""

MESH_COORDINATES: tuple[int, ...] = (E_MESH12, E_MESH34, N_ELEMENTS + E_MESH12, N_ELEMENTS + E_MESH34)
"""Reduced coordinates the samples perturb: the two mesh deflections and their rates. The shafts and the
clutch start static: the clutch mode decays over about a second, and a sampled windup would set every
settling time without changing which mesh response is reached."""

_SUMMARY_METRICS = ("rms_dte1_um", "odte1_um", "kv1", "rms_dte2_um", "odte2_um", "kv2",
                    "rms_windup_mrad", "osc_windup_mrad", "overrun")


@dataclass(frozen=True)
class AttractorSettings:
    """How many starts, how far from rest, and how long each is integrated before it counts as unresolved."""

    samples: int = 8
    """Random initial states besides the start from rest."""
    amplitude: float = 3.0
    """Half-width of the sampling box, in units of the state scale (static deflection / backlash, and rates
    of that times omega_n)."""
    chunk_periods: int = 20
    """Excitation periods integrated between two periodicity tests."""
    max_periods: int = 400
    """Excitation periods after which a start that has not repeated is counted as unresolved."""
    settle_tol: float = 2e-2
    """Newton is tried once max |P^k(y) - y| / scale falls below this (k = 1, 2 or 4)."""
    duplicate_tol: float = 1e-3
    """Two orbits are one when their Poincare points differ by less than this relative to their size."""
    multiples: tuple[int, ...] = (1, 2, 4)
    max_newton_attempts: int = 3
    """Newton tries per start (each with every multiple) before it counts as unresolved: in a chaotic band
    the Poincare point comes close to repeating again and again without ever converging."""
    seed: int = 20261216
    """Seed of the sample generator (the search is deterministic)."""

    def __post_init__(self) -> None:
        if self.samples < 0:
            raise ValueError(f"samples = {self.samples} is out of range; allowed: >= 0")
        for name in ("chunk_periods", "max_periods", "max_newton_attempts"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} = {getattr(self, name)} is out of range; allowed: >= 1")
        for name in ("amplitude", "settle_tol", "duplicate_tol"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} = {value} is out of range; allowed: finite and > 0")
        if not self.multiples or any(k < 1 for k in self.multiples):
            raise ValueError(f"multiples = {self.multiples} is out of range; allowed: non-empty, each >= 1")


@dataclass
class Attractor:
    """One stable periodic orbit at omega_h, how many sampled starts reach it, and whether rest does."""

    omega_h: float
    multiple: int
    """Excitation periods per orbit (1 = synchronous with the excitation)."""
    point: OrbitPoint
    basin_count: int = 0
    """Sampled starts (not counting rest) that landed on this orbit."""
    from_rest: bool = False

    @property
    def metrics(self) -> dict[str, float]:
        return self.point.metrics


@dataclass
class AttractorSet:
    """Every stable orbit found at one omega_h, and the starts that found none."""

    omega_h: float
    samples: int
    attractors: list[Attractor] = field(default_factory=list)
    unresolved: int = 0
    """Starts whose Poincare point had not repeated after max_periods (non-periodic, or slower transients)."""
    rest_resolved: bool = False
    known: int = 0
    """Starts that settled on an orbit the caller already knew (``is_known``), not solved again."""

    def basin_fraction(self, attractor: Attractor) -> float:
        return attractor.basin_count / self.samples if self.samples else math.nan


@dataclass
class AttractorSurvey:
    """Attractor sets at a grid of omega_h, with a table of one row per orbit found."""

    params: Parameters
    settings: AttractorSettings
    sets: list[AttractorSet]

    def rows(self) -> list[dict[str, float]]:
        out = []
        for s in self.sets:
            for i, a in enumerate(s.attractors):
                row = {"omega_h": s.omega_h, "attractor": i, "period_multiple": a.multiple,
                       "basin_fraction": s.basin_fraction(a), "from_rest": a.from_rest,
                       "max_multiplier": a.point.max_multiplier, "samples": s.samples,
                       "unresolved_fraction": s.unresolved / max(s.samples + 1, 1)}
                row.update({k: a.metrics[k] for k in _SUMMARY_METRICS if k in a.metrics})
                out.append(row)
        return out

    def to_dataframe(self) -> pd.DataFrame:
        import pandas as pd

        return pd.DataFrame(self.rows())


def _poincare_points(pt: OrbitPoint, multiple: int, problem: TransmissionProblem) -> list[np.ndarray]:
    """The orbit's Poincare points at excitation phase 0 in each of its ``multiple`` phases."""
    if multiple == 1:
        return [pt.y]
    states = pt.states if pt.states is not None else problem.with_multiple(multiple).segment_starts(
        pt.y, pt.lam, pt.key)
    per_period = states.shape[0] // multiple
    return [states[d * per_period] for d in range(multiple)]


def _same_orbit(a: Attractor, pt: OrbitPoint, multiple: int, sigma: np.ndarray, tol: float,
                problem: TransmissionProblem) -> bool:
    if a.multiple != multiple:
        return False
    ref = a.point.y / sigma
    size = max(float(np.linalg.norm(ref)), 1e-300)
    return any(float(np.linalg.norm(y / sigma - ref)) <= tol * size
               for y in _poincare_points(pt, multiple, problem))


Known = Callable[[float, np.ndarray, int], bool]
"""is_known(omega_h, y, multiple): whether a nearly repeating state already lies on an orbit found elsewhere."""


def _settle(problem: TransmissionProblem, y: np.ndarray, omega_h: float, s: AttractorSettings,
            newton: ContinuationSettings, is_known: Known | None) -> tuple[OrbitPoint | None, int] | None:
    """Integrate from y until its Poincare point repeats, then Newton: (stable orbit, multiple); (None, k)
    when the repeating state is known already; None when unresolved."""
    key = problem.grid_key(omega_h)
    sigma = problem.scale()
    one = problem.with_multiple(1)
    multiples = sorted(s.multiples)
    periods = attempts = 0
    while periods < s.max_periods and attempts < s.max_newton_attempts:
        for _ in range(s.chunk_periods):
            y, _ = one.evaluate(y, omega_h, key, False)
        periods += s.chunk_periods
        images = [y]
        for _ in range(multiples[-1]):
            images.append(one.evaluate(images[-1], omega_h, key, False)[0])
        periods += multiples[-1]
        residuals = {k: float(np.max(np.abs(images[k] - y) / sigma)) for k in multiples}
        if min(residuals.values()) < s.settle_tol:
            if is_known is not None:
                k_best = min(residuals, key=residuals.get)
                if is_known(omega_h, y, k_best):
                    return None, k_best
            attempts += 1
            for k in multiples:  # the shortest period first: a decaying clutch mode can make P^2 repeat first
                try:
                    pt = solve_orbit(problem.with_multiple(k), y, omega_h, settings=newton, metrics=True)
                except ShootingError:
                    continue
                if pt.stable:
                    return _shortest_period(problem, pt, k, newton)
        y = images[-1]
    return None


def _shortest_period(problem: TransmissionProblem, pt: OrbitPoint, multiple: int,
                     newton: ContinuationSettings) -> tuple[OrbitPoint, int]:
    """The orbit on its own period: Newton on k periods also converges to an orbit of a divisor of k."""
    sigma = problem.scale()
    one = problem.with_multiple(1)
    for d in range(1, multiple):
        if multiple % d:
            continue
        y = pt.y
        for _ in range(d):
            y = one.evaluate(y, pt.lam, pt.key, False)[0]
        if float(np.max(np.abs(y - pt.y) / sigma)) < SAME_PERIOD_TOL:
            return solve_orbit(problem.with_multiple(d), pt.y, pt.lam, settings=newton, metrics=True), d
    return pt, multiple


SAME_PERIOD_TOL = 1e-6
"""An orbit of k periods is one of d | k periods when it repeats after d to this (scaled; Newton stops at 1e-9)."""


def search_attractors(
    p: Parameters | None,
    omega_h: float,
    *,
    settings: AttractorSettings | None = None,
    grid: SweepSettings | None = None,
    problem: TransmissionProblem | None = None,
    newton: ContinuationSettings | None = None,
    is_known: Known | None = None,
) -> AttractorSet:
    """Every stable periodic orbit that the start from rest and the sampled starts reach at omega_h.

    With ``is_known``, a start whose nearly repeating state it accepts is counted in ``known`` and not solved.
    """
    s = AttractorSettings() if settings is None else settings
    if not (math.isfinite(omega_h) and omega_h > 0):
        raise ValueError(f"omega_h = {omega_h} is out of range; allowed: finite and > 0")
    problem = TransmissionProblem(Parameters() if p is None else p, settings=grid) if problem is None else problem
    newton = ContinuationSettings() if newton is None else newton
    sigma = problem.scale()
    rest = problem.initial_state(omega_h, 0)
    rng = np.random.default_rng([s.seed, int(round(omega_h * 1e6))])
    mask = np.zeros(rest.size)
    mask[list(MESH_COORDINATES)] = 1.0
    starts = [rest] + [rest + mask * rng.uniform(-s.amplitude, s.amplitude, size=rest.size) * sigma
                       for _ in range(s.samples)]
    found = AttractorSet(omega_h=float(omega_h), samples=s.samples)
    for i, y0 in enumerate(starts):
        try:
            settled = _settle(problem, y0, float(omega_h), s, newton, is_known)
        except ShootingError:  # a sampled start so far out that the integration blows up
            settled = None
        if settled is None:
            found.unresolved += 1
            continue
        pt, k = settled
        if pt is None:
            found.known += 1
            continue
        match = next((a for a in found.attractors if _same_orbit(a, pt, k, sigma, s.duplicate_tol, problem)), None)
        if match is None:
            match = Attractor(omega_h=float(omega_h), multiple=k, point=pt)
            found.attractors.append(match)
        if i == 0:
            match.from_rest = True
            found.rest_resolved = True
        else:
            match.basin_count += 1
    return found


def attractor_survey(
    p: Parameters | None,
    omega_hs: Iterable[float],
    *,
    settings: AttractorSettings | None = None,
    grid: SweepSettings | None = None,
    progress: bool = False,
) -> AttractorSurvey:
    """:func:`search_attractors` at each omega_h (one problem and its compiled tables shared)."""
    from tqdm import tqdm

    p = Parameters() if p is None else p
    s = AttractorSettings() if settings is None else settings
    problem = TransmissionProblem(p, settings=grid)
    points = [float(w) for w in omega_hs]
    sets = [search_attractors(p, w, settings=s, problem=problem)
            for w in tqdm(points, desc="attractors", disable=not progress, leave=False, unit="pt")]
    return AttractorSurvey(params=p, settings=s, sets=sets)


def default_seed_grid(omega_h_start: float, omega_h_stop: float,
                      step: float = DEFAULT_SEED_GRID_STEP) -> list[float]:
    """The omega_h points of the seeding search: multiples of ``step`` strictly inside the range."""
    lo, hi = min(omega_h_start, omega_h_stop), max(omega_h_start, omega_h_stop)
    first, last = math.floor(lo / step) + 1, math.ceil(hi / step) - 1
    return [round(k * step, 10) for k in range(first, last + 1)]


def attractor_seeds(
    problem: TransmissionProblem,
    omega_hs: Sequence[float],
    *,
    settings: AttractorSettings | None = None,
    newton: ContinuationSettings | None = None,
    is_known: Known | None = None,
) -> Iterator[tuple[TransmissionProblem, OrbitPoint]]:
    """(problem of the orbit's period, orbit) for every attractor found at the given omega_h, in grid order.

    A generator: ``is_known`` is asked again at every omega_h, so branches continued from earlier seeds count."""
    s = AttractorSettings() if settings is None else settings
    base = problem.with_multiple(1)
    for omega_h in omega_hs:
        found = search_attractors(problem.params, float(omega_h), settings=s, problem=base, newton=newton,
                                  is_known=is_known)
        for a in found.attractors:
            yield problem.with_multiple(a.multiple), a.point

