"""The seed paper's checkable statements (its sections 3.1-3.3 and conclusions) evaluated on our study tables.

Each :class:`Claim` restates one sentence of the paper in our words with the
figure it refers to, its omega_h range, the study (gear module or clutch
stiffness), the metric and the relation it asserts. :func:`evaluate` computes
the relation on a study table (:meth:`twospeed.analysis.results.StudyResult.to_dataframe`
- one row per variant, direction and omega_h) and returns our numbers and a
verdict, so a claims table is computed from the data, never typed in.

Relations (``kind``) and what is measured over the grid points of the range:

- ``with_parameter`` (sign +1: the metric grows with the parameter, -1: falls):
  Spearman's rank correlation between the variants' parameter values and the
  metric at each omega_h; the share of points with sign * rho >= 0.5 where the
  variants differ by at least :data:`MIN_EFFECT`;
- ``peak_with_parameter``: the same correlation of each variant's largest value
  over the range (one number; share 1 or 0; the peaks must differ by MIN_EFFECT);
- ``insensitive``: the share of points where the variants' spread
  (max - min) / mean is below :data:`INSENSITIVE_SPREAD`;
- ``trend``: the share of steps of the metric along omega_h with the claimed
  sign, over all variants;
- ``jumps``: the share of the named variants with at least one jump in the
  range (a step three times both neighbours, :func:`jumps`);
- ``down_vs_up``: the share of points where the down sweep's value exceeds the
  up sweep's (sign +1) or lies below it (sign -1), over all variants;
- ``fluctuation_with_parameter``: rank correlation between the parameter and the
  standard deviation of the step-to-step change of the metric over the range;
- ``non_periodic``: the share of points of a classification table (the
  bifurcation diagram's ``kind``) that are chaotic or quasi-periodic.

Verdict from the share f: ``reproduced`` when f >= 0.6, ``differs`` when
0.2 < f < 0.6 (the relation holds over part of the range), ``not reproduced``
when f <= 0.2. Model and parameters: ``docs/model.md``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Literal

import numpy as np

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["Claim", "ClaimResult", "PAPER_CLAIMS", "DECIDES", "evaluate", "jumps", "spearman", "INSENSITIVE_SPREAD",
           "REPRODUCED_SHARE", "DIFFERS_SHARE", "VERDICTS"]

INSENSITIVE_SPREAD = 0.05
"""A metric is 'not affected' by the parameter at a point where the variants differ by less than 5 % of the mean."""
MIN_EFFECT = 0.01
"""An ordering counts only where the variants differ by at least 1 % of their mean: smaller differences are
within what the step size, the transient and the record window change by themselves (docs/validation.md)."""
STRONG_RANK_CORRELATION = 0.5
"""|Spearman rho| at or above which a point shows the claimed ordering."""
REPRODUCED_SHARE = 0.6
DIFFERS_SHARE = 0.2
JUMP_FACTOR = 3.0
JUMP_MIN_REL = 0.005
VERDICTS = ("reproduced", "differs", "not reproduced")

Kind = Literal["with_parameter", "peak_with_parameter", "insensitive", "trend", "jumps", "down_vs_up",
               "fluctuation_with_parameter", "non_periodic"]


@dataclass(frozen=True)
class Claim:
    """One checkable statement of the paper."""

    key: str
    figure: str
    """The paper's figure (e.g. "3") or "concl. 2"."""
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
    """A key of :data:`DECIDES`: what decides the verdict."""


@dataclass
class ClaimResult:
    """Our numbers for one claim and the verdict they give."""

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
                "relation": c.kind, "share": self.share, "points": self.points, "our_numbers": self.numbers,
                "verdict": self.verdict, "decides": c.decides, **{f"value_{k}": v for k, v in self.values.items()}}


def _rank(x: np.ndarray) -> np.ndarray:
    order = np.argsort(x, kind="stable")
    ranks = np.empty(len(x))
    ranks[order] = np.arange(len(x))
    return ranks


