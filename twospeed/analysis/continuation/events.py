"""The event signature of a periodic orbit: where along it each element switches regime, and how that changes.

The element laws are piecewise (docs/model.md section 4): a mesh is in drive-flank contact (q > b), has lost
contact (|q| <= b) or touches its back flank (q < -b); the one-way clutch is engaged or overruns. An orbit's
*event signature* lists, along the RK4 steps of one orbit period, the intervals of every non-default regime
(``contact_loss`` and ``back_contact`` of each mesh, ``overrun`` of the clutch), with the step-end states
the kernels' own metrics count (the fractions equal the sweep metrics ``contact_loss1``, ``back_contact1``,
``overrun`` ...).

Each regime comes from a *switching function* g sampled at the step ends, the regime holding where g >= 0:
b - |q| for contact loss, -b - q for back-flank contact, and the clutch law's own switching coordinate
(-d under the displacement law, -d' under the velocity law) for overrunning. The problems provide the
samples (:meth:`TransmissionProblem.switching`, :meth:`BacklashOscillator.switching`) from the compiled
integration of the orbit; this module only reads them.

Between two orbits (neighbours on a branch, or attractors at neighbouring parameters) a regime whose
number of intervals changes is a *transition*: its kind names the switching surface the orbit grazed
(:data:`TRANSITION_KINDS`). Each local extremum of g, refined between the samples by the parabola through the
extreme sample and its neighbours, is a continuous grazing test function: a maximum crosses 0 where an
interval of the regime begins to exist, a minimum inside an interval where the interval splits (grazing
bifurcation theory: the orbit touches the switching surface tangentially there). The *margin* of a regime
is its largest maximum: < 0 when the regime never occurs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

__all__ = [
    "Regime",
    "TransitionKind",
    "REGIMES",
    "TRANSITION_KINDS",
    "SwitchingSamples",
    "Interval",
    "Extrema",
    "EventSignature",
    "Transition",
    "event_signature",
    "match_window",
    "transitions",
]

Regime = Literal["contact_loss", "back_contact", "overrun"]
REGIMES: tuple[str, ...] = ("contact_loss", "back_contact", "overrun")

TransitionKind = Literal["grazing", "back_flank_grazing", "clutch_switching"]
TRANSITION_KINDS: tuple[str, ...] = ("grazing", "back_flank_grazing", "clutch_switching")
"""``grazing``: contact loss at a mesh appears or vanishes (the orbit grazes the backlash edge q = b);
``back_flank_grazing``: back-flank contact appears or vanishes (q = -b); ``clutch_switching``: the clutch's
overrun intervals change (the orbit grazes its engagement surface)."""

_KIND_OF_REGIME: dict[str, str] = {"contact_loss": "grazing", "back_contact": "back_flank_grazing",
                                   "overrun": "clutch_switching"}


@dataclass(frozen=True)
class SwitchingSamples:
    """Switching functions of an orbit at its RK4 step ends: ``values[(element, regime)]`` (steps,), >= 0 in
    the regime, in the unit of ``units[(element, regime)]`` (m for meshes, rad or rad/s for the clutch)."""

    steps: int
    step_s: float
    """Duration of one step (s, or the problem's time unit)."""
    values: dict[tuple[str, str], np.ndarray]
    units: dict[tuple[str, str], str]


@dataclass(frozen=True)
class Interval:
    """Steps start .. stop - 1 (modulo the orbit's steps: an interval may wrap past the period's end) in
    which the element is in the regime; step i is the state after RK4 step i."""

    element: str
    regime: str
    start: int
    stop: int

    @property
    def length(self) -> int:
        return self.stop - self.start


@dataclass(frozen=True)
class Extrema:
    """Local extrema of a periodic switching function: step positions, whether each is a maximum, values
    refined between the samples (a parabola through the extreme sample and its neighbours)."""

    positions: np.ndarray
    is_max: np.ndarray
    values: np.ndarray

    def counterparts(self, other: Extrema, steps: int, window: int) -> np.ndarray:
        """For each extremum here, the value of the nearest one of the same type on other (circularly, within
        window steps), NaN where there is none."""
        gap = np.abs(self.positions[:, None] - other.positions[None, :]) % steps
        gap = np.minimum(gap, steps - gap).astype(float)
        gap[self.is_max[:, None] != other.is_max[None, :]] = np.inf
        if not gap.size:
            return np.full(self.positions.size, np.nan)
        j = np.argmin(gap, axis=1)
        near = gap[np.arange(j.size), j] <= window
        return np.where(near, other.values[j], np.nan)

    def near(self, position: float, is_max: bool, steps: int, window: int) -> float | None:
        """The value of the extremum of the given type closest to position (circularly), within window steps."""
        same = np.flatnonzero(self.is_max == is_max)
        if not same.size:
            return None
        gap = np.abs(self.positions[same] - position) % steps
        gap = np.minimum(gap, steps - gap)
        i = int(np.argmin(gap))
        return float(self.values[same[i]]) if gap[i] <= window else None


@dataclass(frozen=True)
class EventSignature:
    """The intervals of every non-default regime along one orbit period, each regime's margin and extrema."""

    steps: int
    step_s: float
    intervals: tuple[Interval, ...]
    margins: dict[tuple[str, str], float] = field(default_factory=dict)
    """Largest switching function along the orbit (refined between samples); < 0: the regime never occurs."""
    units: dict[tuple[str, str], str] = field(default_factory=dict)
    extrema: dict[tuple[str, str], Extrema] = field(default_factory=dict, repr=False)

    @property
    def regimes(self) -> tuple[tuple[str, str], ...]:
        """The (element, regime) pairs this signature tracks, in the problem's order."""
        return tuple(self.margins)

    def of(self, element: str, regime: str) -> tuple[Interval, ...]:
        return tuple(iv for iv in self.intervals if iv.element == element and iv.regime == regime)

    def count(self, element: str, regime: str) -> int:
        """Intervals of the regime per orbit period."""
        return len(self.of(element, regime))

    def fraction(self, element: str, regime: str) -> float:
        """Fraction of the step ends in the regime (the sweep metric of the same name)."""
        return sum(iv.length for iv in self.of(element, regime)) / self.steps

    def counts(self) -> dict[tuple[str, str], int]:
        return {key: self.count(*key) for key in self.regimes}

    def key(self) -> tuple[int, ...]:
        """Interval counts in regime order: two orbits with different keys differ by an event."""
        return tuple(self.count(*k) for k in self.regimes)

    def describe(self) -> str:
        """One line: the count of intervals of every regime that occurs, e.g. 'mesh12 contact_loss x16'."""
        parts = [f"{e} {r} x{n}" for (e, r), n in self.counts().items() if n]
        return ", ".join(parts) if parts else "no events (full contact, clutch engaged)"


_REGIME_TEXT = {"contact_loss": "contact loss", "back_contact": "back-flank contact", "overrun": "overrun"}
_REVERSED = {"onset": "end", "end": "onset", "split": "merge", "merge": "split"}
_CHANGE_TEXT = {"onset": "begins", "end": "ends", "split": "splits (the element leaves it briefly)",
                "merge": "merges (a brief exit closes)"}


@dataclass(frozen=True)
class Transition:
    """One switching event that appears or vanishes between two orbits: a local extremum of a regime's switching
    function crosses 0 (the orbit grazes the switching surface there).

    ``change``: ``onset`` (a maximum rises through 0: a new interval of the regime), ``end`` (it falls below 0),
    ``split`` (a minimum inside an interval falls below 0: the interval splits in two) or ``merge`` (it rises
    through 0). ``value_before``/``value_after``: the extremum's value on the two orbits (the unit of the regime).
    """

    kind: str
    element: str
    regime: str
    change: str
    position: int
    """Step along the orbit where the extremum lies (on the first orbit)."""
    is_max: bool
    value_before: float
    value_after: float

    @property
    def appears(self) -> bool:
        """True when the regime gains an interval from the first orbit to the second."""
        return self.change in ("onset", "split")

    def value(self, signature: EventSignature, window: int) -> float | None:
        """The test function on another orbit: the value of the same extremum there (None if it is gone, or for
        an unmatched transition, ``position`` -1, which only the interval count locates)."""
        if self.position < 0:
            return None
        ex = signature.extrema.get((self.element, self.regime))
        return None if ex is None else ex.near(self.position, self.is_max, signature.steps, window)

    def describe(self, reverse: bool = False) -> str:
        """In words, from the first orbit to the second (``reverse``: from the second to the first)."""
        change = _REVERSED[self.change] if reverse else self.change
        return f"{self.element} {_REGIME_TEXT.get(self.regime, self.regime)} {_CHANGE_TEXT[change]}"


def _intervals(active: np.ndarray, element: str, regime: str) -> list[Interval]:
    """Maximal runs of True in a periodic boolean sequence (a run through the end joins the one at the start)."""
    n = active.size
    if not active.any():
        return []
    if active.all():
        return [Interval(element, regime, 0, n)]
    # rotate so that the sequence starts just after an inactive step: no run wraps
    first_off = int(np.argmin(active))
    rolled = np.roll(active, -first_off)
    edges = np.diff(np.concatenate([[0], rolled.astype(np.int8), [0]]))
    starts = np.flatnonzero(edges == 1)
    stops = np.flatnonzero(edges == -1)
    return [Interval(element, regime, int(a + first_off) % n, int(a + first_off) % n + int(b - a))
            for a, b in zip(starts, stops)]


def _extrema(g: np.ndarray) -> Extrema:
    """Local extrema of the periodic samples g, each refined to the vertex of the parabola through it and its
    two neighbours (a plateau counts once, at its last sample)."""
    left, right = np.concatenate((g[-1:], g[:-1])), np.concatenate((g[1:], g[:1]))  # periodic neighbours
    is_max = (g >= left) & (g > right)
    is_min = (g <= left) & (g < right)
    idx = np.flatnonzero(is_max | is_min)
    l_, m_, r_ = left[idx], g[idx], right[idx]
    curvature = l_ - 2.0 * m_ + r_
    bends = curvature != 0.0
    shift = np.where(bends, (l_ - r_) ** 2 / (8.0 * np.where(bends, curvature, 1.0)), 0.0)
    return Extrema(positions=idx, is_max=is_max[idx], values=m_ - shift)


def event_signature(samples: SwitchingSamples) -> EventSignature:
    """The event signature of the orbit sampled in ``samples``."""
    intervals: list[Interval] = []
    margins: dict[tuple[str, str], float] = {}
    extrema: dict[tuple[str, str], Extrema] = {}
    for (element, regime), g in samples.values.items():
        g = np.asarray(g, dtype=float)
        intervals.extend(_intervals(g >= 0.0, element, regime))
        ex = _extrema(g)
        extrema[(element, regime)] = ex
        maxima = ex.values[ex.is_max]
        margins[(element, regime)] = float(maxima.max()) if maxima.size else float(g.max())
    return EventSignature(steps=samples.steps, step_s=samples.step_s, intervals=tuple(intervals), margins=margins,
                          units=dict(samples.units), extrema=extrema)


def match_window(steps: int) -> int:
    """Steps an extremum may move between two neighbouring orbits and still count as the same one."""
    return max(3, steps // 128)


def transitions(a: EventSignature, b: EventSignature) -> list[Transition]:
    """Every switching event that appears or vanishes from orbit a to orbit b.

    An extremum of a regime's switching function on a whose counterpart on b (the same type, within
    :func:`match_window` steps) lies on the other side of 0 is one transition. A change of the interval count
    that these do not account for (an extremum born or annihilated between the orbits already across 0) is one
    more transition with ``position`` -1.
    """
    window = match_window(a.steps)
    out: list[Transition] = []
    for key in a.regimes:
        ea, eb = a.extrema.get(key), b.extrema.get(key)
        if ea is None or eb is None:
            continue
        found = []
        after = ea.counterparts(eb, a.steps, window)
        crossed = np.flatnonzero(np.isfinite(after) & ((ea.values >= 0.0) != (after >= 0.0)))
        for i in crossed:
            pos, is_max, va, vb = ea.positions[i], bool(ea.is_max[i]), ea.values[i], after[i]
            change = ("onset" if vb >= 0.0 else "end") if is_max else ("split" if vb < 0.0 else "merge")
            found.append(Transition(kind=_KIND_OF_REGIME[key[1]], element=key[0], regime=key[1], change=change,
                                    position=int(pos), is_max=bool(is_max), value_before=float(va),
                                    value_after=float(vb)))
        out.extend(found)
        net = sum(1 if t.appears else -1 for t in found)
        missing = b.count(*key) - a.count(*key) - net
        if missing:  # an extremum born (or annihilated) between the orbits already on the other side of 0
            out.append(Transition(kind=_KIND_OF_REGIME[key[1]], element=key[0], regime=key[1],
                                  change="onset" if missing > 0 else "end", position=-1, is_max=True,
                                  value_before=a.margins[key], value_after=b.margins[key]))
    return out
