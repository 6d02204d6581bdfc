"""Branch following: pseudo-arclength steps, bifurcation tests and their location, switching events along the way."""

from __future__ import annotations

import math

import numpy as np

from .events import TRANSITION_KINDS
from .nonsmooth import locate_transitions, merge_with_stability, name_jumps, signature_of
from .problem import PeriodicProblem, ShootingError
from .results import Bifurcation, Branch, OrbitPoint
from .settings import ContinuationSettings
from .shooting import ShootingSystem, doubled_pattern

__all__ = ["BranchFollower", "on_known_branch", "shorter_period"]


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


def shorter_period(pt: OrbitPoint, multiple: int, sigma: np.ndarray, tol: float,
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
REJOINED = "ran onto"
REJOIN_TOL = 1e-3
"""A branch stops where it runs onto a branch of its period followed before (one born by branch switching onto
another born beside it, a seed's onto the curve of an earlier seed): an orbit within this of theirs (relative to
its size, interpolated) is checked exactly (:meth:`BranchFollower.rejoined`)."""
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


def _test_function(test: str, a: OrbitPoint, b: OrbitPoint, unit_tol: float):
    """The continuous test function of a test between a and b: d lam/ds for 'fold'; for 'stability' |mu| - 1 of
    the multiplier that crosses (the (k+1)-th largest, k the smaller of the two unstable counts)."""
    if test == "fold":
        return lambda pt: pt.tangent_lam
    k = min(_n_unstable(a, unit_tol), _n_unstable(b, unit_tol))
    return lambda pt: float(abs(pt.multipliers[min(k, pt.multipliers.size - 1)])) - 1.0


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


def _nearest_on(branch: Branch, pt: OrbitPoint, sigma: np.ndarray) -> tuple[float, OrbitPoint, OrbitPoint, float]:
    """(relative distance, p0, p1, frac): pt's state against branch's interpolated linearly in the parameter
    between its consecutive orbits p0, p1 (at frac from p0); distance inf where branch does not reach pt.lam."""
    lam = branch.lam
    if lam.size < 2:
        return math.inf, pt, pt, 0.0
    lo, hi = lam[:-1], lam[1:]
    idx = np.flatnonzero((np.minimum(lo, hi) <= pt.lam) & (pt.lam <= np.maximum(lo, hi)))
    if not idx.size:
        return math.inf, pt, pt, 0.0
    ys = np.array([branch.points[i].y for i in np.concatenate([idx, idx + 1])]) / sigma
    span = hi[idx] - lo[idx]
    frac = np.where(span == 0.0, 0.0, (pt.lam - lo[idx]) / np.where(span == 0.0, 1.0, span))
    guess = ys[:idx.size] + frac[:, None] * (ys[idx.size:] - ys[:idx.size])
    u = pt.y / sigma
    dist = np.linalg.norm(guess - u, axis=1)
    k = int(np.argmin(dist))
    return (float(dist[k]) / float(np.linalg.norm(u)), branch.points[idx[k]], branch.points[idx[k] + 1],
            float(frac[k]))


def _name_doubled_pattern(solver: ShootingSystem, bif: Bifurcation) -> None:
    """A branch point whose critical eigenvector changes sign after d of the m segments is a
    ``subharmonic_doubling``: the orbit's d-segment pattern doubles (see :func:`.shooting.doubled_pattern`)."""
    direction, _ = solver.critical_direction(bif.point, 1.0)
    d = doubled_pattern(direction, solver.segments, solver.dim)
    if d is None:
        return
    m = solver.segments
    bif.kind = "subharmonic_doubling"
    bif.detail = (f"the orbit's pattern of {d} of its {m} shooting segments doubles (multiplier over {d} "
                  f"segments about {-abs(bif.critical_multiplier) ** (d / m):.4f})")


class BranchFollower:
    """Follows branches of one run: their orbits, the bifurcations located on them, a shooting system per problem."""

    def __init__(self, settings: ContinuationSettings):
        self.s = settings
        self.cos_turn = math.cos(math.radians(settings.max_turn_deg))
        self.branches: list[Branch] = []
        self.bifurcations: list[Bifurcation] = []
        self.solvers: dict[int, ShootingSystem] = {}
        self._listed: dict[int, list[Bifurcation]] = {}
        """The bifurcations listed on each branch so far (the duplicate test looks at its branch's only)."""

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
        """Regula falsi (Illinois) along the arclength from a (tangent a.tangent) for the test ('fold' |
        'stability'), to the resolution of ``settings.bisection_steps`` bisections (ds / 2^steps).

        The test function is d lam/ds (fold) or |mu| - 1 of the multiplier that crosses (stability); the side
        each new orbit lies on is decided by the test itself, and a test function that disagrees with it (a
        multiplier jumping at a corner of the map) turns the iteration into bisection. A change of stability
        between two unstable orbits (a second multiplier leaving the unit circle) is not refined: it is listed
        at b, within one step.
        """
        if test == "fold" and _index(a) == _index(b):
            # d lam/ds changed sign but det(M - I) did not: no turning point of the orbit family, an artefact
            # of a corner of the map or of a change of the step count n between a and b
            return []
        base = solver.z_of(a)
        lo, hi = 0.0, ds
        lo_pt, hi_pt = a, b
        refine = test == "fold" or a.stable_with(self.s.unit_tol) or b.stable_with(self.s.unit_tol)
        value = _test_function(test, a, b, self.s.unit_tol)
        f_lo, f_hi = value(a), value(b)
        secant = f_lo * f_hi < 0.0
        side = 0
        for _ in range(self.s.bisection_steps if refine else 0):
            if hi - lo <= ds * 0.5**self.s.bisection_steps:
                break
            mid = lo + (hi - lo) * f_lo / (f_lo - f_hi) if secant else 0.5 * (lo + hi)
            try:
                pt = solver.correct_point(base + mid * a.tangent, a.tangent)
            except ShootingError:
                break
            f = value(pt)
            if test in _events(a, pt, self.s.unit_tol):
                secant = secant and f * f_lo < 0.0
                hi, hi_pt, f_hi = mid, pt, f
                if side == 1:
                    f_lo *= 0.5  # Illinois: the stale end's value is halved so that the bracket shrinks both ways
                side = 1
            else:
                secant = secant and f * f_hi < 0.0
                lo, lo_pt, f_lo = mid, pt, f
                if side == -1:
                    f_hi *= 0.5
                side = -1
        found = []
        at = hi_pt
        if at is b:
            at = b.copy()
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
        out = [Bifurcation(kind=k, branch=-1, point=at, critical_multiplier=c, changes_stability=changes,
                           sides=(a, b)) for k, c in found]
        for bif in out:
            if bif.kind == "branch_point":
                _name_doubled_pattern(solver, bif)
        return out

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
            back = self.run_branch(problem, first.copy(), lam_range, -direction, branch,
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
                self.name_jumps(branch)
                return branch
            reason = self.run_branch(problem, first, lam_range, direction, branch, t_start)
            branch.points = back_points[:-1] + branch.points
            branch.stop_reason = f"backward: {back}; forward: {reason}"
        else:
            branch.stop_reason = self.run_branch(problem, first, lam_range, direction, branch, t_start)
        self.name_jumps(branch)
        return branch

    def name_jumps(self, branch: Branch) -> None:
        """Once a branch is done: its +1 crossings that jumped beside a switching event are named by it
        (:func:`.nonsmooth.name_jumps`; the event is listed once, as the crossing)."""
        listed = self._listed.get(branch.index, [])
        taken = name_jumps(listed, self.s) if self.s.locate_events else []
        if taken:
            for kept in (self.bifurcations, listed):
                kept[:] = [b for b in kept if b not in taken]

    def run_branch(self, problem: PeriodicProblem, first: OrbitPoint, lam_range: tuple[float, float],
                   direction: float, branch: Branch, t_start: np.ndarray | None = None) -> str:
        """Continue from first, appending to branch.points; returns why it stopped."""
        s = self.s
        solver = self.solver(problem)
        lo_lam, hi_lam = min(lam_range), max(lam_range)
        # tangent of the first point
        first.tangent = solver.tangent_at(solver.z_of(first), first.key, t_start, sign=direction)
        first.tangent_lam = float(first.tangent[-1])
        if s.locate_events:
            signature_of(problem, first)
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
            if step > s.turn_ds_min and cur.stable_with(s.unit_tol) != nxt.stable_with(s.unit_tol):
                # a stable orbit ends in this step: near a grazing corner a long step can land on another sheet
                # of the piecewise-smooth curve (on the standard set's isola at 1.82, 2 % off in ODTE1), so the
                # step is shortened until it is resolved
                ds = 0.5 * step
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
            self.record_step(solver, cur, nxt, step, branch)
            branch.points.append(nxt)
            if out:
                stop_reason = f"reached {problem.parameter} = {nxt.lam:.6g}"
                break
            if len(branch.points) > CLOSED_LOOP_MIN_POINTS and _passes(solver, z_first, t_first, z_cur,
                                                                       solver.z_of(nxt), step):
                stop_reason = f"{CLOSED_LOOP} at {problem.parameter} = {nxt.lam:.6g}"
                break
            joined = self.rejoined(solver, branch, nxt)
            if joined is not None:
                stop_reason = f"{REJOINED} a branch followed before at {problem.parameter} = {nxt.lam:.6g}"
                break
            shorter = shorter_period(nxt, problem.multiple, solver.sigma, 1e3 * s.newton_tol, prev=cur)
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

    def rejoined(self, solver: ShootingSystem, branch: Branch, pt: OrbitPoint) -> int | None:
        # (the index is the one at this time: a run's later merging of duplicates renumbers branches)
        """The branch of the same period followed before that the orbit pt of branch lies on, or None.

        A candidate within REJOIN_TOL of pt (interpolated) is confirmed by Newton at pt's parameter from the
        candidate's interpolated segment states: pt lies on it when that orbit is pt's to 1e3 newton_tol (a
        pitchfork's new orbits can lie closer to the parent than the interpolation's error)."""
        if len(branch.points) <= CLOSED_LOOP_MIN_POINTS:
            return None
        for other in self.branches:
            if other is branch or other.multiple != branch.multiple:
                continue
            dist, p0, p1, frac = _nearest_on(other, pt, solver.sigma)
            if dist > REJOIN_TOL or p0.states is None or p1.states is None:
                continue
            guess = ((p0.states + frac * (p1.states - p0.states)) / solver.sigma).ravel()
            try:
                orbit = solver.fixed_point(guess, pt.lam, pt.key, metrics=False)
            except ShootingError:
                continue
            if float(np.max(np.abs((orbit.y - pt.y) / solver.sigma))) < 1e3 * self.s.newton_tol:
                return other.index
        return None

    def record_step(self, solver: ShootingSystem, cur: OrbitPoint, nxt: OrbitPoint, step: float,
                    branch: Branch) -> None:
        """The bifurcations between the consecutive orbits cur and nxt of branch: stability changes and folds,
        switching events (merged with the stability change they explain), located and listed once."""
        s = self.s
        if s.locate_events:
            signature_of(solver.pb, nxt)
        if not s.locate_bifurcations:
            return
        found = []
        tests = _events(cur, nxt, s.unit_tol)
        for test in tests:
            if test == "stability" and "fold" in tests and _is_fold_crossing(cur, nxt, s.unit_tol):
                continue  # the +1 crossing of the fold itself
            found.extend(self.locate(solver, cur, nxt, step, test))
        if s.locate_events:
            # solved where a stable orbit ends (an event there may be how it ends), else interpolated
            solve = cur.stable_with(s.unit_tol) != nxt.stable_with(s.unit_tol) or not s.interpolate_events
            found = merge_with_stability(found, locate_transitions(solver, cur, nxt, step, s, solve=solve))
        listed = self._listed.setdefault(branch.index, [])
        for bif in found:
            bif.branch = branch.index
            tol = s.duplicate_event_tol * max(solver.lam_scale, abs(bif.lam))
            if not any(o.kind == bif.kind and abs(o.lam - bif.lam) <= tol
                       and (o.detail == bif.detail or o.kind not in TRANSITION_KINDS) for o in listed):
                self.bifurcations.append(bif)
                listed.append(bif)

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