def spearman(x: Sequence[float], y: Sequence[float]) -> float:
    """Spearman's rank correlation (no ties expected in the parameter; NaN when y is constant)."""
    rx, ry = _rank(np.asarray(x, float)), _rank(np.asarray(y, float))
    if np.all(ry == ry[0]) or np.ptp(np.asarray(y, float)) == 0.0:
        return float("nan")
    return float(np.corrcoef(rx, ry)[0, 1])


def jumps(omega_h: np.ndarray, values: np.ndarray, *, factor: float = JUMP_FACTOR,
          min_rel: float = JUMP_MIN_REL) -> list[tuple[float, float, float]]:
    """Steps of a sweep curve (in run order) larger than ``factor`` times both neighbouring steps and than
    ``min_rel`` of the value: (omega_h before, after, relative change)."""
    y = np.asarray(values, float)
    d = np.diff(y)
    out = []
    for i in range(1, len(d) - 1):
        if abs(d[i]) > factor * max(abs(d[i - 1]), abs(d[i + 1])) and abs(d[i]) > min_rel * abs(y[i]):
            out.append((float(omega_h[i]), float(omega_h[i + 1]), float(d[i] / y[i])))
    return out


def _table(frame: pd.DataFrame, claim: Claim, direction: str | None = None) -> pd.DataFrame:
    lo, hi = claim.omega_h
    f = frame[(frame["direction"] == (direction or claim.direction)) & (frame["omega_h"] >= lo - 1e-9)
              & (frame["omega_h"] <= hi + 1e-9)]
    if claim.variants:
        f = f[f["variant"].isin(claim.variants)]
    return f


def _pivot(frame: pd.DataFrame, metric: str, order: Sequence[str]) -> pd.DataFrame:
    wide = frame.pivot_table(index="omega_h", columns="variant", values=metric)
    return wide[[v for v in order if v in wide.columns]].dropna()


def _fmt(x: float) -> str:
    return f"{x:.3g}"


