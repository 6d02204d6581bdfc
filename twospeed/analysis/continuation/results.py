"""Result objects of the continuation: orbits, bifurcations, branches and a run's tables (CSV, JSON)."""

from __future__ import annotations

import dataclasses
import json
import math
import platform
from collections.abc import Hashable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from ...core.metrics import METRIC_COLUMNS
from ..results import library_version
from .events import TRANSITION_KINDS, EventSignature
from .settings import ContinuationSettings
from .transmission import TransmissionProblem

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["BifurcationKind", "BIFURCATION_KINDS", "OrbitPoint", "Bifurcation", "Branch", "ContinuationResult",
           "bifurcations_path"]

BifurcationKind = Literal["fold", "nonsmooth_fold", "branch_point", "subharmonic_doubling", "period_doubling",
                          "neimark_sacker", "grazing", "back_flank_grazing", "clutch_switching"]
BIFURCATION_KINDS: tuple[str, ...] = ("fold", "nonsmooth_fold", "branch_point", "subharmonic_doubling",
                                      "period_doubling", "neimark_sacker", *TRANSITION_KINDS)
"""``subharmonic_doubling``: a real multiplier of the orbit's period map passes +1 because a pattern of d < m
shooting segments (mesh periods) that the orbit repeats doubles - its multiplier over d segments passes -1, and
(-1)^(m/d) = +1 - a pitchfork of the period map, where the doubled pattern's branch is born. The last three are
switching events (:data:`twospeed.analysis.continuation.events.TRANSITION_KINDS`)."""


@dataclass(eq=False)  # identity: the arrays make field-wise equality ambiguous
class OrbitPoint:
    """One periodic orbit: parameter, reduced state at excitation phase 0, multipliers, metrics."""

    lam: float
    y: np.ndarray
    multipliers: np.ndarray
    tangent_lam: float
    """d lam / ds of the branch tangent at this point (changes sign at a fold)."""
    key: Hashable
    newton_iterations: int
    residual: float
    metrics: dict[str, float] = field(default_factory=dict)
    monodromy: np.ndarray | None = field(default=None, repr=False)
    tangent: np.ndarray | None = field(default=None, repr=False)
    smooth: bool = True
    """False when Newton stalled at a switching corner of the map (residual below corner_tol, above newton_tol)."""
    states: np.ndarray | None = field(default=None, repr=False)
    """Reduced states at the starts of the shooting segments (segments x dim; row 0 = y)."""
    events: EventSignature | None = field(default=None, repr=False)
    """The orbit's event signature (problems with switching samples, when the continuation tracks events)."""

    def copy(self) -> OrbitPoint:
        """A copy whose arrays and metrics can be changed without touching this orbit."""
        return dataclasses.replace(self, y=self.y.copy(), metrics=dict(self.metrics),
                                   states=None if self.states is None else self.states.copy())

    @property
    def max_multiplier(self) -> float:
        return float(np.abs(self.multipliers[0]))

    def stable_with(self, unit_tol: float = 1e-7) -> bool:
        return bool(np.all(np.abs(self.multipliers) < 1.0 + unit_tol))

    @property
    def stable(self) -> bool:
        return self.stable_with()

    def counts(self, unit_tol: float = 1e-7) -> tuple[int, int, int]:
        """Multipliers outside the unit circle: (real > 1, real < -1, complex)."""
        mu = self.multipliers
        out = np.abs(mu) > 1.0 + unit_tol
        real = np.abs(mu.imag) <= 1e-10 * np.maximum(np.abs(mu), 1e-300)
        return (int(np.sum(out & real & (mu.real > 0))), int(np.sum(out & real & (mu.real < 0))),
                int(np.sum(out & ~real)))


