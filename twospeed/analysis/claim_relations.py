"""Judging a statement about a study on the study's table: the relations, their noise floor, their readings.

A :class:`Claim` restates one sentence of a paper with the figure it refers to,
its omega_h range, the study (gear module or clutch stiffness), the metric and
the relation it asserts; the seed paper's are :data:`twospeed.analysis.claims.PAPER_CLAIMS`.
:func:`evaluate` computes the relation on a study table
(:meth:`twospeed.analysis.results.StudyResult.to_dataframe`: one row per variant,
direction and omega_h) and returns our numbers and a verdict; :func:`judge`
does so under every reading of the claim (:class:`Reading`: a sentence that
can fairly be read two ways is judged both ways, and the table shows both).

**Noise floor.** A difference counts only where it exceeds :data:`RESOLUTION`
(1 % of the value): at periodic points the step, the 100-period transient and
the 50-period record window change every mesh metric and the RMS windup by
less than that at all but a few points next to bifurcations
(docs/validation.md section 7), and the settled windup columns by less than
0.2 %. Smaller differences are not orderings and not trends.

Relations (``kind``), measured over the grid points of the range:

- ``with_parameter`` (sign +1: the metric grows with the parameter, -1: falls):
  Spearman's rank correlation between the variants' parameter values and the
  metric at each omega_h; the share of points with sign * rho >= 0.5 where the
  variants differ by more than the noise floor (``scale="figure"``: by at least
  :data:`FIGURE_SHARE` of the figure's range, a difference one can see);
- ``peak_with_parameter``: the same correlation of each variant's largest value
  over the range (one number; share 1 or 0; the peaks must differ by RESOLUTION);
  with ``at_model_jump`` the peak near each variant's own largest jump in the range;
- ``peak_location_with_parameter``: the correlation of the omega_h of each variant's peak;
- ``peak_insensitive``: the peaks' spread (max - min) / mean below :data:`INSENSITIVE_SPREAD`;
- ``highest_peak``: the variant ``leader`` has the largest peak, by more than RESOLUTION;
- ``jump_size_with_parameter``: the correlation of each variant's largest relative jump in the range;
- ``insensitive``: the share of points where the variants' spread is below
  INSENSITIVE_SPREAD of their mean (``scale="figure"``: of the figure's range);
- ``trend``: of the pairs of points of one variant (Kendall's pairs) that differ
  by more than the noise floor, the share that change in the claimed sense (none
  differ: a flat curve, not reproduced; ``on_branch``: pairs on one branch only,
  the curve cut at its jumps);
- ``jumps``: the share of the named variants with at least one jump in the
  range (:func:`twospeed.analysis.jumps.find_jumps` on the whole sweep);
- ``down_vs_up``: the share of points where the down sweep's value exceeds the
  up sweep's (sign +1) or lies below it (sign -1) by more than the noise floor;
- ``agrees``: the share of points where down and up sweeps agree within the noise floor;
- ``fluctuation_with_parameter``: rank correlation between the parameter and the
  standard deviation of the step-to-step change of the metric over the range;
- ``non_periodic``: the share of points of a classification table (the
  bifurcation diagram's ``kind``) that are chaotic or quasi-periodic.

Verdict from the share f: ``reproduced`` when f >= 0.6, ``differs`` when
0.2 < f < 0.6 (the relation holds over part of the range), ``not reproduced``
when f <= 0.2. Model and parameters: ``docs/model.md``.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal, get_args

import numpy as np
from scipy import stats

from .jumps import Jump, branch_segments, find_jumps, jumps_in

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["Claim", "ClaimResult", "Reading", "evaluate", "judge", "readings_of", "spearman", "with_windup_length",
           "WINDUP_LENGTH_COLUMNS", "SCALE_FREE_KINDS", "RESOLUTION", "INSENSITIVE_SPREAD", "FIGURE_SHARE",
           "JUMP_WINDOW", "REPRODUCED_SHARE", "DIFFERS_SHARE", "VERDICTS", "KINDS"]

RESOLUTION = 0.01
"""Relative difference below which two values of a metric are not told apart (see the module docstring)."""
INSENSITIVE_SPREAD = 0.05
"""A metric is 'not affected' by the parameter at a point where the variants differ by less than 5 % of the mean."""
FIGURE_SHARE = 0.05
"""At the figure's scale, variants closer than 5 % of the figure's range (max - min over the figure) look alike."""
STRONG_RANK_CORRELATION = 0.5
"""|Spearman rho| at or above which a point shows the claimed ordering."""
JUMP_WINDOW = 0.03
"""Half-width (in omega_h) of the window around a jump in which ``at_model_jump`` looks for the peak."""
REPRODUCED_SHARE = 0.6
DIFFERS_SHARE = 0.2
VERDICTS = ("reproduced", "differs", "not reproduced")

Kind = Literal["with_parameter", "peak_with_parameter", "peak_location_with_parameter", "peak_insensitive",
               "highest_peak", "jump_size_with_parameter", "insensitive", "trend", "jumps", "down_vs_up", "agrees",
               "fluctuation_with_parameter", "non_periodic"]
KINDS: tuple[str, ...] = get_args(Kind)
SCALE_FREE_KINDS: tuple[str, ...] = ("trend", "jumps", "down_vs_up", "agrees", "non_periodic")
"""Relations that compare a variant only with itself: a per-variant factor (mrad -> um) changes none of them."""
Scale = Literal["value", "figure"]

WINDUP_LENGTH_COLUMNS: dict[str, str] = {
    "settled_rms_windup_mrad": "settled_rms_windup_um", "settled_osc_windup_mrad": "settled_osc_windup_um",
    "rms_windup_mrad": "rms_windup_um", "osc_windup_mrad": "osc_windup_um"}
"""Windup angle columns (mrad) and their length on the line of action, R_b2 times the angle (um)."""


@dataclass(frozen=True)
class Reading:
    """Another fair reading of a claim: its name and the fields of the claim it changes (None: unchanged)."""

    name: str
    kind: Kind | None = None
    metric: str | None = None
    omega_h: tuple[float, float] | None = None
    scale: Scale | None = None
    on_branch: bool | None = None
    at_model_jump: bool | None = None

    def changes(self) -> dict[str, object]:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
                if f.name != "name" and getattr(self, f.name) is not None}


@dataclass(frozen=True)
class Claim:
    """One checkable statement of the paper, as the first of its readings."""

    key: str
    figure: str
    """The paper's figure (e.g. "3"), "concl. 2" or "abstract"."""
    statement: str
    """The statement, in our words."""
    study: Literal["module", "clutch_stiffness", "standard"]
    metric: str
    omega_h: tuple[float, float]
    kind: Kind
    sign: int = 1
    direction: str = "up"
    variants: tuple[str, ...] = ()
    """Variant labels the relation is about (default: all)."""
    decides: str = ""
    """A key of :data:`twospeed.analysis.claims.DECIDES`: what decides the verdict."""
    reading: str = ""
    """Name of this reading (default: one from the relation, :meth:`reading_name`)."""
    scale: Scale = "value"
    """What a spread is measured against: the variants' mean ("value") or the figure's range ("figure")."""
    on_branch: bool = False
    """trend: pairs of points on one branch only (the curve cut at its jumps)."""
    at_model_jump: bool = False
    """peak_with_parameter: the peak within JUMP_WINDOW of each variant's own largest jump in the range."""
    leader: str = ""
    """highest_peak: the variant said to have the highest peak."""
    readings: tuple[Reading, ...] = ()
    """Other fair readings, judged beside this one (:func:`readings_of` adds the automatic ones)."""

    def reading_name(self) -> str:
        """The reading's name for the table: the claim's own, or one made from the relation and its options."""
        if "windup" not in self.metric:
            unit = ""
        elif self.kind in SCALE_FREE_KINDS:
            unit = " (mrad or um alike)"
        else:
            unit = " (um on the line of action)" if self.metric.endswith("windup_um") else " (mrad)"
        if self.reading:
            return self.reading + unit
        per = "figure range" if self.scale == "figure" else "mean"
        base = {"insensitive": f"spread / {per}", "peak_insensitive": f"peaks, spread / {per}",
                "with_parameter": "pointwise" + (", at the figure's scale" if self.scale == "figure" else ""),
                "trend": "on each branch" if self.on_branch else "across the range",
                "peak_with_parameter": "peak at the model's jump" if self.at_model_jump else "peak over the band",
                "peak_location_with_parameter": "omega_h of the peak", "highest_peak": "peak over the band",
                "jump_size_with_parameter": "largest jump in the band", "jumps": "jump detector",
                "down_vs_up": f"pointwise, beyond {RESOLUTION:.0%}", "agrees": f"pointwise, within {RESOLUTION:.0%}",
                "fluctuation_with_parameter": "std of the steps", "non_periodic": "classification (section 4)",
                }[self.kind]
        return base + unit


