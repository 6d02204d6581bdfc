"""Branch following: pseudo-arclength steps, bifurcation tests and their location, period-doubling switches."""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from .problem import PeriodicProblem, ShootingError
from .results import Bifurcation, Branch, ContinuationResult, OrbitPoint
from .settings import ContinuationSettings
from .shooting import ShootingSystem, solve_orbit

__all__ = ["BranchFollower", "continue_branch", "follow_doublings", "on_known_branch"]


def _shift_defects(pt: OrbitPoint, multiple: int, sigma: np.ndarray) -> dict[int, np.ndarray]:
    """For each proper divisor d of ``multiple``: segment starts minus those d excitation periods later (scaled).

    Zero when the orbit repeats after d periods. Compared on the segment starts, not by integrating: a
    strongly unstable orbit would amplify its own residual beyond any tolerance.
    """
    states = pt.states
    if states is None or multiple == 1:
        return {}
    per_period = states.shape[0] // multiple
    return {d: ((states - np.roll(states, -d * per_period, axis=0)) / sigma).ravel()
            for d in range(1, multiple) if multiple % d == 0}


def _shorter_period(pt: OrbitPoint, multiple: int, sigma: np.ndarray, tol: float,
                    prev: OrbitPoint | None = None) -> int | None:
    """The smallest proper divisor d of ``multiple`` such that the orbit repeats after d excitation periods,
    or - with ``prev`` - such that the branch passed through such an orbit between prev and pt (the
    d-period defect reversed its direction through a near zero: a period doubling the branch crossed)."""
    now = _shift_defects(pt, multiple, sigma)
    before = _shift_defects(prev, multiple, sigma) if prev is not None else {}
    for d, a in now.items():
        if float(np.max(np.abs(a))) < tol:
            return d
        b = before.get(d)
        if b is not None and float(a @ b) < 0.0:
            diff = a - b
            theta = float(np.clip(-(b @ diff) / (diff @ diff), 0.0, 1.0))
            if np.linalg.norm(b + theta * diff) < 0.1 * max(np.linalg.norm(a), np.linalg.norm(b)):
                return d
    return None


def _copy_point(pt: OrbitPoint) -> OrbitPoint:
    return dataclasses.replace(pt, y=pt.y.copy(), metrics=dict(pt.metrics),
                               states=None if pt.states is None else pt.states.copy())


def _n_unstable(pt: OrbitPoint, unit_tol: float) -> int:
    return int(np.sum(np.abs(pt.multipliers) > 1.0 + unit_tol))


def _index(pt: OrbitPoint) -> int:
    """Sign of det(M - I) at an orbit (flips at every turning point of the orbit family)."""
    if pt.monodromy is None:
        return 0
    return int(np.sign(np.linalg.det(pt.monodromy - np.eye(pt.monodromy.shape[0]))))


def _events(a: OrbitPoint, b: OrbitPoint, unit_tol: float) -> list[str]:
    """Test functions between two points: 'fold' (d lam/ds changes sign), 'stability' (unstable count changes)."""
    kinds = []
    if a.tangent_lam * b.tangent_lam < 0.0:
        kinds.append("fold")
    if _n_unstable(a, unit_tol) != _n_unstable(b, unit_tol):
        kinds.append("stability")
    return kinds


CLOSED_LOOP = "closed loop"
CLOSED_LOOP_MIN_POINTS = 10
"""Orbits a branch must have before it can be found to close on its first orbit (an isola)."""


def _passes(solver: ShootingSystem, z_first: np.ndarray, t_first: np.ndarray, z_a: np.ndarray, z_b: np.ndarray,
            step: float) -> bool:
    """Whether the step z_a -> z_b passes the branch's first orbit: it crosses the plane through z_first
    normal to the first tangent, in the tangent's direction, within three steps of z_first."""
    w = solver.weights()
    side_a = float(np.sum(w * (z_a - z_first) * t_first))
    side_b = float(np.sum(w * (z_b - z_first) * t_first))
    return side_a < 0.0 <= side_b and solver.norm(z_b - z_first) <= 3.0 * step


def _is_fold_crossing(a: OrbitPoint, b: OrbitPoint, unit_tol: float) -> bool:
    """Whether the only change of stability between a and b is one real multiplier through +1."""
    if abs(_n_unstable(a, unit_tol) - _n_unstable(b, unit_tol)) != 1:
        return False
    kind, _ = _classify(a, b, True, unit_tol)
    return kind == "fold"