def evaluate(claim: Claim, frame: pd.DataFrame, parameter: Mapping[str, float], *,
             classification: pd.DataFrame | None = None) -> ClaimResult:
    """Our numbers for a claim on a study table; ``parameter`` maps each variant label to its value
    (module in mm, clutch-stiffness factor), in the order the study lists them."""
    order = list(parameter)
    sub = _table(frame, claim)
    k = claim.kind
    if k == "non_periodic":
        if classification is None:
            raise ValueError(f"claim {claim.key!r} needs a classification table (kind column)")
        lo, hi = claim.omega_h
        c = classification[(classification["omega_h"] >= lo - 1e-9) & (classification["omega_h"] <= hi + 1e-9)]
        bad = c["kind"].isin(["chaotic", "quasi-periodic"]).to_numpy()
        runs = sorted(set(c.loc[bad, "kind"]))
        share = float(bad.mean()) if len(c) else float("nan")
        span = (f"{c.loc[bad, 'omega_h'].min():.2f}-{c.loc[bad, 'omega_h'].max():.2f}" if bad.any() else "none")
        return ClaimResult(claim, share, len(c), f"{int(bad.sum())} of {len(c)} points {'/'.join(runs) or 'chaotic'}"
                           f" (in {span}); the rest periodic or subharmonic", {"non_periodic_points": float(bad.sum())})
    if k == "trend":
        steps, good = 0, 0
        for _, g in sub.groupby("variant"):
            y = g.sort_values("omega_h")[claim.metric].to_numpy()
            d = np.diff(y)
            steps += len(d)
            good += int(np.sum(np.sign(d) == claim.sign))
        share = good / steps if steps else float("nan")
        word = "rising" if claim.sign > 0 else "falling"
        return ClaimResult(claim, share, steps, f"{good} of {steps} steps {word} (all variants)")
    if k == "jumps":
        labels = list(claim.variants) or order
        found = {}
        for label in labels:
            g = sub[sub["variant"] == label]
            g = g.sort_values("omega_h", ascending=claim.direction == "up")
            found[label] = jumps(g["omega_h"].to_numpy(), g[claim.metric].to_numpy())
        with_jump = [label for label in labels if found[label]]
        share = len(with_jump) / len(labels) if labels else float("nan")
        where = "; ".join(f"{label}: " + ", ".join(f"{a:.2f}->{b:.2f} ({r:+.0%})" for a, b, r in found[label][:3])
                          for label in with_jump[:3])
        return ClaimResult(claim, share, len(labels), f"jumps in {len(with_jump)} of {len(labels)} variants"
                           + (f" ({where})" if where else ""), {"variants_with_jumps": float(len(with_jump))})
    if k == "down_vs_up":
        up = _pivot(_table(frame, claim, "up"), claim.metric, order)
        down = _pivot(_table(frame, claim, "down"), claim.metric, order)
        common = up.index.intersection(down.index)
        diff = (down.loc[common] - up.loc[common]).to_numpy().ravel()
        share = float(np.mean(np.sign(diff) == claim.sign)) if diff.size else float("nan")
        ratio = float(np.median((down.loc[common] / up.loc[common]).to_numpy())) if diff.size else float("nan")
        return ClaimResult(claim, share, int(diff.size), f"down {'>' if claim.sign > 0 else '<'} up at "
                           f"{share:.0%} of {diff.size} points; median down/up {_fmt(ratio)}", {"median_ratio": ratio})
    wide = _pivot(sub, claim.metric, order)
    x = np.array([parameter[v] for v in wide.columns])
    if k == "insensitive":
        vals = wide.to_numpy()
        spread = np.ptp(vals, axis=1) / np.maximum(np.abs(vals.mean(axis=1)), 1e-300)
        share = float(np.mean(spread < INSENSITIVE_SPREAD)) if len(spread) else float("nan")
        return ClaimResult(claim, share, len(spread), f"variants within {INSENSITIVE_SPREAD:.0%} at {share:.0%} of "
                           f"{len(spread)} points; median spread {np.median(spread):.1%}, largest {spread.max():.0%}",
                           {"median_spread": float(np.median(spread)), "max_spread": float(spread.max())})
    if k == "with_parameter":
        vals = wide.to_numpy()
        rho = np.array([spearman(x, row) for row in vals])
        spread = np.ptp(vals, axis=1) / np.maximum(np.abs(vals.mean(axis=1)), 1e-300)
        ok = (np.nan_to_num(claim.sign * rho, nan=0.0) >= STRONG_RANK_CORRELATION) & (spread >= MIN_EFFECT)
        first, last = wide.iloc[:, 0], wide.iloc[:, -1]
        change = float(np.median(last / first - 1.0))
        share = float(ok.mean()) if len(ok) else float("nan")
        return ClaimResult(claim, share, len(ok), f"ordering as claimed, by >= {MIN_EFFECT:.0%}, at {share:.0%} of "
                           f"{len(ok)} points (median "
                           f"rho {np.nanmedian(rho):+.2f}); median change {wide.columns[0]} -> {wide.columns[-1]}: "
                           f"{change:+.1%}", {"median_rho": float(np.nanmedian(rho)), "median_change": change})
    if k == "peak_with_parameter":
        peaks = wide.max(axis=0)
        rho = spearman(x, peaks.to_numpy())
        effect = float(np.ptp(peaks.to_numpy()) / max(abs(float(peaks.mean())), 1e-300))
        share = 1.0 if (np.isfinite(rho) and claim.sign * rho >= STRONG_RANK_CORRELATION
                        and effect >= MIN_EFFECT) else 0.0
        listing = ", ".join(f"{_fmt(v)}" for v in peaks.to_numpy())
        return ClaimResult(claim, share, 1, f"peaks {listing} ({' / '.join(wide.columns)}); rho {rho:+.2f}, "
                           f"spread {effect:.1%}", {"rho": rho, "spread": effect})
    if k == "fluctuation_with_parameter":
        fluct = wide.diff().std(axis=0)
        rho = spearman(x, fluct.to_numpy())
        share = 1.0 if np.isfinite(rho) and claim.sign * rho >= STRONG_RANK_CORRELATION else 0.0
        listing = ", ".join(f"{_fmt(v)}" for v in fluct.to_numpy())
        return ClaimResult(claim, share, 1, f"step-to-step std {listing} ({' / '.join(wide.columns)}); "
                           f"rho {rho:+.2f}", {"rho": rho})
    raise ValueError(f"kind = {k!r} is not allowed; allowed: {', '.join(Kind.__args__)}")