@dataclass
class ClaimResult:
    """Our numbers for one reading of a claim and the verdict they give."""

    claim: Claim
    share: float
    points: int
    numbers: str
    values: dict[str, float] = field(default_factory=dict)

    @property
    def verdict(self) -> str:
        if not np.isfinite(self.share):
            return "not reproduced"
        if self.share >= REPRODUCED_SHARE:
            return "reproduced"
        return "differs" if self.share > DIFFERS_SHARE else "not reproduced"

    def row(self) -> dict[str, object]:
        c = self.claim
        return {"key": c.key, "figure": c.figure, "statement": c.statement, "study": c.study, "metric": c.metric,
                "omega_h_from": c.omega_h[0], "omega_h_to": c.omega_h[1], "direction": c.direction,
                "relation": c.kind, "reading": c.reading_name(), "share": self.share, "points": self.points,
                "our_numbers": self.numbers, "verdict": self.verdict, "decides": c.decides,
                **{f"value_{k}": v for k, v in self.values.items()}}


def readings_of(claim: Claim) -> tuple[Claim, ...]:
    """Every reading of a claim: the claim itself, its own readings, then the automatic ones - every 'not
    affected' claim also at the figure's scale, every windup claim that compares variants also in length units
    (the others, :data:`SCALE_FREE_KINDS`, give the same numbers in both)."""
    out = [claim] + [dataclasses.replace(claim, reading=r.name, readings=(), **r.changes()) for r in claim.readings]
    if claim.kind in ("insensitive", "peak_insensitive") and claim.scale == "value":
        out.append(dataclasses.replace(claim, scale="figure", reading="", readings=()))
    if claim.metric in WINDUP_LENGTH_COLUMNS and claim.kind not in SCALE_FREE_KINDS:
        out += [dataclasses.replace(c, metric=WINDUP_LENGTH_COLUMNS[c.metric], reading="", readings=())
                for c in list(out)]
    return tuple(out)