def _classify(lo: OrbitPoint, hi: OrbitPoint, fold: bool, unit_tol: float) -> tuple[str, complex]:
    """Kind and critical multiplier of a stability change between lo and hi (the multiplier that crossed)."""
    outside = hi if _n_unstable(hi, unit_tol) > _n_unstable(lo, unit_tol) else lo
    mu = outside.multipliers
    mu = mu[np.abs(mu) > 1.0 + unit_tol]
    crit = complex(mu[np.argmin(np.abs(mu))])
    if abs(crit.imag) > 1e-10 * abs(crit):
        return "neimark_sacker", crit
    if crit.real < 0.0:
        return "period_doubling", crit
    return ("fold" if fold else "branch_point"), crit


class BranchFollower:
    """Follows branches of one run: their orbits, the bifurcations located on them, a shooting system per problem."""

    def __init__(self, settings: ContinuationSettings):
        self.s = settings
        self.cos_turn = math.cos(math.radians(settings.max_turn_deg))
        self.branches: list[Branch] = []
        self.bifurcations: list[Bifurcation] = []
        self.solvers: dict[int, ShootingSystem] = {}

    @property
    def evaluations(self) -> int:
        """Period-map evaluations of every shooting system so far."""
        return sum(sv.evaluations for sv in self.solvers.values())

    def solver(self, problem: PeriodicProblem) -> ShootingSystem:
        sid = id(problem)
        if sid not in self.solvers:
            self.solvers[sid] = ShootingSystem(problem, self.s)
        return self.solvers[sid]

    def locate(self, solver: ShootingSystem, a: OrbitPoint, b: OrbitPoint, ds: float, test: str) -> list[Bifurcation]:
        """Bisection along the arclength from a (tangent a.tangent) for the test ('fold' | 'stability').

        A change of stability between two unstable orbits (a second multiplier leaving the unit circle) is
        not refined: it is listed at b, within one step.
        """
        base = solver.z_of(a)
        lo, hi = 0.0, ds
        lo_pt, hi_pt = a, b
        refine = test == "fold" or a.stable_with(self.s.unit_tol) or b.stable_with(self.s.unit_tol)
        for _ in range(self.s.bisection_steps if refine else 0):
            mid = 0.5 * (lo + hi)
            try:
                pt = solver.correct_point(base + mid * a.tangent, a.tangent)
            except ShootingError:
                break
            if test in _events(a, pt, self.s.unit_tol):
                hi, hi_pt = mid, pt
            else:
                lo, lo_pt = mid, pt
        found = []
        if test == "fold" and _index(a) == _index(b):
            # d lam/ds changed sign but det(M - I) did not: no turning point of the orbit family, an artefact
            # of a corner of the map or of a change of the step count n between a and b
            return []
        at = hi_pt
        if at is b:
            at = _copy_point(b)
        at.metrics = solver.pb.metrics(at.y, at.lam, at.key)
        if test == "fold":
            # a turning point: a real multiplier passes +1 (fold), or jumps across it at a corner of the
            # piecewise-smooth map (nonsmooth_fold: a turning point where sweeps jump all the same)
            cands = [p.multipliers for p in (at, lo_pt, hi_pt)]
            best = None
            for mu in cands:
                real = mu[np.abs(mu.imag) <= 1e-10 * np.abs(mu)]
                if real.size:
                    c = complex(real[np.argmin(np.abs(real - 1.0))])
                    if best is None or abs(c - 1.0) < abs(best - 1.0):
                        best = c
            crit = best if best is not None else complex(at.multipliers[0])
            found.append(("fold" if abs(crit - 1.0) <= self.s.fold_multiplier_tol else "nonsmooth_fold", crit))
        else:
            kind, crit = _classify(lo_pt, hi_pt, False, self.s.unit_tol)
            found.append((kind, crit))
        changes = (_n_unstable(a, self.s.unit_tol) == 0) != (_n_unstable(b, self.s.unit_tol) == 0)
        return [Bifurcation(kind=k, branch=-1, point=at, critical_multiplier=c, changes_stability=changes)
                for k, c in found]

    def new_branch(self, problem: PeriodicProblem, first: OrbitPoint, lam_range: tuple[float, float], *,
                   both: bool = False, direction: float = 1.0, parent: int | None = None,
                   t_start: np.ndarray | None = None) -> Branch:
        """A branch through first: continued in one direction, or in both and joined (arclength order)."""
        branch = Branch(index=len(self.branches), multiple=problem.multiple, parameter=problem.parameter,
                        points=[], parent=parent)
        self.branches.append(branch)
        if not first.metrics:
            first.metrics = problem.metrics(first.y, first.lam, first.key)
        if both:
            back = self.run_branch(problem, _copy_point(first), lam_range, -direction, branch,
                                   None if t_start is None else -t_start)
            back_points = branch.points[::-1]
            for pt in back_points:
                if pt.tangent is not None:
                    pt.tangent = -pt.tangent
                pt.tangent_lam = -pt.tangent_lam
            branch.points = []
            if back.startswith(CLOSED_LOOP):  # an isola: the backward run went all the way round
                branch.points = back_points
                branch.stop_reason = back
                return branch
            reason = self.run_branch(problem, first, lam_range, direction, branch, t_start)
            branch.points = back_points[:-1] + branch.points
            branch.stop_reason = f"backward: {back}; forward: {reason}"
        else:
            branch.stop_reason = self.run_branch(problem, first, lam_range, direction, branch, t_start)
        return branch

    def run_branch(self, problem: PeriodicProblem, first: OrbitPoint, lam_range: tuple[float, float],
                   direction: float, branch: Branch, t_start: np.ndarray | None = None) -> str:
        """Continue from first, appending to branch.points; returns why it stopped."""
        s = self.s
        solver = self.solver(problem)
        lo_lam, hi_lam = min(lam_range), max(lam_range)
        # tangent of the first point
        first.tangent = solver.tangent_at(solver.z_of(first), first.key, t_start, sign=direction)
        first.tangent_lam = float(first.tangent[-1])
        branch.points.append(first)
        stop_reason = ""
        ds = s.ds_initial
        cur = first
        hop_tried = False
        z_first, t_first = solver.z_of(first), first.tangent
        while len(branch.points) < s.max_points:
            t = cur.tangent
            step = min(ds, s.ds_max)
            if abs(t[-1]) * step > s.dlam_max * solver.lam_scale:
                step = s.dlam_max * solver.lam_scale / abs(t[-1])
            z_cur = solver.z_of(cur)
            nxt = self.step(solver, cur, z_cur, t, step, 3.0)
            if nxt is None:
                ds = 0.5 * step
                if ds < s.hop_below and not hop_tried:
                    # the step collapses at a corner of the map: hop past it along the tangent or the secant
                    hop_tried = True
                    nxt = self.hop(solver, cur, z_cur, branch.points)
                if nxt is None:
                    if ds < s.ds_min:
                        stop_reason = f"step size below ds_min at {problem.parameter} = {cur.lam:.6g}"
                        break
                    continue
            hop_tried = False
            if (step > s.turn_ds_min and (cur.stable_with(s.unit_tol) or nxt.stable_with(s.unit_tol))
                    and float(np.sum(solver.weights() * cur.tangent * nxt.tangent)) < self.cos_turn):
                ds = 0.5 * step  # a stable part turns too much in one step: resolve it (superharmonic wiggles)
                continue
            out = nxt.lam < lo_lam or nxt.lam > hi_lam
            if out:
                bound = hi_lam if nxt.lam > hi_lam else lo_lam
                frac = (bound - cur.lam) / (nxt.lam - cur.lam)
                z_guess = z_cur + frac * (solver.z_of(nxt) - z_cur)
                try:
                    nxt = solver.fixed_point(z_guess[:-1], bound, problem.grid_key(bound), t_orient=t, metrics=False)
                except ShootingError:
                    stop_reason = f"left the range at {problem.parameter} = {nxt.lam:.6g}"
                    break
            nxt.metrics = problem.metrics(nxt.y, nxt.lam, nxt.key)
            if s.locate_bifurcations:
                events = _events(cur, nxt, s.unit_tol)
                for test in events:
                    if test == "stability" and "fold" in events and _is_fold_crossing(cur, nxt, s.unit_tol):
                        continue  # the +1 crossing of the fold itself
                    for bif in self.locate(solver, cur, nxt, step, test):
                        bif.branch = branch.index
                        tol = s.duplicate_event_tol * max(solver.lam_scale, abs(bif.lam))
                        if not any(o.branch == bif.branch and o.kind == bif.kind and abs(o.lam - bif.lam) <= tol
                                   for o in self.bifurcations):
                            self.bifurcations.append(bif)
            branch.points.append(nxt)
            if out:
                stop_reason = f"reached {problem.parameter} = {nxt.lam:.6g}"
                break
            if len(branch.points) > CLOSED_LOOP_MIN_POINTS and _passes(solver, z_first, t_first, z_cur,
                                                                       solver.z_of(nxt), step):
                stop_reason = f"{CLOSED_LOOP} at {problem.parameter} = {nxt.lam:.6g}"
                break
            shorter = _shorter_period(nxt, problem.multiple, solver.sigma, 1e3 * s.newton_tol, prev=cur)
            if shorter is not None:
                what = "single-period" if shorter == 1 else f"period-{shorter}"
                stop_reason = f"rejoined the {what} branch at {problem.parameter} = {nxt.lam:.6g}"
                break
            ds = step * (1.5 if nxt.newton_iterations <= s.target_newton - 1
                         else (1.0 if nxt.newton_iterations <= s.target_newton + 1 else 0.6))
            if step < s.hop_below and nxt.newton_iterations <= s.target_newton + 1:
                ds = 2.0 * step  # recover quickly from a collapse at a corner
            cur = nxt
            # a branch that crawls (the multiplier grows without bound towards a grazing orbit) is given up
            pts = branch.points
            if len(pts) > 30 and s.stall_arclength > 0.0:
                z_a = solver.z_of(pts[-30])
                if solver.norm(z_cur - z_a) < s.stall_arclength:
                    stop_reason = (f"stalled at {problem.parameter} = {cur.lam:.6g} (30 orbits within arclength "
                                   f"{s.stall_arclength:g}; max |mu| = {cur.max_multiplier:.3g})")
                    break
        else:
            stop_reason = f"max_points = {s.max_points} reached"
        return stop_reason

    def step(self, solver: ShootingSystem, cur: OrbitPoint, z_cur: np.ndarray, t: np.ndarray, step: float,
             max_ratio: float) -> OrbitPoint | None:
        """One predictor-corrector step of arclength ``step`` along t, or None.

        The corrector runs on the step grid of the predictor's parameter; when that fails and the grid
        differs from cur's (the map jumps where the step count n changes), on cur's grid: n is frozen across
        the change and the next step moves on to the new grid. A corrector that doubles back or lands more
        than ``max_ratio`` steps away (on another part of the curve) is rejected.
        """
        z_p = z_cur + step * t
        keys = [solver.pb.grid_key(z_p[-1])]
        if cur.key != keys[0]:
            keys.append(cur.key)
        for key in keys:
            try:
                nxt = solver.correct_point(z_p, t, key=key)
            except ShootingError:
                continue
            dz = solver.z_of(nxt) - z_cur
            if float(np.sum(solver.weights() * dz * t)) > 0.0 and solver.norm(dz) <= max_ratio * step:
                return nxt
        return None

    def hop(self, solver: ShootingSystem, cur: OrbitPoint, z_cur: np.ndarray,
            points: list[OrbitPoint]) -> OrbitPoint | None:
        """Step past a corner of the piecewise-smooth map where the arclength step collapsed.

        Tries the tangent and the secant through the previous point with the steps of ``settings.hop_steps``;
        a point is accepted when the corrector converges (within corner_tol), lands near the predictor and
        does not lie on the part of the branch already traced. The point is flagged non-smooth.
        """
        dirs = [cur.tangent]
        if len(points) >= 2:
            z_prev = solver.z_of(points[-2])
            sec = z_cur - z_prev
            if solver.norm(sec) > 0.0:
                dirs.append(sec / solver.norm(sec))
        old = [solver.z_of(p) for p in points[-40:-1]]
        for d in self.s.hop_steps:
            for t in dirs:
                nxt = self.step(solver, cur, z_cur, t, d, 1.5)
                if nxt is None:
                    continue
                z = solver.z_of(nxt)
                if old and min(solver.norm(z - o) for o in old) < 0.5 * d:
                    continue
                # orient the tangent along the hop
                if float(np.sum(solver.weights() * nxt.tangent * (z - z_cur))) < 0.0:
                    nxt.tangent = -nxt.tangent
                    nxt.tangent_lam = -nxt.tangent_lam
                nxt.smooth = False
                return nxt
        return None

    def switch_period_doubling(self, problem: PeriodicProblem, bif: Bifurcation, lam_range) -> Branch | None:
        """Start and follow the doubled-period branch at a located period doubling."""
        if 2 * problem.multiple > self.s.max_multiple:
            return None
        at = bif.point
        mu, vecs = np.linalg.eig(at.monodromy)
        i = int(np.argmin(np.abs(mu + 1.0)))
        child = problem.with_multiple(2 * problem.multiple)
        solver = self.solver(child)
        z0 = solver.z_of(at)
        # the critical eigenvector, carried along the segments (it changes sign after each parent period)
        _, jacs = solver.residual(z0[:-1], at.lam, at.key, True)
        vecs_k = [np.real(vecs[:, i]) / solver.sigma]
        for k in range(solver.segments - 1):
            vecs_k.append(jacs[k] @ vecs_k[-1])
        t = np.concatenate([np.ravel(vecs_k), [0.0]])
        t /= solver.norm(t)
        for ds in (0.01, 0.03, 0.1):
            try:
                pt = solver.correct_point(z0 + ds * t, t)
            except ShootingError:
                continue
            if _shorter_period(pt, child.multiple, solver.sigma, 1e-6) is None:
                if on_known_branch(self.branches, pt.lam, child.multiple, pt.y, solver.sigma, exact=True):
                    return None  # the doubled branch is already followed (e.g. from its other end)
                pt.metrics = child.metrics(pt.y, pt.lam, pt.key)
                # both ways from the first orbit: back to this doubling (the corrector may land well away from
                # it) and on; each stops where it passes through a single-period orbit
                branch = self.new_branch(child, pt, lam_range, both=True, parent=bif.branch, t_start=t)
                bif.child_branch = branch.index
                return branch
        return None


