"""Attractor families: the atlas's attractors matched across the parameter, with how each is born and dies.

Between two neighbouring parameter values the attractors of the same class (periodic with the same period
multiple, or non-periodic: chaotic and quasi-periodic together) are paired by the distance of their
Poincare centroids (scaled max-norm; an optimal assignment, :func:`scipy.optimize.linear_sum_assignment`),
pairs farther apart than ``match_tol`` left unpaired (Attractors.jl's matching by state-space distance).
A chain of pairs is a family. Phase copies of one response (:mod:`.copies`: the same orbit shifted by whole
mesh periods, distinct attractors with the same pair-12 motion) are one node of the matching, paired by their
nearest members, so a family holds each response once; it counts its copies and sums their basins. Where a
family ends inside the range, the transition is named from, in turn:

1. a bifurcation of the continuation (``bifurcations``: kind, parameter, metrics) between the two values
   whose orbit's Kv1 and ODTE1 match the family's end (within ``metric_tol`` of the end orbit's or within
   twice the family's last step: a fold's metrics run away steeply before it): its kind (fold,
   period_doubling, neimark_sacker, and the non-smooth transitions the continuation detects, e.g. grazing);
2. an attractor of the same place at the neighbouring value with twice or half the period multiple:
   ``period_doubling``;
3. for a periodic family, its event signature (:mod:`twospeed.analysis.continuation.events`, through
   ``signature``) at its last two orbits: an extremum of a switching function extrapolated linearly to 0
   before the neighbouring value names a non-smooth transition there (``grazing``: contact loss at a mesh
   begins or ends; ``back_flank_grazing``; ``clutch_switching``);
4. an attractor of another class at the same place at the neighbouring value: ``crisis`` (a periodic window
   opening or closing in chaos, with no switching event or bifurcation to name);
5. the family's own end: periodic with a real multiplier near +1 (``fold``) or -1 (``period_doubling``),
   non-periodic with nothing near (``boundary_crisis``), otherwise ``unknown``.

A family reaching an end of the range is ``range_end`` there.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

from ..continuation.events import REGIMES, TRANSITION_KINDS, EventSignature, match_window

__all__ = ["Family", "match_families", "TRANSITIONS", "CRITICAL_MULTIPLIER_TOL", "Signature"]

TRANSITIONS: tuple[str, ...] = ("fold", "period_doubling", "neimark_sacker", *TRANSITION_KINDS,
                                "boundary_crisis", "crisis", "range_end", "unknown")
Signature = Callable[[object], "EventSignature | None"]
"""signature(row): the event signature of the periodic orbit of an atlas row (None when it has none)."""
CRITICAL_MULTIPLIER_TOL = 0.15
"""A real multiplier within this of +1 or -1 at a family's last point names its end a fold / period doubling."""


@dataclass
class Family:
    """One attractor followed across the parameter."""

    family: int
    kind: str
    period_multiple: int | None
    start: float
    stop: float
    points: int
    birth: str
    death: str
    birth_at: float
    """Where the birth lies: the continuation's bifurcation, else midway to the neighbouring value."""
    death_at: float
    birth_events: str
    """Switching events (grazing, clutch switching) extrapolated to lie between the birth and the first orbit."""
    death_events: str
    copies: int
    """Most phase copies of the response at one parameter value (1: no copies)."""
    max_basin_fraction: float
    """Largest basin fraction over the family's points, its copies' basins summed."""
    max_kv1: float
    max_kv2: float

    def row(self) -> dict[str, object]:
        return asdict(self)


def _class(row) -> str:
    return f"periodic-{int(row['period_multiple'])}" if row["kind"] == "periodic" else "nonperiodic"


def _centroid_columns(columns: Sequence[str]) -> list[str]:
    return [c for c in columns if c.startswith("centroid_")]


def _event_crossings(inner, row, parameter: str, lam_next: float,
                     signature: Signature) -> list[tuple[str, str, float]]:
    """The switching events whose extrema, extrapolated linearly from the family's orbits ``inner`` -> ``row``,
    cross 0 between row and lam_next: (kind, element, where), the nearest to row first."""
    a, b = signature(inner), signature(row)
    if a is None or b is None:
        return []
    lam_a, lam_b = float(inner[parameter]), float(row[parameter])
    window = match_window(b.steps)
    found = []
    for key, ext in b.extrema.items():
        if key not in a.extrema:
            continue
        for pos, is_max, vb in zip(ext.positions, ext.is_max, ext.values):
            va = a.extrema[key].near(pos, bool(is_max), a.steps, window)
            if va is None or va == vb:
                continue
            at = lam_b - vb * (lam_b - lam_a) / (vb - va)
            if min(lam_b, lam_next) < at <= max(lam_b, lam_next):
                found.append((TRANSITION_KINDS[REGIMES.index(key[1])], key[0], float(at)))
    return sorted(set(found), key=lambda c: abs(c[2] - lam_b))


