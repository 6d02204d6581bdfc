"""The frequency response of a parameter set: a primary branch, branches seeded from the sweeps, duplicates merged.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ..model.parameters import Parameters
from .attractors import AttractorSettings, attractor_seeds, default_seed_grid
from .continuation.branches import BranchFollower, on_known_branch
from .continuation.problem import PeriodicProblem, ShootingError
from .continuation.results import Branch, ContinuationResult
from .continuation.settings import ContinuationSettings
from .continuation.shooting import solve_orbit
from .continuation.switching import follow_bifurcations
from .continuation.transmission import TransmissionProblem, to_reduced
from .point_runner import Carry, StepGrid, SweepPoint, sweep_loop
from .protocol import SweepSettings

__all__ = ["SweepState", "sweep_states", "continue_response"]


@dataclass
class SweepState:
    """A sweep point with the reduced state it ended in, shifted on to excitation phase 0."""

    omega_h: float
    y: np.ndarray
    row: dict[str, float]
    period_multiple: int | None = None
    """Smallest k in (1, 2, 4) with |P_k(y) - y|/scale below the periodicity tolerance, else None."""
    periodicity_residual: float = math.inf


def sweep_states(p: Parameters | None = None, direction: str = "up", *, settings: SweepSettings | None = None,
                 periodicity_tol: float = 1e-3, multiples: Sequence[int] = (1, 2, 4)) -> list[SweepState]:
    """Run a sweep exactly as :func:`twospeed.analysis.sweep.sweep` and keep every point's end state.

    Each state is integrated on (a copy) to the next start of the excitation table so it is directly an
    initial guess of :func:`solve_orbit`; ``period_multiple`` tells whether the sweep point looks periodic.
    """
    p = Parameters() if p is None else p
    settings = SweepSettings() if settings is None else settings
    grid = StepGrid(p, settings)
    problem = TransmissionProblem(p, settings=settings)
    sigma = problem.scale()

    def seed(point: SweepPoint) -> SweepState:
        row = point.record()
        phase0 = Carry(point.carry.state.copy(), point.carry.period_index)
        point.speed.to_common_boundary(phase0)
        y = to_reduced(phase0.state, grid.vector)
        st = SweepState(omega_h=point.omega_h, y=y, row=row)
        n = point.speed.n
        for k in multiples:
            try:
                y_k, _ = problem.with_multiple(k).evaluate(y, point.omega_h, n, False)
            except ShootingError:
                break
            res = float(np.max(np.abs((y_k - y) / sigma)))
            st.periodicity_residual = min(st.periodicity_residual, res)
            if res < periodicity_tol:
                st.period_multiple = k
                break
        return st

    return list(sweep_loop(grid, settings.grid(direction), seed))


def _fraction_on(branch: Branch, other: Branch, sigma: np.ndarray, rel: float = 0.05,
                 problem: PeriodicProblem | None = None) -> float:
    """Fraction of branch's orbits that lie on other (state interpolated along other's segments in lam).

    With ``problem`` (the single-period problem), an orbit of k > 1 excitation periods also counts when one
    of its phase-shifted states P^j(y), j < k, lies on other: the same orbit sampled at another period start.
    """
    if not branch.points or len(other.points) < 2:
        return 0.0
    lam = other.lam
    ys = np.array([p.y for p in other.points]) / sigma
    lo, hi = np.minimum(lam[:-1], lam[1:]), np.maximum(lam[:-1], lam[1:])
    on = 0
    for pt in branch.points:
        idx = np.flatnonzero((lo <= pt.lam + 1e-12) & (pt.lam - 1e-12 <= hi))
        if not idx.size:
            continue
        d = lam[idx + 1] - lam[idx]
        frac = np.where(d == 0.0, 0.0, (pt.lam - lam[idx]) / np.where(d == 0.0, 1.0, d))
        guess = ys[idx] + frac[:, None] * (ys[idx + 1] - ys[idx])
        y = pt.y
        for j in range(branch.multiple if problem is not None else 1):
            if j:
                try:
                    y, _ = problem.evaluate(y, pt.lam, pt.key, False)
                except ShootingError:
                    break
            u = y / sigma
            if float(np.min(np.linalg.norm(guess - u, axis=1))) <= rel * float(np.linalg.norm(u)):
                on += 1
                break
    return on / len(branch.points)


def _merge_duplicates(runner: BranchFollower, sigma: np.ndarray, problem: PeriodicProblem,
                      overlap: float = 0.9) -> None:
    """Drop branches that (to ``overlap`` of their orbits) lie on a longer branch of the same period.

    Sweep seeds on parts of a curve that one continuation could not pass (a corner, a stall) start branches
    that later runs through the corner cover again. Their bifurcations move to the branch that covers them,
    unless that branch already has one of the same kind within 2e-3 in the parameter. Branches born at +1
    crossings stay: their orbits are new by construction, however close to their parent's (0.1 % for a
    narrow pitchfork bubble).
    """
    branches = runner.branches
    order = sorted(range(len(branches)), key=lambda i: -len(branches[i].points))
    dropped: dict[int, int] = {}
    for i in order[::-1]:  # shortest first
        b = branches[i]
        if b.parent is not None and branches[b.parent].multiple == b.multiple:
            continue  # born by branch switching: new orbits by construction, however close to their parent
        for j in order:
            if j == i or j in dropped or branches[j].multiple != b.multiple:
                continue
            if len(branches[j].points) < len(b.points):
                continue
            if _fraction_on(b, branches[j], sigma, problem=problem.with_multiple(1)) >= overlap:
                dropped[i] = j
                break
    if not dropped:
        return

    def final(i: int) -> int:
        while i in dropped:
            i = dropped[i]
        return i

    keep = [i for i in range(len(branches)) if i not in dropped]
    new_index = {old: k for k, old in enumerate(keep)}
    bifs = []
    for bif in runner.bifurcations:
        target = final(bif.branch)
        if bif.branch in dropped and any(o.branch == target and o.kind == bif.kind and abs(o.lam - bif.lam) < 2e-3
                                         for o in runner.bifurcations):
            continue
        bif.branch = target
        bifs.append(bif)
    for bif in bifs:
        bif.branch = new_index[bif.branch]
        if bif.child_branch is not None:
            bif.child_branch = new_index[final(bif.child_branch)]
    out = []
    for old in keep:
        b = branches[old]
        b.index = new_index[old]
        if b.parent is not None:
            b.parent = new_index[final(b.parent)]
        out.append(b)
    runner.branches[:] = out
    runner.bifurcations[:] = bifs


def _start_orbit(problem: TransmissionProblem, lam: float, settings: ContinuationSettings, transient_periods: int):
    """The first orbit: Newton from the static state after a transient; if that fails, after a longer transient
    and with 1, 2 and 4 excitation periods (the attractor may be a subharmonic)."""
    try:
        y0 = problem.initial_state(lam, transient_periods)
        return solve_orbit(problem, y0, lam, settings=settings, metrics=False), problem
    except ShootingError as exc:
        error = exc
    y0 = problem.initial_state(lam, max(10 * transient_periods, 200))
    for k in (1, 2, 4):
        pb = problem.with_multiple(k)
        try:
            return solve_orbit(pb, y0, lam, settings=settings, metrics=False), pb
        except ShootingError as exc:
            error = exc
    raise error


def _seed_from_attractors(runner: BranchFollower, problem: TransmissionProblem, lam_range: tuple[float, float],
                          omega_hs: Sequence[float] | None, settings: AttractorSettings | None) -> None:
    """A branch, continued both ways, through every attractor found that lies on no branch so far."""
    grid = default_seed_grid(*lam_range) if omega_hs is None else list(omega_hs)
    sigma = problem.scale()

    def is_known(omega_h: float, y: np.ndarray, multiple: int) -> bool:
        return on_known_branch(runner.branches, omega_h, multiple, y, sigma, rel=0.1)

    for pb, pt in attractor_seeds(problem, grid, settings=settings, newton=runner.s, is_known=is_known):
        if on_known_branch(runner.branches, pt.lam, pb.multiple, pt.y, sigma):
            continue
        n_bif = len(runner.bifurcations)
        runner.new_branch(pb, pt, lam_range, both=True)
        if len(runner.bifurcations) > n_bif:
            follow_bifurcations(runner, problem, lam_range)


def continue_response(p: Parameters | None = None, *, omega_h_start: float = 0.1, omega_h_stop: float = 2.5,
                      settings: ContinuationSettings | None = None, grid: SweepSettings | None = None,
                      seed_from_sweeps: bool = True, max_seeds: int = 12,
                      transient_periods: int = 20, segments_per_period: int | None = None,
                      seed_from_attractors: bool = True, attractor_omega_h: Sequence[float] | None = None,
                      attractor_settings: AttractorSettings | None = None) -> ContinuationResult:
    """The frequency response of a parameter set in omega_h: every branch reachable from the start and the sweeps.

    The primary branch starts at omega_h_start from the static state (after ``transient_periods`` excitation
    periods) and is continued to omega_h_stop through every fold. With ``seed_from_sweeps``, up and down
    sweeps over the same range (docs/model.md section 7, ``grid``'s step) are run too; each of their points that
    is periodic (period 1, 2 or 4 excitation periods) but lies on no branch found so far seeds a new branch,
    continued both ways (at most ``max_seeds``). Period doublings start doubled-period branches.
    With ``seed_from_attractors``, every stable orbit that :func:`twospeed.analysis.attractors.atlas_point`
    finds at ``attractor_omega_h`` (default: every 0.1 inside the range) and that lies on no branch found so
    far seeds a branch too: the coexisting orbits that neither sweep's history leads to.
    ``segments_per_period``: shooting segments per excitation period (default: one per mesh period).
    """
    p = Parameters() if p is None else p
    settings = ContinuationSettings() if settings is None else settings
    grid = SweepSettings(omega_h_start=omega_h_start, omega_h_stop=omega_h_stop) if grid is None else grid
    t0 = time.perf_counter()
    problem = TransmissionProblem(p, settings=grid, segments_per_period=segments_per_period)
    runner = BranchFollower(settings)
    lam_range = (omega_h_start, omega_h_stop)
    first, start_problem = _start_orbit(problem, omega_h_start, settings, transient_periods)
    runner.new_branch(start_problem, first, lam_range, direction=1.0)
    follow_bifurcations(runner, problem, lam_range)
    if seed_from_sweeps:
        seeds = 0
        sweep_grid = dataclasses.replace(grid, omega_h_start=omega_h_start, omega_h_stop=omega_h_stop)
        for direction in ("up", "down"):
            for st in sweep_states(p, direction, settings=sweep_grid):
                if seeds >= max_seeds:
                    break
                if st.period_multiple is None or on_known_branch(runner.branches, st.omega_h, st.period_multiple,
                                                                  st.y, problem.scale(), rel=0.1):
                    continue
                pb = problem.with_multiple(st.period_multiple)
                try:
                    pt = solve_orbit(pb, st.y, st.omega_h, settings=settings, metrics=True)
                except ShootingError:
                    continue
                if on_known_branch(runner.branches, st.omega_h, st.period_multiple, pt.y, problem.scale()):
                    continue
                seeds += 1
                n_bif = len(runner.bifurcations)
                runner.new_branch(pb, pt, lam_range, both=True)
                if len(runner.bifurcations) > n_bif:
                    follow_bifurcations(runner, problem, lam_range)
    if seed_from_attractors:
        _seed_from_attractors(runner, problem, lam_range, attractor_omega_h, attractor_settings)
    _merge_duplicates(runner, problem.scale(), problem)
    return ContinuationResult(problem=problem, settings=settings, branches=runner.branches,
                              bifurcations=runner.bifurcations, wall_time_s=time.perf_counter() - t0,
                              evaluations=runner.evaluations)