def continue_branch(problem: PeriodicProblem, start: OrbitPoint | np.ndarray, lam_start: float, lam_stop: float, *,
                    settings: ContinuationSettings | None = None, transient_periods: int = 0) -> ContinuationResult:
    """Continue the branch through the orbit at lam_start (given or solved from a state) towards lam_stop.

    The branch runs until it leaves [min(lam_start, lam_stop), max(...)] (its last point lies on the bound),
    through any folds on the way. Located period doublings start doubled-period branches when
    ``settings.follow_period_doubling`` (up to ``settings.max_multiple``).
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
    follow_doublings(runner, problem, lam_range)
    return ContinuationResult(problem=problem, settings=settings, branches=runner.branches,
                              bifurcations=runner.bifurcations, wall_time_s=time.perf_counter() - t0,
                              evaluations=runner.evaluations)


def follow_doublings(runner: BranchFollower, problem: PeriodicProblem, lam_range) -> None:
    """Follow the doubled-period branch of every located period doubling not yet covered (cascades included)."""
    if not runner.s.follow_period_doubling:
        return
    done = 0
    while done < len(runner.bifurcations):
        bif = runner.bifurcations[done]
        done += 1
        if bif.kind != "period_doubling" or bif.followed or _lands_on_child(runner, bif):
            continue
        bif.followed = True
        parent = runner.branches[bif.branch]
        runner.switch_period_doubling(problem.with_multiple(parent.multiple), bif, lam_range)


def _lands_on_child(runner: BranchFollower, bif: Bifurcation) -> bool:
    """Whether a doubled branch already followed ends at this period doubling."""
    for b in runner.branches:
        if b.parent == bif.branch and b.points and b.multiple == 2 * runner.branches[bif.branch].multiple:
            if abs(b.points[-1].lam - bif.lam) < 5e-3 and "rejoined" in b.stop_reason:
                return True
    return False


def on_known_branch(branches: list[Branch], omega_h: float, multiple: int, y: np.ndarray, sigma: np.ndarray,
                     rel: float = 0.03, exact: bool = False) -> bool:
    """Whether the orbit through y at omega_h lies on a branch found so far (state interpolated along it).

    Branches whose period divides ``multiple`` count, or with ``exact`` only those of that very period; a
    subharmonic orbit counts in any of its phases.
    """
    size = float(np.linalg.norm(y / sigma))
    for b in branches:
        if (b.multiple != multiple) if exact else (multiple % b.multiple):
            continue
        pts = b.points
        for p0, p1 in zip(pts[:-1], pts[1:]):
            if not min(p0.lam, p1.lam) <= omega_h <= max(p0.lam, p1.lam):
                continue
            frac = 0.0 if p1.lam == p0.lam else (omega_h - p0.lam) / (p1.lam - p0.lam)
            for k in _phases(p0, p1, b.multiple):
                guess = p0.states[k] + frac * (p1.states[k] - p0.states[k]) if k else p0.y + frac * (p1.y - p0.y)
                if float(np.linalg.norm((guess - y) / sigma)) <= rel * size:
                    return True
    return False


def _phases(p0: OrbitPoint, p1: OrbitPoint, multiple: int) -> list[int]:
    """Segment indices of the excitation-period starts of a subharmonic orbit (its phase-0 states of the
    orbit shifted by whole periods, which are fixed points of the same map); [0] when not available."""
    if multiple == 1 or p0.states is None or p1.states is None or p0.states.shape != p1.states.shape:
        return [0]
    per_period = p0.states.shape[0] // multiple
    return [d * per_period for d in range(multiple)]