@dataclass(eq=False)  # identity, as its orbit
class Bifurcation:
    """A located bifurcation: its kind, the branch it lies on and the orbit there."""

    kind: str
    branch: int
    point: OrbitPoint
    critical_multiplier: complex
    child_branch: int | None = None
    changes_stability: bool = True
    """Whether an orbit on one side is stable (a sweep can see it); False between two unstable orbits."""
    detail: str = ""
    """What happened, in words: the switching event(s) of a transition, the pattern of a subharmonic doubling."""
    events: int = 0
    """Switching events located here (several extrema of one orbit can graze at once, e.g. once per pattern)."""
    interpolated_lam: float | None = None
    """The parameter where the event's test function, interpolated between two orbits, crosses 0 (an event
    placed without a solve; ``point`` is the nearer orbit)."""
    sides: tuple[OrbitPoint, OrbitPoint] | None = field(default=None, repr=False)
    """The orbits the location ended between (before, after along the branch), for branch switching."""
    followed: bool = field(default=False, repr=False)

    @property
    def lam(self) -> float:
        return self.point.lam if self.interpolated_lam is None else self.interpolated_lam

    def row(self, parameter: str) -> dict[str, Any]:
        r = {"kind": self.kind, "branch": self.branch, parameter: self.lam,
             "critical_multiplier_re": float(np.real(self.critical_multiplier)),
             "critical_multiplier_im": float(np.imag(self.critical_multiplier)),
             "critical_multiplier_abs": float(abs(self.critical_multiplier)),
             "child_branch": self.child_branch, "changes_stability": self.changes_stability,
             "events": self.events, "interpolated": self.interpolated_lam is not None, "detail": self.detail}
        r.update({k: v for k, v in self.point.metrics.items() if k != parameter})
        return r


@dataclass
class Branch:
    """A continued branch of periodic orbits (points in arclength order)."""

    index: int
    multiple: int
    parameter: str
    points: list[OrbitPoint]
    stop_reason: str = ""
    parent: int | None = None
    """Branch this one bifurcated from (period doubling), or None."""

    def column(self, name: str) -> np.ndarray:
        if name == self.parameter:
            return np.array([pt.lam for pt in self.points])
        return np.array([pt.metrics.get(name, math.nan) for pt in self.points])

    @property
    def lam(self) -> np.ndarray:
        return np.array([pt.lam for pt in self.points])

    @property
    def stable(self) -> np.ndarray:
        return np.array([pt.stable for pt in self.points], dtype=bool)

    def stable_segments(self) -> list[slice]:
        """Runs of consecutive stable orbits of this branch (slices into ``points``)."""
        st = self.stable
        out, start = [], None
        for i, s in enumerate(st):
            if s and start is None:
                start = i
            if not s and start is not None:
                out.append(slice(start, i))
                start = None
        if start is not None:
            out.append(slice(start, len(st)))
        return out

    def rows(self) -> list[dict[str, Any]]:
        out = []
        for i, pt in enumerate(self.points):
            r: dict[str, Any] = {"branch": self.index, "point": i, "period_multiple": self.multiple,
                                 self.parameter: pt.lam}
            r.update({k: v for k, v in pt.metrics.items() if k != self.parameter})
            n_plus, n_minus, n_complex = pt.counts()
            r.update({
                "stable": pt.stable, "max_multiplier": pt.max_multiplier,
                "multiplier1_re": float(pt.multipliers[0].real), "multiplier1_im": float(pt.multipliers[0].imag),
                "unstable_real_plus": n_plus, "unstable_real_minus": n_minus, "unstable_complex": n_complex,
                "tangent_lam": pt.tangent_lam, "newton_iterations": pt.newton_iterations, "residual": pt.residual,
                "smooth": pt.smooth,
            })
            out.append(r)
        return out

    def to_dataframe(self) -> pd.DataFrame:
        import pandas as pd

        return pd.DataFrame(self.rows())