def with_windup_length(frame: pd.DataFrame, base_radius_m: Mapping[str, float]) -> pd.DataFrame:
    """The study table with every windup angle column also as a length on the line of action, R_b2 x angle (um).

    ``base_radius_m`` maps each variant label to its gear-2 base radius (m). The paper's displacements are
    defined on the lines of action (its x_c1 = R_b2 theta_c1): R_b3 instead of R_b2 scales every variant by the
    same z_3/z_2, which changes no verdict.
    """
    missing = sorted(set(frame["variant"]) - set(base_radius_m))
    if missing:
        raise ValueError(f"base_radius_m lacks the variants {missing}; it has {sorted(base_radius_m)}")
    out = frame.copy()
    radius = frame["variant"].map(base_radius_m).to_numpy(float)
    for angle, length in WINDUP_LENGTH_COLUMNS.items():
        if angle in frame:
            out[length] = frame[angle].to_numpy(float) * radius * 1e3  # mrad * m -> um
    return out


def spearman(x: Sequence[float], y: Sequence[float]) -> float:
    """Spearman's rank correlation (NaN when either is constant)."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    if len(x) < 2 or np.ptp(x) == 0.0 or np.ptp(y) == 0.0:
        return float("nan")
    return float(stats.spearmanr(x, y).statistic)


def _fmt(x: float) -> str:
    return f"{x:.3g}"


@dataclass
class _Context:
    """What a relation sees: the claim, the whole table, the table cut to the claim, the variants in order."""

    claim: Claim
    frame: pd.DataFrame
    order: list[str]
    parameter: Mapping[str, float]
    classification: pd.DataFrame | None
    sub: pd.DataFrame = field(init=False)

    def __post_init__(self) -> None:
        self.sub = self.cut(self.frame)

    def cut(self, frame: pd.DataFrame, direction: str | None = None) -> pd.DataFrame:
        lo, hi = self.claim.omega_h
        f = frame[(frame["direction"] == (direction or self.claim.direction))
                  & (frame["omega_h"] >= lo - 1e-9) & (frame["omega_h"] <= hi + 1e-9)]
        return f[f["variant"].isin(self.claim.variants)] if self.claim.variants else f

    def wide(self, frame: pd.DataFrame | None = None) -> pd.DataFrame:
        sub = self.sub if frame is None else frame
        wide = sub.pivot_table(index="omega_h", columns="variant", values=self.claim.metric)
        return wide[[v for v in self.order if v in wide.columns]].dropna()

    def x(self, labels: Sequence[str]) -> np.ndarray:
        return np.array([self.parameter[v] for v in labels], float)

    def curve(self, label: str) -> tuple[np.ndarray, np.ndarray]:
        """The variant's whole sweep in the claim's direction, in run order: (omega_h, metric)."""
        f = self.frame[(self.frame["variant"] == label) & (self.frame["direction"] == self.claim.direction)]
        f = f.sort_values("omega_h", ascending=self.claim.direction == "up")
        return f["omega_h"].to_numpy(float), f[self.claim.metric].to_numpy(float)

    def jumps(self, label: str) -> list[Jump]:
        """The variant's jumps in the claim's range (found on its whole sweep)."""
        x, y = self.curve(label)
        return jumps_in(find_jumps(x, y, metric=self.claim.metric), self.claim.omega_h)

    def figure_range(self) -> float:
        """Max - min of the metric over the figure: every variant, the whole sweep, the claim's direction."""
        y = self.frame.loc[self.frame["direction"] == self.claim.direction, self.claim.metric].to_numpy(float)
        return float(np.nanmax(y) - np.nanmin(y)) if y.size else float("nan")

    def spread(self, vals: np.ndarray) -> np.ndarray:
        """Spread (max - min) of rows of variant values, over the mean or over the figure's range."""
        if self.claim.scale == "figure":
            return np.ptp(vals, axis=-1) / max(self.figure_range(), 1e-300)
        return np.ptp(vals, axis=-1) / np.maximum(np.abs(vals.mean(axis=-1)), 1e-300)

    def denominator(self) -> str:
        return "the figure's range" if self.claim.scale == "figure" else "the mean"