def _m(*mm: float) -> tuple[str, ...]:
    return tuple(f"m = {m:g} mm" for m in mm)


DECIDES: dict[str, str] = {
    "module scaling": "omega_h is normalised by each module's own omega_n, and how the modes move with m depends "
                      "on the tooth-stiffness method, face width and gear-body inertias, which the paper does not "
                      "give (docs/model.md chooses ISO 6336 stiffness, 30 mm, solid disks)",
    "clutch line": "the shaft stiffnesses, clutch inertias and K_c, which the paper does not give: with ours the "
                   "clutch mode sits at 0.037 omega_n, far below every mesh excitation, so K_c hardly reaches the "
                   "meshes (the next column evaluates the stiffer clutch line of section 3.3)",
    "backlash": "the backlash and STE amplitudes (not given in the paper) set where contact is lost and where the "
                "curves jump",
    "windup statics": "the windup's mean is the clutch torque over K_c, which the module does not change (same "
                      "torques); only its small oscillating part depends on the module",
    "chaos test": "our classification of the standard set's up sweep (largest Lyapunov exponent, repetition of "
                  "the Poincare section, section 4); the paper gives no criterion",
    "branch": "which branch each sweep follows (the jumps); up and down coincide where one branch is stable, so "
              "down > up holds at about half the points there",
    "superharmonics": "the superharmonic resonances below omega_h 0.2, whose wiggles set the sign of each step",
}
"""What decides a verdict: a parameter the paper does not give, a units reading, the clutch line (the claims'
``decides`` tags)."""

_GEOMETRY, _CLUTCH_LINE, _BACKLASH, _WINDUP, _CHAOS = ("module scaling", "clutch line", "backlash",
                                                       "windup statics", "chaos test")