@dataclass
class ContinuationResult:
    """Every branch and bifurcation of one continuation run."""

    problem: Any
    settings: ContinuationSettings
    branches: list[Branch]
    bifurcations: list[Bifurcation]
    wall_time_s: float = math.nan
    evaluations: int = 0

    @property
    def parameter(self) -> str:
        return self.problem.parameter

    def to_dataframe(self) -> pd.DataFrame:
        """One row per orbit of every branch (column ``branch``), metrics, multipliers, stability."""
        import pandas as pd

        rows = [r for b in self.branches for r in b.rows()]
        df = pd.DataFrame(rows)
        if rows:
            lead = ["branch", "point", "period_multiple", self.parameter]
            metric = [c for c in METRIC_COLUMNS if c in df.columns and c not in lead]
            rest = [c for c in df.columns if c not in lead and c not in metric]
            df = df[lead + metric + rest]
        return df

    def bifurcation_table(self) -> pd.DataFrame:
        import pandas as pd

        return pd.DataFrame([b.row(self.parameter) for b in self.bifurcations])

    def metadata(self) -> dict[str, Any]:
        meta: dict[str, Any] = {
            "library": "twospeed",
            "version": library_version(),
            "python": platform.python_version(),
            "method": "shooting on the RK4 map (exact Jacobian), pseudo-arclength continuation, Floquet multipliers",
            "problem": self.problem.describe() if hasattr(self.problem, "describe") else {},
            "continuation": dataclasses.asdict(self.settings),
            "wall_time_s": self.wall_time_s,
            "period_map_evaluations": self.evaluations,
            "branches": [{"index": b.index, "period_multiple": b.multiple, "points": len(b.points),
                          "parent": b.parent, "stop_reason": b.stop_reason,
                          f"{self.parameter}_min": float(b.lam.min()) if b.points else None,
                          f"{self.parameter}_max": float(b.lam.max()) if b.points else None}
                         for b in self.branches],
            # every bifurcation is a row of the bifurcation CSV; here the counts and those a sweep can meet
            "bifurcation_counts": {k: {"located": n, "changing_stability": c}
                                   for k, (n, c) in self.bifurcation_counts().items()},
            "stability_changes": [_jsonable(b.row(self.parameter)) for b in self.bifurcations
                                  if b.changes_stability],
        }
        prob = self.problem
        if isinstance(prob, TransmissionProblem):
            meta["parameters"] = prob.params.to_dict()
            meta["derived"] = dataclasses.asdict(prob.params.derived)
            meta["step_grid"] = dataclasses.asdict(prob.settings)
        return meta

    def to_json(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(_jsonable(self.metadata()), indent=2))
        return path

    def to_csv(self, path: str | Path) -> Path:
        """Write the orbit table to path, the bifurcations beside it (``*_bifurcations.csv``) and a JSON sidecar."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        self.to_dataframe().to_csv(path, index=False, float_format="%.10g")
        self.bifurcation_table().to_csv(bifurcations_path(path), index=False, float_format="%.10g")
        self.to_json(path.with_suffix(".json"))
        return path

    def stable_ranges(self, branches: Sequence[Branch] | None = None) -> list[tuple[float, float]]:
        """The parameter intervals covered by stable orbits of the branches (default all; both ends of a step
        stable), merged."""
        chosen = self.branches if branches is None else branches
        spans = sorted((min(a.lam, b.lam), max(a.lam, b.lam)) for br in chosen
                       for a, b in zip(br.points[:-1], br.points[1:]) if a.stable and b.stable)
        merged: list[list[float]] = []
        for lo, hi in spans:
            if merged and lo <= merged[-1][1]:
                merged[-1][1] = max(merged[-1][1], hi)
            else:
                merged.append([lo, hi])
        return [(lo, hi) for lo, hi in merged]

    def bifurcation_counts(self) -> dict[str, tuple[int, int]]:
        """Per kind (in :data:`BIFURCATION_KINDS` order): (bifurcations, those where an orbit gains or loses
        stability)."""
        out = {}
        for kind in BIFURCATION_KINDS:
            found = [b for b in self.bifurcations if b.kind == kind]
            if found:
                out[kind] = (len(found), sum(b.changes_stability for b in found))
        return out

    def summary(self) -> list[str]:
        """A few lines: branches and orbits, the stable ranges, the bifurcations by kind."""
        p = self.parameter
        orbits = sum(len(b.points) for b in self.branches)
        stable = sum(len(b.stable_segments()) for b in self.branches)
        def ranges(branches: Sequence[Branch]) -> str:
            return ", ".join(f"{lo:.4g}-{hi:.4g}" for lo, hi in self.stable_ranges(branches)) or "none"

        kinds = ", ".join(f"{k} {n}" + (f" ({c} changing stability)" if c else "")
                          for k, (n, c) in self.bifurcation_counts().items()) or "none"
        return [f"{len(self.branches)} branches, {orbits} orbits, {stable} stable segments",
                f"stable {p} ranges: {ranges(self.branches[:1])} on the first branch; {ranges(self.branches[1:])} "
                f"on the others (stable orbits beside or instead of the first branch's)",
                f"{len(self.bifurcations)} bifurcations: {kinds}"]



def bifurcations_path(path: str | Path) -> Path:
    """Where :meth:`ContinuationResult.to_csv` of ``path`` writes the bifurcation table."""
    path = Path(path)
    return path.with_name(path.stem + "_bifurcations.csv")


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        f = float(obj)
        return f if math.isfinite(f) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, complex):
        return [obj.real, obj.imag]
    return obj