def _listing(values: Sequence[float], labels: Sequence[str]) -> str:
    return f"{', '.join(_fmt(v) for v in values)} ({' / '.join(labels)})"


def _rank_verdict(ctx: _Context, x: np.ndarray, y: np.ndarray, effect: float, threshold: float) -> tuple[float, float]:
    rho = spearman(x, y)
    ok = np.isfinite(rho) and ctx.claim.sign * rho >= STRONG_RANK_CORRELATION and effect >= threshold
    return (1.0 if ok else 0.0), rho


def _with_parameter(ctx: _Context) -> ClaimResult:
    wide = ctx.wide()
    vals = wide.to_numpy()
    rho = np.array([spearman(ctx.x(wide.columns), row) for row in vals])
    spread = ctx.spread(vals)
    floor = FIGURE_SHARE if ctx.claim.scale == "figure" else RESOLUTION
    ok = (np.nan_to_num(ctx.claim.sign * rho, nan=0.0) >= STRONG_RANK_CORRELATION) & (spread >= floor)
    change = float(np.median(wide.iloc[:, -1] / wide.iloc[:, 0] - 1.0))
    share = float(ok.mean()) if len(ok) else float("nan")
    return ClaimResult(ctx.claim, share, len(ok), f"ordering as claimed, apart by >= {floor:.0%} of "
                       f"{ctx.denominator()}, at {share:.0%} of {len(ok)} points (median rho {np.nanmedian(rho):+.2f});"
                       f" median change {wide.columns[0]} -> {wide.columns[-1]}: {change:+.1%}",
                       {"median_rho": float(np.nanmedian(rho)), "median_change": change})


