"""Branch switching: the branches born where a located bifurcation lets a new family of orbits off a branch.

- **Period doubling** (a multiplier passes -1): the doubled-period branch, from the critical eigenvector carried
  along the segments (it changes sign after each parent period).
- **A real multiplier passing +1 without a fold** between a stable and an unstable orbit (``branch_point``,
  ``subharmonic_doubling``, or a switching event such a crossing was named after): the branch of the orbits
  born there. First the pitchfork predictor along the critical eigenvector; where the corrector finds nothing
  there - the piecewise-smooth map can bend the new branch within a fraction of a step - the unstable orbit is
  perturbed both ways along its unstable eigenvector and integrated until it nearly repeats, and Newton on the
  map finds the orbit it settles on: the attractor born beside the branch (COCO and TC-HAT restart a hybrid
  branch the same way from a nearby solution when the event sequence changes).

"""

from __future__ import annotations

import time

import numpy as np

from .branches import REJOIN_TOL, BranchFollower, on_known_branch, shorter_period
from .problem import PeriodicProblem, ShootingError
from .results import Bifurcation, Branch, ContinuationResult, OrbitPoint
from .settings import ContinuationSettings
from .shooting import solve_orbit

__all__ = ["follow_bifurcations", "continue_branch"]

ESCAPE_SIZE = 1e-3
"""Perturbation of an unstable orbit along its unstable eigenvector (scaled state, max norm) before it escapes."""
ESCAPE_CHUNK = 10
"""Periods integrated between two tests whether the escaping state nearly repeats."""
SETTLE_TOL = 2e-2
"""max |P(y) - y| / scale below which Newton is tried on the escaping state."""
NEW_ORBIT_TOL = 1e-4
"""An orbit counts as new when it lies farther than this (relative to its size) from every branch so far (the
orbits a pitchfork of a narrow bubble lets off lie within 1e-3 of their parent)."""


def _is_new(runner: BranchFollower, problem: PeriodicProblem, pt: OrbitPoint, sigma: np.ndarray) -> bool:
    return not on_known_branch(runner.branches, pt.lam, problem.multiple, pt.y, sigma, rel=NEW_ORBIT_TOL,
                               exact=True)


def _escape(problem: PeriodicProblem, unstable: OrbitPoint, settings: ContinuationSettings) -> list[OrbitPoint]:
    """The stable orbits the unstable orbit's states perturbed both ways along its unstable eigenvector settle on."""
    mu, vecs = np.linalg.eig(unstable.monodromy)
    real_out = np.flatnonzero((np.abs(mu.imag) <= 1e-10 * np.abs(mu)) & (mu.real > 1.0 + settings.unit_tol))
    if not real_out.size:
        return []
    v = np.real(vecs[:, real_out[np.argmin(mu.real[real_out])]])
    sigma = problem.scale()
    v = v / np.max(np.abs(v / sigma))
    found: list[OrbitPoint] = []
    for sign in (1.0, -1.0):
        y = unstable.y + sign * ESCAPE_SIZE * v
        periods = 0
        while periods < settings.escape_periods:
            for _ in range(ESCAPE_CHUNK):
                y, _ = problem.evaluate(y, unstable.lam, unstable.key, False)
            periods += ESCAPE_CHUNK
            image, _ = problem.evaluate(y, unstable.lam, unstable.key, False)
            if float(np.max(np.abs(image - y) / sigma)) >= SETTLE_TOL:
                y = image
                continue
            try:
                pt = solve_orbit(problem, y, unstable.lam, settings=settings, metrics=False)
            except ShootingError:
                y = image
                continue
            if pt.stable_with(settings.unit_tol):
                found.append(pt)
                break
            y = image
    return found


def _switch_branch_point(runner: BranchFollower, problem: PeriodicProblem, bif: Bifurcation,
                         lam_range: tuple[float, float]) -> list[Branch]:
    """The branch through an orbit born at a +1 crossing without a fold (see the module doc): the first start,
    of the pitchfork predictor's two directions or the two escapes, that lies on no branch so far."""
    solver = runner.solver(problem)
    t, _ = solver.critical_direction(bif.point, 1.0)
    z0 = solver.z_of(bif.point)
    starts: list[OrbitPoint] = []
    for sign in (1.0, -1.0):
        for ds in (1e-3, 1e-2):
            try:
                pt = solver.correct_point(z0 + sign * ds * t, sign * t)
            except ShootingError:
                continue
            if solver.norm(solver.z_of(pt) - z0) > 0.5 * ds and _is_new(runner, problem, pt, solver.sigma):
                starts.append(pt)
                break
    if not starts:
        unstable = [p for p in (bif.point, *(bif.sides or ())) if not p.stable_with(runner.s.unit_tol)]
        if unstable:
            starts = _escape(problem, unstable[0], runner.s)
    for pt in starts:
        if _is_new(runner, problem, pt, solver.sigma):
            # one of the two: a pitchfork lets off two orbits, images of each other under the shift by the
            # doubled pattern's period, with the same metrics (to 1e-4 on the standard set)
            pt.metrics = problem.metrics(pt.y, pt.lam, pt.key)
            return [runner.new_branch(problem, pt, lam_range, both=True, parent=bif.branch)]
    return []


