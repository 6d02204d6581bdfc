"""Phase copies: one response that the atlas finds as several attractors, one per phase against the mesh.

The transmission's excitation period holds 16 mesh periods of pair 12 and 19 of pair 34. A response whose
pair-12 motion repeats after n pair-12 mesh periods, with n not a divisor of the excitation period's 16
(the large response above resonance is a subharmonic of order 2 of pair 12's mesh), can run in several
phases against that mesh. Shifting it by one pair-12 mesh period leaves pair 12's excitation as it was and
moves pair 34's by 3/16 of its mesh period; pair 34 is coupled to pair 12 only through the shafts and the
clutch, so the shifted motion is again an orbit, with the same pair-12 motion and a pair 34 that differs a
little: a *phase copy*. Copies are distinct attractors - each is stable and has a basin of its own (at
omega_h 1.5: 24 and 17 of 64 box starts) - but one response for a designer: the same pair-12 metrics to 4-5
digits and pair-34 metrics within a fraction of a percent.

The test: orbit B is a copy of orbit A (same period multiple) when B's state at excitation phase 0 equals
A's state at one of its other mesh-period boundaries within ``tol`` (scaled max-norm) in every coordinate
the copies share (the model's ``phase_states`` leaves out the rest: for the transmission, pair 34's
deflection and rate). A chaotic or quasi-periodic attractor keeps no phase-0 state to shift; two of the
same kind at one parameter value are copies when their pair-12 metrics (:data:`CLOUD_METRICS`) agree within
:data:`CLOUD_METRIC_TOL` - the spread of a 256-period record of one cloud, far below the difference of two
responses (at 1.13 the two large chaotic clouds differ by 0.04 % in Kv1, the main chaotic attractor beside
them by 50 %).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

__all__ = ["COPY_TOL", "CLOUD_METRICS", "CLOUD_METRIC_TOL", "PhaseStates", "phase_copies"]

COPY_TOL = 0.02
"""Largest scaled difference of a copy's phase-0 state from the shifted orbit (the matched coordinates of
the copies at 1.5 differ by at most 0.003, the unmatched phases by 0.4)."""
CLOUD_METRICS: tuple[str, ...] = ("kv1", "odte1_um", "rms_dte1_um")
CLOUD_METRIC_TOL = 0.005
"""Relative agreement of CLOUD_METRICS that makes two clouds copies (observed between copies: below 0.1 %)."""
PhaseStates = Callable[[object], "np.ndarray | None"]
"""phase_states(row): the scaled states of a periodic row's orbit at every mesh-period boundary of one orbit
period (rows; the first is excitation phase 0), in the coordinates copies share; None when it has none."""


def _is_copy(a: np.ndarray, b: np.ndarray, tol: float) -> bool:
    """b's phase-0 state is a's at another mesh-period boundary (or the other way round)."""
    return bool(np.min(np.max(np.abs(a[1:] - b[0]), axis=1)) <= tol
                or np.min(np.max(np.abs(b[1:] - a[0]), axis=1)) <= tol)


def _same_cloud_metrics(a, b) -> bool:
    return all(abs(float(a[m]) - float(b[m])) <= CLOUD_METRIC_TOL * abs(float(a[m])) for m in CLOUD_METRICS
               if m in a and m in b)


def phase_copies(table, phase_states: PhaseStates, *, parameter: str = "omega_h", tol: float = COPY_TOL) -> list[int]:
    """For every row of the atlas table (pandas DataFrame), the table index of its copy group's leader: the
    member with the most box starts (then the lowest attractor number); a row that is no copy leads itself."""
    leader = {int(i): int(i) for i in table.index}
    resolved = table[table["kind"] != "unresolved"]
    for (_, kind, _), rows in resolved.groupby([parameter, "kind", "period_multiple"], sort=False, dropna=False):
        if len(rows) < 2:
            continue
        leaders: list[tuple[int, object]] = []
        for i, row in rows.sort_values(["box_count", "attractor"], ascending=[False, True], kind="stable").iterrows():
            if kind == "periodic":
                mark = phase_states(row)
                if mark is None:
                    continue
                first = next((j for j, lead in leaders if _is_copy(lead, mark, tol)), None)
            else:
                mark = row
                first = next((j for j, lead in leaders if _same_cloud_metrics(lead, row)), None)
            if first is None:
                leaders.append((int(i), mark))
            else:
                leader[int(i)] = first
    return [leader[int(i)] for i in table.index]