def _insensitive(ctx: _Context) -> ClaimResult:
    spread = ctx.spread(ctx.wide().to_numpy())
    share = float(np.mean(spread < INSENSITIVE_SPREAD)) if len(spread) else float("nan")
    return ClaimResult(ctx.claim, share, len(spread), f"variants within {INSENSITIVE_SPREAD:.0%} of "
                       f"{ctx.denominator()} at {share:.0%} of {len(spread)} points; median spread "
                       f"{np.median(spread):.1%}, largest {spread.max():.0%}",
                       {"median_spread": float(np.median(spread)), "max_spread": float(spread.max())})


def _peaks(ctx: _Context) -> tuple[list[str], np.ndarray, np.ndarray, str]:
    """Each variant's peak over the range (or near its own largest jump): labels, peaks, where, and a note."""
    wide = ctx.wide()
    labels = list(wide.columns)
    if not ctx.claim.at_model_jump:
        return labels, wide.max(axis=0).to_numpy(), wide.idxmax(axis=0).to_numpy(float), ""
    peaks, where, notes = [], [], []
    for label in labels:
        found = ctx.jumps(label)
        x, y = ctx.curve(label)
        if found:
            j = max(found, key=lambda j: abs(j.relative_change))
            lo = min(j.omega_h_before, j.omega_h_after) - JUMP_WINDOW
            hi = max(j.omega_h_before, j.omega_h_after) + JUMP_WINDOW
            notes.append(f"{label}: {j.text()}")
        else:
            lo, hi = ctx.claim.omega_h
            notes.append(f"{label}: no jump")
        inside = (x >= lo - 1e-9) & (x <= hi + 1e-9)
        k = int(np.argmax(np.where(inside, y, -np.inf)))
        peaks.append(float(y[k]))
        where.append(float(x[k]))
    return labels, np.array(peaks), np.array(where), "jumps " + "; ".join(notes) + "; "


def _peak_with_parameter(ctx: _Context) -> ClaimResult:
    labels, peaks, _, note = _peaks(ctx)
    effect = float(np.ptp(peaks) / max(abs(float(peaks.mean())), 1e-300))
    share, rho = _rank_verdict(ctx, ctx.x(labels), peaks, effect, RESOLUTION)
    return ClaimResult(ctx.claim, share, 1, f"{note}peaks {_listing(peaks, labels)}; rho {rho:+.2f}, "
                       f"spread {effect:.1%}", {"rho": rho, "spread": effect})


def _peak_location_with_parameter(ctx: _Context) -> ClaimResult:
    labels, _, where, _ = _peaks(ctx)
    share, rho = _rank_verdict(ctx, ctx.x(labels), where, float(np.ptp(where)), 1e-9)
    return ClaimResult(ctx.claim, share, 1, f"peak at omega_h {_listing(where, labels)}; rho {rho:+.2f}",
                       {"rho": rho, "first_peak_omega_h": float(where[0]), "last_peak_omega_h": float(where[-1])})


def _peak_insensitive(ctx: _Context) -> ClaimResult:
    labels, peaks, _, _ = _peaks(ctx)
    spread = float(ctx.spread(peaks))
    share = 1.0 if spread < INSENSITIVE_SPREAD else 0.0
    return ClaimResult(ctx.claim, share, 1, f"peaks {_listing(peaks, labels)}; spread {spread:.1%} of "
                       f"{ctx.denominator()}", {"spread": spread})


def _highest_peak(ctx: _Context) -> ClaimResult:
    labels, peaks, _, _ = _peaks(ctx)
    if ctx.claim.leader not in labels:
        raise ValueError(f"claim {ctx.claim.key!r}: leader = {ctx.claim.leader!r} is not a variant; allowed: "
                         f"{', '.join(labels)}")
    lead = peaks[labels.index(ctx.claim.leader)]
    rest = np.delete(peaks, labels.index(ctx.claim.leader))
    margin = float(lead / rest.max() - 1.0)
    share = 1.0 if margin > RESOLUTION else 0.0
    return ClaimResult(ctx.claim, share, 1, f"peaks {_listing(peaks, labels)}; {ctx.claim.leader} "
                       f"{'above' if margin >= 0 else 'below'} the highest other by {abs(margin):.1%}",
                       {"margin": margin})