def _switch_period_doubling(runner: BranchFollower, problem: PeriodicProblem, bif: Bifurcation,
                            lam_range: tuple[float, float]) -> list[Branch]:
    """The doubled-period branch of a located period doubling."""
    if 2 * problem.multiple > runner.s.max_multiple:
        return []
    at = bif.point
    child = problem.with_multiple(2 * problem.multiple)
    solver = runner.solver(child)
    t, _ = solver.critical_direction(at, -1.0)
    z0 = solver.z_of(at)
    for ds in (0.01, 0.03, 0.1):
        try:
            pt = solver.correct_point(z0 + ds * t, t)
        except ShootingError:
            continue
        if shorter_period(pt, child.multiple, solver.sigma, 1e-6) is None:
            if on_known_branch(runner.branches, pt.lam, child.multiple, pt.y, solver.sigma, exact=True):
                return []  # the doubled branch is already followed (e.g. from its other end)
            pt.metrics = child.metrics(pt.y, pt.lam, pt.key)
            # both ways from the first orbit: back to this doubling (the corrector may land well away from
            # it) and on; each stops where it passes through a single-period orbit
            return [runner.new_branch(child, pt, lam_range, both=True, parent=bif.branch, t_start=t)]
    return []


def _is_plus_one_crossing(bif: Bifurcation) -> bool:
    """A stability change through a real multiplier above 1 without a fold (the cases branch switching serves)."""
    crit = bif.critical_multiplier
    return (bif.changes_stability and bif.sides is not None and np.isfinite(crit.real) and crit.imag == 0.0
            and crit.real > 0.0 and bif.kind not in ("fold", "nonsmooth_fold", "period_doubling",
                                                      "neimark_sacker"))


def follow_bifurcations(runner: BranchFollower, problem: PeriodicProblem, lam_range: tuple[float, float]) -> None:
    """Follow the branch born at every located bifurcation not yet followed (new branches' ones included):
    doubled periods at period doublings (``settings.follow_period_doubling``; not on branches born at +1
    crossings), the other orbits at +1 crossings without a fold (``settings.switch_branches``, up to
    ``settings.switch_depth`` generations)."""
    done = 0
    while done < len(runner.bifurcations):
        bif = runner.bifurcations[done]
        done += 1
        if bif.followed:
            continue
        parent = runner.branches[bif.branch]
        generation = _switch_generation(runner, parent)
        if (bif.kind == "period_doubling" and runner.s.follow_period_doubling and generation == 0
                and not _lands_on_child(runner, bif)):
            born = _switch_period_doubling(runner, problem.with_multiple(parent.multiple), bif, lam_range)
        elif (runner.s.switch_branches and _is_plus_one_crossing(bif) and generation < runner.s.switch_depth
              and not _switched_before(runner, bif, problem.scale())):
            born = _switch_branch_point(runner, problem.with_multiple(parent.multiple), bif, lam_range)
        else:
            continue
        bif.followed = True
        if born:
            bif.child_branch = born[0].index


def _switched_before(runner: BranchFollower, bif: Bifurcation, sigma: np.ndarray) -> bool:
    """Whether branches were born already at this crossing, seen on another branch that covers the same orbits
    (an isola reached from two seeds): the same kind within REJOIN_TOL in the parameter and the state."""
    for other in runner.bifurcations:
        if (other is not bif and other.child_branch is not None and other.kind == bif.kind
                and abs(other.lam - bif.lam) <= REJOIN_TOL * max(1.0, abs(bif.lam))
                and np.linalg.norm((other.point.y - bif.point.y) / sigma)
                <= REJOIN_TOL * np.linalg.norm(bif.point.y / sigma)):
            return True
    return False


def _switch_generation(runner: BranchFollower, branch: Branch) -> int:
    """How many of branch's ancestors up to a start or a seed were born at +1 crossings (same period)."""
    depth = 0
    while branch.parent is not None and runner.branches[branch.parent].multiple == branch.multiple:
        depth += 1
        branch = runner.branches[branch.parent]
    return depth


def _lands_on_child(runner: BranchFollower, bif: Bifurcation) -> bool:
    """Whether a doubled branch already followed ends at this period doubling."""
    for b in runner.branches:
        if b.parent == bif.branch and b.points and b.multiple == 2 * runner.branches[bif.branch].multiple:
            if abs(b.points[-1].lam - bif.lam) < 5e-3 and "rejoined" in b.stop_reason:
                return True
    return False


def continue_branch(problem: PeriodicProblem, start: OrbitPoint | np.ndarray, lam_start: float, lam_stop: float, *,
                    settings: ContinuationSettings | None = None, transient_periods: int = 0) -> ContinuationResult:
    """Continue the branch through the orbit at lam_start (given or solved from a state) towards lam_stop.

    The branch runs until it leaves [min(lam_start, lam_stop), max(...)] (its last point lies on the bound),
    through any folds and switching events on the way; the branches born at its bifurcations are followed too
    (:func:`follow_bifurcations`; doubled periods up to ``settings.max_multiple``).
    """
    settings = ContinuationSettings() if settings is None else settings
    t0 = time.perf_counter()
    runner = BranchFollower(settings)
    if isinstance(start, OrbitPoint):
        first = start
    else:
        first = solve_orbit(problem, np.asarray(start, dtype=float), lam_start, settings=settings,
                            transient_periods=transient_periods, metrics=False)
    lam_range = (lam_start, lam_stop)
    direction = 1.0 if lam_stop >= lam_start else -1.0
    runner.new_branch(problem, first, lam_range, direction=direction)
    follow_bifurcations(runner, problem, lam_range)
    return ContinuationResult(problem=problem, settings=settings, branches=runner.branches,
                              bifurcations=runner.bifurcations, wall_time_s=time.perf_counter() - t0,
                              evaluations=runner.evaluations)