def _events_text(crossings: list[tuple[str, str, float]]) -> str:
    """The switching events on the way, one entry per kind and element: where its extrema cross (the range
    when several along the orbit do) and how many."""
    groups: dict[tuple[str, str], list[float]] = {}
    for kind, element, at in crossings:
        groups.setdefault((kind, element), []).append(at)
    parts = []
    for (kind, element), ats in groups.items():
        where = f"{min(ats):.5g}" if len(ats) == 1 else f"{min(ats):.5g}-{max(ats):.5g} ({len(ats)} extrema)"
        parts.append(f"{kind} ({element}) at {where}")
    return "; ".join(parts)


def _end_transition(row, inner, neighbours, parameter: str, lam_next: float, centroid: list[str],
                    match_tol: float, bifurcations, metric_tol: float,
                    signature: Signature | None) -> tuple[str, float, str]:
    """How the family whose end is ``row`` (its next orbit inward: ``inner``, or None) stops before ``lam_next``
    (neighbours: the rows there): (kind, where, the switching events on the way as text)."""
    crossings = (_event_crossings(inner, row, parameter, lam_next, signature)
                 if row["kind"] == "periodic" and inner is not None and signature is not None else [])
    kind, at = _named_end(row, inner, neighbours, parameter, lam_next, centroid, match_tol, bifurcations,
                          metric_tol, crossings)
    return kind, at, _events_text(crossings)


def _matches_bifurcation(bif, row, inner, metric_tol: float) -> bool:
    """The continuation's bifurcation is the family's end orbit continued: Kv1 and ODTE1 within metric_tol of
    the end's, or within twice the family's last step (a fold's metrics run away steeply before it)."""
    for m in ("kv1", "odte1_um"):
        if m not in bif or m not in row or not np.isfinite(row[m]):
            continue
        step = abs(float(row[m]) - float(inner[m])) if inner is not None and np.isfinite(inner[m]) else 0.0
        if abs(bif[m] - row[m]) > max(metric_tol * max(abs(row[m]), 1e-12), 2.0 * step):
            return False
    return True


def _named_end(row, inner, neighbours, parameter: str, lam_next: float, centroid: list[str], match_tol: float,
               bifurcations, metric_tol: float, crossings: list[tuple[str, str, float]]) -> tuple[str, float]:
    lam = float(row[parameter])
    lo, hi = min(lam, lam_next), max(lam, lam_next)
    near = [bif for bif in bifurcations or () if lo <= bif[parameter] <= hi
            and not (bif["kind"] in TRANSITION_KINDS and not bif.get("changes_stability", True))  # an event
            and _matches_bifurcation(bif, row, inner, metric_tol)]  # on the way, no end: the crossings name it
    if near:
        bif = min(near, key=lambda b: abs(b["kv1"] - row["kv1"]) if "kv1" in b else 0.0)
        return str(bif["kind"]), float(bif[parameter])
    midway = 0.5 * (lam + lam_next)
    here = np.array([row[c] for c in centroid], dtype=float)
    other_class = None
    for _, other in neighbours.iterrows():
        if other["kind"] == "unresolved" or _class(other) == _class(row):
            continue
        if np.max(np.abs(np.array([other[c] for c in centroid], dtype=float) - here)) <= match_tol:
            k_here = row["period_multiple"] if row["kind"] == "periodic" else math.nan
            k_other = other["period_multiple"] if other["kind"] == "periodic" else math.nan
            if math.isfinite(k_here) and math.isfinite(k_other) and k_other in (2 * k_here, k_here / 2):
                return "period_doubling", midway
            other_class = other
    if crossings:  # the orbit's own switching events, before the attractor that takes its place
        return crossings[0][0], crossings[0][2]
    if other_class is not None:
        return "crisis", midway
    if row["kind"] == "periodic":
        if row.get("mu_plus", math.nan) >= 1.0 - CRITICAL_MULTIPLIER_TOL:
            return "fold", midway
        if row.get("mu_minus", math.nan) <= -1.0 + CRITICAL_MULTIPLIER_TOL:
            return "period_doubling", midway
        return "unknown", midway
    return "boundary_crisis", midway