def _jump_size_with_parameter(ctx: _Context) -> ClaimResult:
    labels = [v for v in ctx.order if v in set(ctx.sub["variant"])]
    sizes = np.array([max((abs(j.relative_change) for j in ctx.jumps(v)), default=0.0) for v in labels])
    share, rho = _rank_verdict(ctx, ctx.x(labels), sizes, float(np.ptp(sizes)), RESOLUTION)
    return ClaimResult(ctx.claim, share, 1, f"largest jump {', '.join(f'{s:.0%}' for s in sizes)} "
                       f"({' / '.join(labels)}); rho {rho:+.2f}", {"rho": rho})


def _trend(ctx: _Context) -> ClaimResult:
    claimed = resolved = pairs = 0
    changes, cut_at = [], []
    for label, g in ctx.sub.groupby("variant"):
        g = g.sort_values("omega_h")
        x, y = g["omega_h"].to_numpy(float), g[ctx.claim.metric].to_numpy(float)
        changes.append(y[-1] / y[0] - 1.0)
        found = ctx.jumps(label) if ctx.claim.on_branch else []
        cut_at += [f"{label}: {j.text()}" for j in found]
        for seg in branch_segments(x, found):
            ys = y[seg]
            i, j = np.triu_indices(len(ys), 1)
            step = ys[j] - ys[i]
            floor = RESOLUTION * 0.5 * (np.abs(ys[i]) + np.abs(ys[j]))
            pairs += len(step)
            resolved += int(np.sum(np.abs(step) > floor))
            claimed += int(np.sum(ctx.claim.sign * step > floor))
    share = claimed / resolved if resolved else float("nan")
    word = "rising" if ctx.claim.sign > 0 else "falling"
    where = f" on the branches between the jumps ({', '.join(cut_at[:3])}{', ...' if len(cut_at) > 3 else ''})" \
        if cut_at else ""
    return ClaimResult(ctx.claim, share, resolved, f"{claimed} of the {resolved} pairs of points{where} that differ "
                       f"by more than {RESOLUTION:.0%} are {word} ({pairs - resolved} of {pairs} pairs within "
                       f"{RESOLUTION:.0%}); median change over the range {np.median(changes):+.2%}",
                       {"median_change": float(np.median(changes)), "resolved_share": resolved / max(pairs, 1)})


def _jumps(ctx: _Context) -> ClaimResult:
    labels = list(ctx.claim.variants) or ctx.order
    found = {label: ctx.jumps(label) for label in labels}
    with_jump = [label for label in labels if found[label]]
    share = len(with_jump) / len(labels) if labels else float("nan")
    where = "; ".join(f"{label}: " + ", ".join(j.text() for j in found[label][:3]) for label in with_jump[:3])
    return ClaimResult(ctx.claim, share, len(labels), f"jumps in {len(with_jump)} of {len(labels)} variants"
                       + (f" ({where})" if where else ""), {"variants_with_jumps": float(len(with_jump))})


def _up_and_down(ctx: _Context) -> tuple[np.ndarray, np.ndarray]:
    up = ctx.wide(ctx.cut(ctx.frame, "up"))
    down = ctx.wide(ctx.cut(ctx.frame, "down"))
    common = up.index.intersection(down.index)
    cols = [c for c in up.columns if c in down.columns]
    return up.loc[common, cols].to_numpy().ravel(), down.loc[common, cols].to_numpy().ravel()


def _down_vs_up(ctx: _Context) -> ClaimResult:
    up, down = _up_and_down(ctx)
    floor = RESOLUTION * np.abs(up)
    beyond = ctx.claim.sign * (down - up) > floor
    agree = np.abs(down - up) <= floor
    share = float(beyond.mean()) if up.size else float("nan")
    ratio = float(np.median(down / up)) if up.size else float("nan")
    return ClaimResult(ctx.claim, share, int(up.size), f"down {'>' if ctx.claim.sign > 0 else '<'} up by more than "
                       f"{RESOLUTION:.0%} at {share:.0%} of {up.size} points, within {RESOLUTION:.0%} at "
                       f"{agree.mean():.0%}; median down/up {_fmt(ratio)}", {"median_ratio": ratio})


