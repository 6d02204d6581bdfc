"""Switching events along a branch: detected between two orbits, located on the arclength, named, and merged with
the stability change they cause.

The RK4 map of a model with backlash and a one-way clutch is piecewise smooth: where an orbit grazes a switching
surface (a mesh's backlash edge or back flank, the clutch's engagement surface), an interval of contact loss,
back-flank contact or overrun appears or vanishes along it, and the map's Jacobian changes fast or jumps
(grazing bifurcation theory: a square-root term in the discontinuity map of a discontinuous law such as the
clutch's damper, a 3/2-power one where only the stiffness switches). The continuation itself needs no
restart there - the map holds every event sequence - so the branch goes on past the event; what this module
adds is *where* and *what*: each transition of :func:`twospeed.analysis.continuation.events.transitions`
between two consecutive orbits is located by regula falsi on its grazing test function (the extremum that
crossed 0) along the arclength, and reported as a bifurcation of the event's kind. A stability change in the
same step that a multiplier passing +1 without a fold explains (a ``branch_point``) is that event's doing and
is reported as one transition of the event's kind, with the multiplier in its detail.
"""

from __future__ import annotations

import math

from .events import TRANSITION_KINDS, EventSignature, Transition, event_signature, match_window, transitions
from .problem import PeriodicProblem, ShootingError
from .results import Bifurcation, OrbitPoint
from .settings import ContinuationSettings
from .shooting import ShootingSystem

__all__ = ["signature_of", "locate_transitions", "merge_with_stability", "name_jumps"]

_NO_MULTIPLIER = complex(math.nan, math.nan)


def signature_of(problem: PeriodicProblem, pt: OrbitPoint) -> EventSignature | None:
    """The orbit's event signature, computed once (None for a problem without switching samples)."""
    if pt.events is None and hasattr(problem, "switching"):
        pt.events = event_signature(problem.switching(pt.y, pt.lam, pt.key))
    return pt.events


def _groups(found: list[Transition]) -> list[list[Transition]]:
    """Transitions of one step that are one event: the same element, regime and change with the same values
    (to 1e-9 relative) - a pattern that repeats along the orbit grazes at every repetition at once."""
    groups: list[list[Transition]] = []
    for t in found:
        for g in groups:
            u = g[0]
            if ((u.element, u.regime, u.change) == (t.element, t.regime, t.change)
                    and math.isclose(u.value_before, t.value_before, rel_tol=1e-9, abs_tol=1e-300)
                    and math.isclose(u.value_after, t.value_after, rel_tol=1e-9, abs_tol=1e-300)):
                g.append(t)
                break
        else:
            groups.append([t])
    return groups


def _locate(solver: ShootingSystem, cur: OrbitPoint, nxt: OrbitPoint, step: float, t: Transition,
            solves: int) -> tuple[OrbitPoint, float | None]:
    """(orbit, None) at the transition by regula falsi (Illinois) on the extremum's value along the arclength from
    cur - bisection on the interval count when no extremum is tracked - in ``solves`` corrector solves; without
    solves, (the nearer of cur and nxt, the parameter where the test function interpolated between them is 0)."""
    window = match_window(cur.events.steps)
    tracked = t.position >= 0
    count_before = cur.events.count(t.element, t.regime)

    def test(sig: EventSignature) -> float | None:
        """The extremum's value, or (untracked) +1 while the interval count is still cur's, else -1."""
        if tracked:
            return t.value(sig, window)
        return 1.0 if sig.count(t.element, t.regime) == count_before else -1.0

    lo, hi = 0.0, step
    f_lo, f_hi = (t.value_before, t.value_after) if tracked else (1.0, -1.0)
    if solves == 0:
        theta = f_lo / (f_lo - f_hi) if tracked else 0.5
        return (cur if theta <= 0.5 else nxt).copy(), cur.lam + theta * (nxt.lam - cur.lam)
    best, best_f = None, math.inf
    base = solver.z_of(cur)
    side = 0
    for _ in range(solves):
        s = lo + (hi - lo) * f_lo / (f_lo - f_hi) if tracked else 0.5 * (lo + hi)
        try:
            pt = solver.correct_point(base + s * cur.tangent, cur.tangent)
        except ShootingError:
            break
        f = test(signature_of(solver.pb, pt))
        if f is None:
            break
        if abs(f) < best_f:
            best, best_f = pt, abs(f)
        if (f >= 0.0) == (f_lo >= 0.0):
            lo, f_lo = s, f
            if side == -1:
                f_hi *= 0.5  # Illinois: a stale end's value is halved so that the bracket shrinks from both sides
            side = -1
        else:
            hi, f_hi = s, f
            if side == 1:
                f_lo *= 0.5
            side = 1
    if best is None:
        return _locate(solver, cur, nxt, step, t, 0)
    best.metrics = solver.pb.metrics(best.y, best.lam, best.key)
    return best, None