PAPER_CLAIMS: tuple[Claim, ...] = (
    # ---- section 3.1: module, pair 1 (Figs. 3-5)
    Claim("f3_rise", "3", "Up sweep, 0.59-0.94: RMS DTE of pair 1 rises with omega_h", "module", "rms_dte1_um",
          (0.59, 0.94), "trend", +1, decides=_BACKLASH),
    Claim("f3_small_m", "3", "Up sweep, 0.59-0.94: the smaller the module, the larger the RMS DTE of pair 1",
          "module", "rms_dte1_um", (0.59, 0.94), "with_parameter", -1, decides=_GEOMETRY),
    Claim("f3_hi1", "3", "Up sweep, 0.98-1.16: RMS DTE of pair 1 not affected by the module", "module",
          "rms_dte1_um", (0.98, 1.16), "insensitive", decides=_GEOMETRY),
    Claim("f3_hi2", "3", "Up sweep, 1.47-2.5: RMS DTE of pair 1 not affected by the module", "module",
          "rms_dte1_um", (1.47, 2.5), "insensitive", decides=_GEOMETRY),
    Claim("f3_down_low", "3", "Low band (0.1-0.94): RMS DTE of pair 1 larger on the down sweep than on the up sweep",
          "module", "rms_dte1_um", (0.1, 0.94), "down_vs_up", +1, decides="branch"),
    Claim("f3_down_hi", "3", "High band (1.47-2.5): down sweep's RMS DTE of pair 1 consistent with the up sweep's",
          "module", "rms_dte1_um", (1.47, 2.5), "down_vs_up", +1,
          decides="branch"),
    Claim("f4_jumps", "4", "Up sweep, 0.1-0.59: ODTE of pair 1 jumps", "module", "odte1_um", (0.1, 0.59), "jumps",
          decides=_BACKLASH),
    Claim("f4_small_m", "4", "Up sweep, 0.59-0.94: the smaller the module, the larger the ODTE of pair 1", "module",
          "odte1_um", (0.59, 0.94), "with_parameter", -1, decides=_GEOMETRY),
    Claim("f4_hi", "4", "Up sweep, high band (1.47-2.5): the module has little effect on ODTE of pair 1", "module",
          "odte1_um", (1.47, 2.5), "insensitive", decides=_GEOMETRY),
    Claim("f5_low", "5", "Up sweep, 0.1-0.11: Kv of pair 1 falls", "module", "kv1", (0.1, 0.11), "trend", -1,
          decides="superharmonics"),
    Claim("f5_mid", "5", "Up sweep, 0.59-0.98: a larger module gives a larger Kv of pair 1", "module", "kv1",
          (0.59, 0.98), "with_parameter", +1, decides=_GEOMETRY),
    Claim("f5_hi", "5", "Up sweep, 0.98-2.03: a larger module gives a larger Kv of pair 1", "module", "kv1",
          (0.98, 2.03), "with_parameter", +1, decides=_GEOMETRY),
    Claim("f5_top", "5", "Up sweep, 2.03-2.5: the module has little effect on Kv of pair 1", "module", "kv1",
          (2.03, 2.5), "insensitive", decides=_GEOMETRY),
    # ---- module, pair 2 (Figs. 6-8)
    Claim("f6_jumps", "6", "Up sweep, 0.32-1.05: RMS DTE of pair 2 jumps", "module", "rms_dte2_um", (0.32, 1.05),
          "jumps", decides=_BACKLASH),
    Claim("f6_hi", "6", "Up sweep, mid-to-high band (1.05-2.5): the larger the module, the smaller RMS DTE of pair 2",
          "module", "rms_dte2_um", (1.05, 2.5), "with_parameter", -1, decides=_GEOMETRY),
    Claim("f7_jumps", "7", "Up sweep, 0.32-1.01: ODTE of pair 2 jumps", "module", "odte2_um", (0.32, 1.01), "jumps",
          decides=_BACKLASH),
    Claim("f7_hi", "7", "Up sweep, high band (1.01-2.5): the module's effect on ODTE of pair 2 is negligible",
          "module", "odte2_um", (1.01, 2.5), "insensitive", decides=_GEOMETRY),
    Claim("f8_low", "8", "Up sweep, 0.1-0.11: Kv of pair 2 falls", "module", "kv2", (0.1, 0.11), "trend", -1,
          decides="superharmonics"),
    Claim("f8_mid", "8", "Up sweep, 0.7-1.08: a larger module gives a larger peak Kv of pair 2", "module", "kv2",
          (0.7, 1.08), "peak_with_parameter", +1, decides=_GEOMETRY),
    Claim("f8_hi", "8", "Up sweep, 1.08-2.5: a larger module gives a larger Kv of pair 2", "module", "kv2",
          (1.08, 2.5), "with_parameter", +1, decides=_GEOMETRY),
    # ---- section 3.2: the clutch windup (Figs. 9-10; settled response)
    Claim("f9_fall", "9", "Up sweep, 0.1-0.48: RMS windup falls with omega_h", "module", "settled_rms_windup_mrad",
          (0.1, 0.48), "trend", -1, decides=_WINDUP),
    Claim("f9_m", "9", "Up sweep, 0.1-2.5: the larger the module, the larger the RMS windup", "module",
          "settled_rms_windup_mrad", (0.1, 2.5), "with_parameter", +1, decides=_WINDUP),
    Claim("f9_fluct", "9", "Up sweep: the larger the module, the more the RMS windup fluctuates with omega_h",
          "module", "settled_rms_windup_mrad", (0.1, 2.5), "fluctuation_with_parameter", +1, decides=_WINDUP),
    Claim("f9_down", "9", "Down sweep: the module has the same effect on the RMS windup (larger m, larger windup)",
          "module", "settled_rms_windup_mrad", (0.1, 2.5), "with_parameter", +1, direction="down", decides=_WINDUP),
    Claim("f10_fall", "10", "Up sweep, 0.1-0.44: oscillating windup falls with omega_h", "module",
          "settled_osc_windup_mrad", (0.1, 0.44), "trend", -1, decides=_WINDUP),
    Claim("f10_jumps", "10", "Up sweep, 0.45-1.41: for m = 5 and 6 the oscillating windup jumps", "module",
          "settled_osc_windup_mrad", (0.45, 1.41), "jumps", variants=_m(5, 6), decides=_BACKLASH),
    Claim("f10_hi", "10", "Up sweep, omega_h >= 1.82: the module has little influence on the oscillating windup",
          "module", "settled_osc_windup_mrad", (1.82, 2.5), "insensitive", decides=_WINDUP),
    # ---- section 3.3: clutch stiffness, pair 1 (Figs. 11-13)
    Claim("f11_low", "11", "Up sweep, 0.1-0.28: K_c has no obvious influence on RMS DTE of pair 1",
          "clutch_stiffness", "rms_dte1_um", (0.1, 0.28), "insensitive", decides=_CLUTCH_LINE),
    Claim("f11_peak", "11", "Up sweep, 0.55-0.88: the larger K_c, the smaller the peak RMS DTE of pair 1",
          "clutch_stiffness", "rms_dte1_um", (0.55, 0.88), "peak_with_parameter", -1, decides=_CLUTCH_LINE),
    Claim("f11_peak2", "11", "Up sweep, 1.07-1.46: the larger K_c, the smaller the peak RMS DTE of pair 1",
          "clutch_stiffness", "rms_dte1_um", (1.07, 1.46), "peak_with_parameter", -1, decides=_CLUTCH_LINE),
    Claim("f12_jump", "12", "Up sweep, 0.58-0.88: ODTE of pair 1 jumps", "clutch_stiffness", "odte1_um",
          (0.58, 0.88), "jumps", decides=_BACKLASH),
    Claim("f12_085", "12", "At the jump near omega_h = 0.85: the larger K_c, the smaller the ODTE peak of pair 1",
          "clutch_stiffness", "odte1_um", (0.8, 0.9), "peak_with_parameter", -1, decides=_CLUTCH_LINE),
    Claim("f13_low", "13", "Up sweep, low band (0.1-0.59): a smaller K_c gives a smaller Kv of pair 1",
          "clutch_stiffness", "kv1", (0.1, 0.59), "with_parameter", +1, decides=_CLUTCH_LINE),
    Claim("f13_087", "13", "At the jump near omega_h = 0.87: the larger K_c, the larger the Kv peak of pair 1",
          "clutch_stiffness", "kv1", (0.82, 0.92), "peak_with_parameter", +1, decides=_CLUTCH_LINE),
    Claim("f13_chaos", "13", "0.99-2: the response is chaotic", "standard", "kind", (0.99, 2.0), "non_periodic",
          decides=_CHAOS),
    Claim("f13_mid", "13", "Up sweep, 0.99-2: the larger K_c, the larger Kv of pair 1", "clutch_stiffness", "kv1",
          (0.99, 2.0), "with_parameter", +1, decides=_CLUTCH_LINE),
    Claim("f13_hi", "13", "Up sweep, high band (2-2.5): Kv of pair 1 not affected by K_c", "clutch_stiffness", "kv1",
          (2.0, 2.5), "insensitive", decides=_CLUTCH_LINE),
    # ---- clutch stiffness, pair 2 (Figs. 14-16)
    Claim("f14_jumps", "14", "Up sweep, 0.4-0.8 (at 0.44 and 0.65-0.80): RMS DTE of pair 2 jumps", "clutch_stiffness",
          "rms_dte2_um", (0.4, 0.8), "jumps", decides=_BACKLASH),
    Claim("f14_hi", "14", "High band (1.5-2.5): with K_c x 0.1 the RMS DTE of pair 2 fluctuates less",
          "clutch_stiffness", "rms_dte2_um", (1.5, 2.5), "fluctuation_with_parameter", +1, decides=_CLUTCH_LINE),
    Claim("f15_044", "15", "Near omega_h = 0.44: ODTE of pair 2 jumps", "clutch_stiffness", "odte2_um", (0.38, 0.5),
          "jumps", decides=_BACKLASH),
    Claim("f15_mid", "15", "0.61-1.5: K_c x 5 and x 10 reduce the ODTE of pair 2 (larger K_c, smaller ODTE)",
          "clutch_stiffness", "odte2_um", (0.61, 1.5), "with_parameter", -1, decides=_CLUTCH_LINE),
    Claim("f16_low", "16", "Up sweep, low band (0.1-0.59): a smaller K_c gives a smaller Kv of pair 2",
          "clutch_stiffness", "kv2", (0.1, 0.59), "with_parameter", +1, decides=_CLUTCH_LINE),
    Claim("f16_chaos", "16", "0.72-1.13: the response is chaotic", "standard", "kind", (0.72, 1.13), "non_periodic",
          decides=_CHAOS),
    Claim("f16_mid", "16", "Up sweep, 0.72-1.13: the larger K_c, the larger Kv of pair 2", "clutch_stiffness",
          "kv2", (0.72, 1.13), "with_parameter", +1, decides=_CLUTCH_LINE),
    Claim("f16_hi", "16", "Up sweep, high band (1.5-2.5): Kv of pair 2 not affected by K_c", "clutch_stiffness",
          "kv2", (1.5, 2.5), "insensitive", decides=_CLUTCH_LINE),
    # ---- conclusions
    Claim("c1_dte", "concl. 1", "omega_h <= 1: a larger module gives a smaller DTE (pair 1)", "module",
          "rms_dte1_um", (0.1, 1.0), "with_parameter", -1, decides=_GEOMETRY),
    Claim("c1_kv_low", "concl. 1", "omega_h <= 1: a larger module gives a smaller Kv (pair 1)", "module", "kv1",
          (0.1, 1.0), "with_parameter", -1, decides=_GEOMETRY),
    Claim("c1_kv_mid", "concl. 1", "1 <= omega_h <= 2: a smaller module gives a smaller Kv (pair 1)", "module", "kv1",
          (1.0, 2.0), "with_parameter", +1, decides=_GEOMETRY),
    Claim("c1_hi", "concl. 1", "omega_h >= 2: DTE and Kv hardly affected by the module (pair 1 Kv)", "module", "kv1",
          (2.0, 2.5), "insensitive", decides=_GEOMETRY),
    Claim("c2_windup", "concl. 2", "The windup grows with the gear module (choose a small module)", "module",
          "settled_rms_windup_mrad", (0.1, 2.5), "with_parameter", +1, decides=_WINDUP),
    Claim("c2_osc", "concl. 2", "The oscillating windup grows with the gear module", "module",
          "settled_osc_windup_mrad", (0.1, 2.5), "with_parameter", +1, decides=_WINDUP),
    Claim("c3_dte", "concl. 3", "Low and middle band (0.1-1.5): a larger K_c gives a smaller DTE (ODTE, pair 1)",
          "clutch_stiffness", "odte1_um", (0.1, 1.5), "with_parameter", -1, decides=_CLUTCH_LINE),
    Claim("c3_hi", "concl. 3", "High band (1.5-2.5): K_c has little effect (ODTE, pair 1)", "clutch_stiffness",
          "odte1_um", (1.5, 2.5), "insensitive", decides=_CLUTCH_LINE),
    Claim("c3_kv", "concl. 3", "A lower Kv needs a K_c that is not too high (Kv of pair 1 grows with K_c)",
          "clutch_stiffness", "kv1", (0.1, 2.5), "with_parameter", +1, decides=_CLUTCH_LINE),
)
"""Every checkable statement of the paper's sections 3.1-3.3 and conclusions, in figure order."""