def _distance(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Scaled max-norm distance of every centroid of a (rows) to every centroid of b."""
    return np.max(np.abs(a[:, None, :] - b[None, :, :]), axis=2)


def _pairs(prev, rows, members, table, centroid: list[str], match_tol: float) -> list[tuple[int, int]]:
    """(previous node, node) pairs of one parameter step: same class, nearest members within match_tol,
    an optimal assignment over the nodes."""
    big = 1e6
    cost = np.full((len(prev), len(rows)), big)
    for k, (ia, ra) in enumerate(prev.iterrows()):
        a = table.loc[members[int(ia)], centroid].to_numpy(float)
        for j, (ib, rb) in enumerate(rows.iterrows()):
            if _class(ra) == _class(rb):
                d = _distance(a, table.loc[members[int(ib)], centroid].to_numpy(float))
                cost[k, j] = np.nanmin(d) if np.isfinite(d).any() else big
    ka, jb = linear_sum_assignment(cost)
    return [(int(prev.index[k]), int(rows.index[j])) for k, j in zip(ka, jb) if cost[k, j] <= match_tol]


def _nearest_member(members: list[int], row, table, centroid: list[str]):
    """The member of a node whose centroid lies nearest to row's (the copy that continues row)."""
    here = np.array([row[c] for c in centroid], dtype=float)[None]
    d = _distance(here, table.loc[members, centroid].to_numpy(float))[0]
    return table.loc[members[int(np.nanargmin(d))] if np.isfinite(d).any() else members[0]]


def match_families(table, *, parameter: str = "omega_h", match_tol: float = 0.5, metric_tol: float = 0.05,
                   bifurcations: Sequence[dict] | None = None, signature: Signature | None = None,
                   leaders: Sequence[int] | None = None) -> tuple[list[int], list[Family]]:
    """Family index of every row of the atlas table (-1: unresolved) and the families, in order of birth.

    ``table``: the atlas's rows (pandas DataFrame: parameter, kind, period_multiple, centroid_*, metrics).
    ``bifurcations``: the continuation's bifurcations as dicts with kind, the parameter and metrics.
    ``signature``: the event signature of a row's periodic orbit (non-smooth transitions at the ends).
    ``leaders``: per row, the table index of its phase-copy group's leader (:func:`.copies.phase_copies`;
    default: every row its own).
    """
    centroid = _centroid_columns(table.columns)
    lead = {int(i): int(k) for i, k in zip(table.index, leaders if leaders is not None else table.index)}
    members: dict[int, list[int]] = {}
    for i, k in lead.items():
        members.setdefault(k, []).append(i)
    values = sorted(set(float(v) for v in table[parameter]))
    nodes = table[(table["kind"] != "unresolved").to_numpy() & np.array([lead[int(i)] == int(i) for i in table.index])]
    by_value = {v: nodes[nodes[parameter] == v] for v in values}
    family_of: dict[int, int] = {}
    chains: list[list[int]] = []
    for i, v in enumerate(values):
        rows = by_value[v]
        prev = by_value[values[i - 1]] if i else rows.iloc[:0]
        paired = {b: family_of[a] for a, b in _pairs(prev, rows, members, table, centroid, match_tol)} \
            if len(prev) and len(rows) else {}
        for idx in map(int, rows.index):
            fam = paired.get(idx)
            if fam is None:
                chains.append([])
                fam = len(chains) - 1
            family_of[idx] = fam
            chains[fam].append(idx)
    families = []
    lo_all, hi_all = values[0], values[-1]
    for fam, idxs in enumerate(chains):
        rows = table.loc[idxs].sort_values(parameter)
        first, last = rows.iloc[0], rows.iloc[-1]
        start, stop = float(first[parameter]), float(last[parameter])
        basins = [float(table.loc[members[int(i)], "basin_fraction"].sum()) for i in rows.index]
        second = _nearest_member(members[int(rows.index[1])], first, table, centroid) if len(rows) > 1 else None
        penultimate = _nearest_member(members[int(rows.index[-2])], last, table, centroid) if len(rows) > 1 else None
        common = (centroid, match_tol, bifurcations, metric_tol, signature)
        birth_events = death_events = ""
        if start <= lo_all:
            birth, birth_at = "range_end", start
        else:
            before = values[values.index(start) - 1]
            birth, birth_at, birth_events = _end_transition(first, second, table[table[parameter] == before],
                                                            parameter, before, *common)
        if stop >= hi_all:
            death, death_at = "range_end", stop
        else:
            after = values[values.index(stop) + 1]
            death, death_at, death_events = _end_transition(last, penultimate, table[table[parameter] == after],
                                                            parameter, after, *common)
        families.append(Family(
            family=fam, kind=str(first["kind"]) if first["kind"] == "periodic" else "/".join(sorted(set(rows.kind))),
            period_multiple=int(first["period_multiple"]) if first["kind"] == "periodic" else None,
            start=start, stop=stop, points=len(rows), birth=birth, death=death, birth_at=birth_at, death_at=death_at,
            birth_events=birth_events, death_events=death_events,
            copies=max(len(members[int(i)]) for i in rows.index), max_basin_fraction=max(basins),
            max_kv1=float(rows["kv1"].max()) if "kv1" in rows else math.nan,
            max_kv2=float(rows["kv2"].max()) if "kv2" in rows else math.nan))
    labels = [family_of.get(lead[int(i)], -1) if table.loc[i, "kind"] != "unresolved" else -1 for i in table.index]
    return labels, families