def locate_transitions(solver: ShootingSystem, cur: OrbitPoint, nxt: OrbitPoint, step: float,
                       settings: ContinuationSettings, *, solve: bool) -> list[Bifurcation]:
    """The switching events between the consecutive orbits cur and nxt (both with event signatures), located with
    ``settings.event_solves`` corrector solves each when ``solve`` (else interpolated)."""
    if cur.events is None or nxt.events is None:
        return []
    out = []
    for group in _groups(transitions(cur.events, nxt.events)):
        t = group[0]
        pt, lam = _locate(solver, cur, nxt, step, t, settings.event_solves if solve else 0)
        # in words as the parameter grows, whichever way the branch runs
        detail = (t.describe(reverse=nxt.lam < cur.lam) + f" with increasing {solver.pb.parameter}"
                  + (f" (x{len(group)} along the orbit)" if len(group) > 1 else ""))
        out.append(Bifurcation(kind=t.kind, branch=-1, point=pt, critical_multiplier=_NO_MULTIPLIER,
                               changes_stability=False, detail=detail, events=len(group), interpolated_lam=lam,
                               sides=(cur, nxt)))
    return out


def _jumped(bif: Bifurcation, settings: ContinuationSettings) -> bool:
    """Whether the located crossing's multiplier is still far from +1: it jumped across (a corner of the map),
    it did not pass continuously."""
    return abs(abs(bif.critical_multiplier) - 1.0) > settings.fold_multiplier_tol


def _take_over(bif: Bifurcation, event: Bifurcation, where: str = "") -> None:
    """The +1 crossing bif is the switching event's doing: named by it, with the multiplier in its detail."""
    crossing = f"a real multiplier passes +1 ({bif.critical_multiplier.real:.4g})"
    bif.detail = "; ".join(x for x in (event.detail + where, bif.detail, crossing) if x)
    bif.kind = event.kind
    bif.events = event.events


def merge_with_stability(stability: list[Bifurcation], events: list[Bifurcation]) -> list[Bifurcation]:
    """One list for a step: a +1 crossing without a fold (``branch_point``, ``subharmonic_doubling``) in a step
    with switching events becomes the transition nearest to it in the parameter, named by the event; a
    ``nonsmooth_fold`` keeps its kind and names the event in its detail."""
    events = list(events)
    out = []
    for bif in stability:
        if events and bif.kind in ("branch_point", "subharmonic_doubling", "nonsmooth_fold"):
            near = min(events, key=lambda e: abs(e.lam - bif.lam))
            if bif.kind == "nonsmooth_fold":
                bif.detail = "; ".join(x for x in (bif.detail, f"at {near.detail}") if x)
            else:
                events.remove(near)
                _take_over(bif, near)
        out.append(bif)
    return out + events


def name_jumps(listed: list[Bifurcation], settings: ContinuationSettings) -> list[Bifurcation]:
    """Name the +1 crossings of one branch whose multiplier jumped across +1 (a corner of the map, not a smooth
    passage) after the nearest switching event of the branch within ``settings.event_reach`` in the parameter,
    on either side (the grazing's square-root term makes the multiplier run steeply away from the grazing
    point, and it crosses +1 a little beside it); returns the events so taken over (to be listed once)."""
    taken: list[Bifurcation] = []
    for bif in listed:
        if bif.kind not in ("branch_point", "subharmonic_doubling") or not _jumped(bif, settings):
            continue
        pool = [e for e in listed if e.kind in TRANSITION_KINDS and not e.changes_stability and e not in taken
                and abs(e.lam - bif.lam) <= settings.event_reach]
        if pool:
            near = min(pool, key=lambda e: abs(e.lam - bif.lam))
            taken.append(near)
            _take_over(bif, near, f" at {near.lam:.6g}")
    return taken