def _agrees(ctx: _Context) -> ClaimResult:
    up, down = _up_and_down(ctx)
    agree = np.abs(down - up) <= RESOLUTION * np.abs(up)
    share = float(agree.mean()) if up.size else float("nan")
    larger = float(np.mean(down - up > RESOLUTION * np.abs(up))) if up.size else float("nan")
    return ClaimResult(ctx.claim, share, int(up.size), f"down within {RESOLUTION:.0%} of up at {share:.0%} of "
                       f"{up.size} points (down larger by more at {larger:.0%}); largest difference "
                       f"{np.max(np.abs(down / up - 1.0)):.1%}", {"agree_share": share})


def _fluctuation_with_parameter(ctx: _Context) -> ClaimResult:
    wide = ctx.wide()
    fluct = wide.diff().std(axis=0)
    rho = spearman(ctx.x(wide.columns), fluct.to_numpy())
    share = 1.0 if np.isfinite(rho) and ctx.claim.sign * rho >= STRONG_RANK_CORRELATION else 0.0
    return ClaimResult(ctx.claim, share, 1, f"step-to-step std {_listing(fluct.to_numpy(), wide.columns)}; "
                       f"rho {rho:+.2f}", {"rho": rho})


def _non_periodic(ctx: _Context) -> ClaimResult:
    if ctx.classification is None:
        raise ValueError(f"claim {ctx.claim.key!r} needs a classification table (kind column)")
    lo, hi = ctx.claim.omega_h
    c = ctx.classification
    c = c[(c["omega_h"] >= lo - 1e-9) & (c["omega_h"] <= hi + 1e-9)]
    bad = c["kind"].isin(["chaotic", "quasi-periodic"]).to_numpy()
    runs = sorted(set(c.loc[bad, "kind"]))
    share = float(bad.mean()) if len(c) else float("nan")
    span = f"{c.loc[bad, 'omega_h'].min():.2f}-{c.loc[bad, 'omega_h'].max():.2f}" if bad.any() else "none"
    return ClaimResult(ctx.claim, share, len(c), f"{int(bad.sum())} of {len(c)} points {'/'.join(runs) or 'chaotic'}"
                       f" (in {span}); the rest periodic or subharmonic", {"non_periodic_points": float(bad.sum())})


_RELATIONS: dict[str, Callable[[_Context], ClaimResult]] = {
    "with_parameter": _with_parameter, "peak_with_parameter": _peak_with_parameter,
    "peak_location_with_parameter": _peak_location_with_parameter, "peak_insensitive": _peak_insensitive,
    "highest_peak": _highest_peak, "jump_size_with_parameter": _jump_size_with_parameter,
    "insensitive": _insensitive, "trend": _trend, "jumps": _jumps, "down_vs_up": _down_vs_up, "agrees": _agrees,
    "fluctuation_with_parameter": _fluctuation_with_parameter, "non_periodic": _non_periodic}
assert set(_RELATIONS) == set(KINDS)


def evaluate(claim: Claim, frame: pd.DataFrame, parameter: Mapping[str, float], *,
             classification: pd.DataFrame | None = None) -> ClaimResult:
    """Our numbers for one reading of a claim (the claim as given) on a study table.

    ``parameter`` maps each variant label to its value (module in mm, clutch-stiffness factor), in the order
    the study lists them.
    """
    if claim.kind not in _RELATIONS:
        raise ValueError(f"kind = {claim.kind!r} is not allowed; allowed: {', '.join(KINDS)}")
    if claim.kind != "non_periodic" and claim.metric not in frame:
        raise ValueError(f"claim {claim.key!r}: metric = {claim.metric!r} is not a column of the table"
                         + (" (add the windup lengths with with_windup_length)" if "windup_um" in claim.metric
                            else ""))
    return _RELATIONS[claim.kind](_Context(claim, frame, list(parameter), parameter, classification))


def judge(claim: Claim, frame: pd.DataFrame, parameter: Mapping[str, float], *,
          classification: pd.DataFrame | None = None) -> list[ClaimResult]:
    """Our numbers under every reading of a claim (:func:`readings_of`), the claim's own reading first."""
    return [evaluate(c, frame, parameter, classification=classification) for c in readings_of(claim)]
