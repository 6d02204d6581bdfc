"""Sections 5.6-5.8: the non-smooth periodic-orbit continuation - its run, its bifurcations by kind, where a stable
orbit is born or dies, the sweeps' jumps against them, the stable branches against the atlas and the sweeps."""

from __future__ import annotations

import re

import numpy as np
import pandas as pd

from twospeed import plotting
from twospeed.analysis.continuation import BIFURCATION_KINDS, Bifurcation, ContinuationResult
from twospeed.analysis.continuation.events import TRANSITION_KINDS
from twospeed.analysis.frequency_response import continue_response
from twospeed.analysis.protocol import SweepSettings
from twospeed.plotting import plot_multipliers, plot_response

from .attractors import ATLAS, attractors_and_landing, write_stable_branch_block
from .common import DATA, P, log, note, savefig, significant, write_block, write_table
from .sweeps import jumps, standard_sweeps

RUN_BEGIN = "<!-- continuation run: written by docs/make_report.py (section continuation) -->"
RUN_END = "<!-- end of continuation run -->"
CHANGES_BEGIN = "<!-- stability changes: written by docs/make_report.py (section continuation) -->"
CHANGES_END = "<!-- end of stability changes -->"
CASCADE_BEGIN = "<!-- cascade: written by docs/make_report.py (section continuation) -->"
CASCADE_END = "<!-- end of cascade -->"
JUMPS_BEGIN = "<!-- sweep jumps: written by docs/make_report.py (section continuation) -->"
JUMPS_END = "<!-- end of sweep jumps -->"
OFF_BEGIN = "<!-- atlas orbits off the continuation: written by docs/make_report.py (section continuation) -->"
OFF_END = "<!-- end of atlas orbits off the continuation -->"
SAME_LAM = 1e-3
"""Bifurcations of one kind within this in omega_h and 0.5 % in ODTE1 are one event on several branches (the phase
copies of 5.2 and the cascade's branches reached from several parents)."""
PATTERN = re.compile(r"pattern of (\d+) of its \d+ shooting segments doubles")
"""The words a subharmonic doubling's detail names the doubled pattern with (branches.py: _name_doubled_pattern)."""
SHORT_NAMES = {"odte1_um": "ODTE1", "kv1": "Kv1"}
"""The metrics the jump check reads, as the text names them."""
ATLAS_MATCH_LAM = 0.006
"""How far in omega_h the nearest continued orbit of an atlas orbit off the stable branches is looked for."""


def run() -> None:
    """Continuation over 0.1-2.5: its tables and figures, the sweeps' jumps and points against it, the atlas."""
    log("continuation 0.1 <= omega_h <= 2.5 (warm-up first, then timed)")
    continue_response(P, omega_h_start=0.8, omega_h_stop=0.82, seed_from_sweeps=False)
    res = continue_response(P, omega_h_start=0.1, omega_h_stop=2.5, grid=SweepSettings(), seed_from_sweeps=True)
    note("cont_wall_s", round(res.wall_time_s, 1))
    note("cont_evaluations", res.evaluations)
    note("cont_summary", res.summary())
    res.to_csv(DATA / "continuation.csv")
    branches = branch_table(res)
    write_table(branches, "continuation_branches.csv", digits=6)
    note("cont_branches", len(res.branches))
    note("cont_orbits", int(branches.orbits.sum()))
    note("cont_stop_reasons", branches.stop_reason.str.split(" at ").str[0].value_counts().to_dict())
    counts = count_table(res)
    write_table(counts, "continuation_bifurcation_counts.csv", digits=6)
    note("cont_bifurcations", len(res.bifurcations))
    note("cont_bif_kinds", {k: v for k, v in zip(counts.kind, counts.located)})
    changes = stability_changes(res)
    write_table(changes, "continuation_stability_changes.csv", digits=6)
    note("cont_stability_change_events", len(changes))
    write_block(RUN_BEGIN, RUN_END, _run_lines(res, counts))
    write_block(CHANGES_BEGIN, CHANGES_END, _change_lines(changes))
    cascade = cascade_table(res)
    write_table(cascade, "continuation_cascade.csv", digits=6)
    write_block(CASCADE_BEGIN, CASCADE_END, _cascade_lines(cascade))

    up, down = standard_sweeps()
    jump_rows = jump_table(res, up, down)
    write_table(jump_rows, "continuation_sweep_jumps.csv", digits=6)
    write_block(JUMPS_BEGIN, JUMPS_END, _jump_lines(jump_rows))
    sweep_points_on_branches(res, up, down)
    figures(res, up, down)
    attractors_and_landing(res)
    write_stable_branch_block()
    off = atlas_orbits_off(res)
    write_table(off, "continuation_atlas_off.csv", digits=6)
    write_block(OFF_BEGIN, OFF_END, _off_lines(off))


# ---- tables of the run ----

def branch_table(res: ContinuationResult) -> pd.DataFrame:
    """One row per branch: period, parent, omega_h extent, orbits, stable orbits and segments, why it stopped."""
    return pd.DataFrame([{"branch": b.index, "multiple": b.multiple, "parent": b.parent, "orbits": len(b.points),
                          "omega_h_min": b.lam.min(), "omega_h_max": b.lam.max(),
                          "stable_orbits": int(b.stable.sum()), "stable_segments": len(b.stable_segments()),
                          "stop_reason": b.stop_reason} for b in res.branches])


def count_table(res: ContinuationResult) -> pd.DataFrame:
    """Per kind: located, changing stability, between unstable orbits, and (switching events) by element."""
    rows = []
    for kind, (located, changing) in res.bifurcation_counts().items():
        found = [b for b in res.bifurcations if b.kind == kind]
        elements = pd.Series([b.detail.split(" ", 1)[0] for b in found]).value_counts() if kind in TRANSITION_KINDS \
            else pd.Series(dtype=int)
        rows.append({"kind": kind, "located": located, "changing_stability": changing,
                     "between_unstable_orbits": located - changing,
                     "by_element": ", ".join(f"{e} {n}" for e, n in elements.items()),
                     "events_along_the_orbits": sum(b.events for b in found) if kind in TRANSITION_KINDS else 0})
    return pd.DataFrame(rows)


def _same_event(a: Bifurcation, b: Bifurcation) -> bool:
    oa, ob = a.point.metrics.get("odte1_um", np.nan), b.point.metrics.get("odte1_um", np.nan)
    return a.kind == b.kind and abs(a.lam - b.lam) <= SAME_LAM and abs(oa - ob) <= 5e-3 * abs(oa)


def stability_changes(res: ContinuationResult) -> pd.DataFrame:
    """Every bifurcation where a stable orbit is born or dies, one row per event (the branches that carry it
    merged), in omega_h order: kind, where, the branches, the critical multiplier, the orbit's load, what."""
    groups: list[list[Bifurcation]] = []
    for bif in sorted((b for b in res.bifurcations if b.changes_stability), key=lambda b: b.lam):
        for g in groups:
            if _same_event(g[0], bif):
                g.append(bif)
                break
        else:
            groups.append([bif])
    rows = []
    for g in groups:
        lam = np.array([b.lam for b in g])
        mu = g[0].critical_multiplier
        m = g[0].point.metrics
        rows.append({"omega_h": float(lam.mean()), "omega_h_spread": float(lam.max() - lam.min()), "kind": g[0].kind,
                     "branches": " ".join(str(i) for i in sorted({b.branch for b in g})),
                     "multiplier_re": float(mu.real), "multiplier_im": float(mu.imag),
                     "multiplier_abs": float(abs(mu)), "odte1_um": m.get("odte1_um"), "kv1": m.get("kv1"),
                     "kv2": m.get("kv2"), "detail": g[0].detail})
    return pd.DataFrame(rows)


def _run_lines(res: ContinuationResult, counts: pd.DataFrame) -> list[str]:
    """The `continue` summary and the bifurcations by kind (validation.md, 5.6)."""
    lines = [f"`twospeed continue` summary of this run ({res.wall_time_s:.0f} s wall, {res.evaluations:,} "
             "period-map evaluations):", "", "```", *res.summary(), "```", "",
             "| kind | located | where a stable orbit is born or dies | with no change of stability | "
             "by element (switching events) |", "|---|---|---|---|---|"]
    order = {k: i for i, k in enumerate(BIFURCATION_KINDS)}
    for r in sorted(counts.to_dict("records"), key=lambda r: order[r["kind"]]):
        lines.append(f"| {r['kind'].replace('_', ' ')} | {r['located']} | {r['changing_stability']} | "
                     f"{r['between_unstable_orbits']} | {r['by_element'] or '-'} |")
    return lines


def _mu(r: dict) -> str:
    if abs(r["multiplier_im"]) > 1e-9:
        return f"{r['multiplier_re']:.3f}{r['multiplier_im']:+.3f}i (abs {r['multiplier_abs']:.4g})"
    return f"{r['multiplier_re']:.4g}"


def _change_lines(changes: pd.DataFrame) -> list[str]:
    lines = ["| omega_h | kind | branches | critical multiplier | ODTE1 (um) / Kv1 | what happened |",
             "|---|---|---|---|---|---|"]
    for r in changes.to_dict("records"):
        where = f"{r['omega_h']:.4f}" + (f" (+-{r['omega_h_spread'] / 2:.1e})" if r["omega_h_spread"] > 5e-5 else "")
        lines.append(f"| {where} | {r['kind'].replace('_', ' ')} | {r['branches']} | {_mu(r)} | "
                     f"{r['odte1_um']:.3g} / {r['kv1']:.3g} | {r['detail'] or '-'} |")
    return lines


def cascade_table(res: ContinuationResult) -> pd.DataFrame:
    """The branches switched at subharmonic doublings grouped by the mesh periods their orbits repeat after (twice
    the doubled pattern; a root branch: the pattern of its first switched child), each level's stable omega_h ranges
    (merged over its branches) and the bifurcations other than folds where its orbits gain or lose stability."""
    born = {b.child_branch: b for b in res.bifurcations if b.child_branch is not None}
    by_index = {b.index: b for b in res.branches}
    level: dict[int, int] = {}
    for b in res.branches:
        bif = born.get(b.index)
        found = PATTERN.search(bif.detail) if bif is not None else None
        if found is None or by_index[bif.branch].multiple != b.multiple:
            continue
        level.setdefault(bif.branch, int(found.group(1)))  # a root: the pattern that doubles on it first
        level[b.index] = 2 * int(found.group(1))
    rows = []
    for periods in sorted(set(level.values())):
        members = [by_index[i] for i in sorted(level) if level[i] == periods]
        events = stability_changes(ContinuationResult(res.problem, res.settings, members, [
            b for b in res.bifurcations if b.branch in {m.index for m in members} and b.kind != "fold"]))
        rows.append({"mesh_periods": periods, "branches": " ".join(str(m.index) for m in members),
                     "stable_ranges": ", ".join(f"{lo:.4f}-{hi:.4f}" for lo, hi in res.stable_ranges(members)),
                     "stability_changes": ", ".join(f"{r.kind.replace('_', ' ')} {r.omega_h:.4f}"
                                                    for r in events.itertuples()) if len(events) else ""})
    return pd.DataFrame(rows)


def _cascade_lines(cascade: pd.DataFrame) -> list[str]:
    lines = ["| orbits repeating after (mesh periods) | branches | stable omega_h (merged) | where they gain or lose "
             "stability (folds aside) |", "|---|---|---|---|"]
    lines += [f"| {r['mesh_periods']} | {r['branches']} | {r['stable_ranges']} | {r['stability_changes'] or '-'} |"
              for r in cascade.to_dict("records")]
    return lines


# ---- the sweeps against the continuation ----

def stable_runs(res: ContinuationResult) -> list[pd.DataFrame]:
    """The stable runs of every branch (``Branch.stable_segments``), split where omega_h turns (a non-smooth fold
    can pass without a change of stability), sorted by omega_h."""
    out = []
    for b in res.branches:
        df = b.to_dataframe()
        turn = np.r_[False, np.diff(np.sign(np.diff(df.omega_h.to_numpy()))) != 0, False]
        for run in b.stable_segments():
            starts = [run.start] + [i for i in range(run.start, run.stop) if turn[i]] + [run.stop]
            for lo, hi in zip(starts[:-1], starts[1:]):
                if hi - lo > 1:
                    out.append(df.iloc[lo:hi].sort_values("omega_h"))
    return out


def _joined(segments: list[pd.DataFrame], a: pd.Series, b: pd.Series, rel: float = 0.01) -> bool:
    """Whether one stable segment passes both sweep points (ODTE1 and Kv1 within rel)."""
    for seg in segments:
        w = seg.omega_h.to_numpy()
        if not (w[0] <= min(a.name, b.name) and max(a.name, b.name) <= w[-1]):
            continue
        if all(abs(np.interp(pt.name, w, seg[m].to_numpy()) - pt[m]) <= rel * abs(pt[m])
               for pt in (a, b) for m in ("odte1_um", "kv1")):
            return True
    return False


def jump_table(res: ContinuationResult, up: pd.DataFrame, down: pd.DataFrame) -> pd.DataFrame:
    """Every jump of both sweeps with the nearest bifurcation where a stable orbit is born or dies; a step whose
    two points lie on one stable segment (a steep part of the curve, the superharmonic wiggles) is marked so."""
    segments = stable_runs(res)
    seen = [b for b in res.bifurcations if b.changes_stability]
    lam = np.array([b.lam for b in seen])
    rows = []
    for name, df in (("up", up), ("down", down)):
        points = df.set_index("omega_h")
        for a, b, metric, change in jumps(df):
            k = int(np.argmin(np.abs(lam - 0.5 * (a + b))))
            rows.append({"sweep": name, "omega_h_before": a, "omega_h_after": b, "metric": metric,
                         "relative_change": change, "on_one_stable_segment": _joined(segments, points.loc[a],
                                                                                     points.loc[b]),
                         "nearest_kind": seen[k].kind, "nearest_omega_h": float(lam[k]),
                         "nearest_branch": seen[k].branch, "distance": float(abs(lam[k] - 0.5 * (a + b)))})
    table = pd.DataFrame(rows)
    real = table[~table.on_one_stable_segment]
    note("cont_sweep_jumps", (len(real), int((real.distance <= 0.005).sum())))
    note("cont_sweep_steep_steps", [(r.sweep, r.omega_h_before, r.omega_h_after)
                                    for r in table[table.on_one_stable_segment].itertuples()])
    return table


def _jump_lines(table: pd.DataFrame) -> list[str]:
    lines = ["| sweep | jump (omega_h) | in | nearest bifurcation where a stable orbit ends | distance from the "
             "step's middle |", "|---|---|---|---|---|"]
    for r in table[~table.on_one_stable_segment].to_dict("records"):
        lines.append(f"| {r['sweep']} | {r['omega_h_before']:.2f} -> {r['omega_h_after']:.2f} | "
                     f"{SHORT_NAMES.get(r['metric'], r['metric'])} | "
                     f"{r['nearest_kind'].replace('_', ' ')} at {r['nearest_omega_h']:.4f} (branch "
                     f"{r['nearest_branch']}) | {r['distance']:.4f} |")
    return lines


def sweep_points_on_branches(res: ContinuationResult, up: pd.DataFrame, down: pd.DataFrame) -> None:
    """How many periodic sweep points lie within 1 % (ODTE1) of a stable continued orbit whose period divides
    theirs, and how many the periodicity test labels 2 or 4 although they lie on a stable period-1 orbit."""
    for name, df in (("up", up), ("down", down)):
        periodic = df[df.period_multiple > 0]
        errs = np.array([_nearest_stable(res, r.omega_h, {"odte1_um": r.odte1_um}, int(r.period_multiple))
                         for r in periodic.itertuples()])
        on1 = [w for w, o, k in zip(periodic.omega_h, periodic.odte1_um, periodic.period_multiple)
               if k > 1 and _nearest_stable(res, w, {"odte1_um": o}, 1) < 0.01]
        misses = periodic.omega_h[~(errs < 0.01)].round(3).tolist()
        note(f"cont_{name}_sweep_label_2_or_4_but_on_period1_branch", len(on1))
        note(f"cont_{name}_periodic_points_on_stable_branch_1pct", (int((errs < 0.01).sum()), len(errs)))
        note(f"cont_{name}_periodic_points_median_rel", significant(np.median(errs[np.isfinite(errs)])))
        note(f"cont_{name}_periodic_points_off_1pct", misses)


def _nearest_stable(res: ContinuationResult, omega_h: float, values: dict[str, float], multiple: int, *,
                    same_period: bool = False) -> float:
    """Smallest relative difference (the largest over the metrics in values) to a stable continued orbit,
    interpolated in omega_h between two neighbours of a branch of which one is stable (a stable orbit beside a
    bifurcation lies between the last stable and the first unstable one), on branches whose period divides
    ``multiple`` (``same_period``: equals it); inf where none passes omega_h."""
    best = np.inf
    for b in res.branches:
        if (b.multiple != multiple) if same_period else (multiple % b.multiple):
            continue  # a period-1 orbit also repeats after 2 and 4 periods
        lam, st = b.lam, b.stable
        columns = {m: b.column(m) for m in values}
        for i in np.flatnonzero(st[:-1] | st[1:]):
            if min(lam[i], lam[i + 1]) <= omega_h <= max(lam[i], lam[i + 1]):
                f = 0.0 if lam[i + 1] == lam[i] else (omega_h - lam[i]) / (lam[i + 1] - lam[i])
                best = min(best, max(abs(c[i] + f * (c[i + 1] - c[i]) - values[m]) / abs(values[m])
                                     for m, c in columns.items()))
    return best


# ---- the atlas's periodic attractors the continuation does not carry ----

def atlas_orbits_off(res: ContinuationResult) -> pd.DataFrame:
    """The atlas's periodic attractor rows on no stable continued orbit of their period (ODTE1 and Kv1 within 1 %
    of one interpolated along a branch; the atlas gives each orbit its shortest period), phase copies as one row,
    each with the nearest continued orbit of that period within 0.006 in omega_h (any stability), how far off."""
    table = pd.read_csv(ATLAS / "attractors.csv")
    periodic = table[table.kind == "periodic"]
    rows = []
    for r in periodic.itertuples():
        values = {"odte1_um": r.odte1_um, "kv1": r.kv1}
        if _nearest_stable(res, r.omega_h, values, int(r.period_multiple), same_period=True) <= 0.01:
            continue
        best = (np.inf, None, None)
        for b in res.branches:
            if b.multiple != int(r.period_multiple):
                continue
            o1, k1 = b.column("odte1_um"), b.column("kv1")
            for i in np.flatnonzero(np.abs(b.lam - r.omega_h) <= ATLAS_MATCH_LAM):
                d = max(abs(o1[i] - r.odte1_um) / r.odte1_um, abs(k1[i] - r.kv1) / r.kv1)
                if d < best[0]:
                    best = (d, b, b.points[i])
        d, b, pt = best
        rows.append({"omega_h": r.omega_h, "period_multiple": int(r.period_multiple), "odte1_um": r.odte1_um,
                     "kv1": r.kv1, "copies": int(r.copies), "basin": r.response_basin_fraction,
                     "nearest_branch": None if b is None else b.index, "nearest_rel_difference": d,
                     "nearest_stable": None if pt is None else pt.stable,
                     "nearest_max_multiplier": None if pt is None else pt.max_multiplier})
    off = pd.DataFrame(rows)
    note("cont_atlas_periodic_rows_on_a_stable_orbit", (len(periodic) - len(off), len(periodic)))
    if len(off):  # phase copies (the same metrics at one omega_h) once
        off = off.assign(_odte=off.odte1_um.round(4)).drop_duplicates(["omega_h", "period_multiple", "_odte"])
        off = off.drop(columns="_odte").reset_index(drop=True)
    return off


def _off_lines(off: pd.DataFrame) -> list[str]:
    lines = ["| omega_h | period | ODTE1 (um) / Kv1 | copies | basin (copies summed) | nearest continued orbit of "
             "its period (within 0.006 in omega_h) |", "|---|---|---|---|---|---|"]
    for r in off.to_dict("records"):
        if r["nearest_branch"] is None or not np.isfinite(r["nearest_rel_difference"]):
            near = "none"
        else:
            near = (f"branch {int(r['nearest_branch'])}, {100 * r['nearest_rel_difference']:.3g} % off, "
                    + ("stable" if r["nearest_stable"] else f"unstable (largest multiplier "
                                                            f"{r['nearest_max_multiplier']:.3g})"))
        lines.append(f"| {r['omega_h']:.2f} | {r['period_multiple']} | {r['odte1_um']:.3g} / {r['kv1']:.3g} | "
                     f"{r['copies']} | {r['basin']:.2f} | {near} |")
    return lines


# ---- figures ----

def figures(res: ContinuationResult, up: pd.DataFrame, down: pd.DataFrame) -> None:
    """The response (ODTE1, ODTE2, details below resonance and of the isola), the multipliers."""
    sw = [_AsSweep(up, "up"), _AsSweep(down, "down")]
    fig = plot_response(res, "odte1_um", sweeps=sw,
                        title="Continuation, pair 12 ODTE: stable solid, unstable dashed; sweeps: up dots, down +")
    savefig(fig, "continuation_odte1.png")
    fig = plot_response(res, "odte2_um", sweeps=sw, title="Continuation, pair 34 ODTE: stable solid, unstable dashed")
    savefig(fig, "continuation_odte2.png")
    for metric, lo, hi, floor, stem in (  # y limits from the values above floor (the isola: its large orbits)
        ("odte2_um", 0.55, 1.26, 0.0, "continuation_detail_odte2.png"),
        ("kv1", 0.78, 1.26, 0.0, "continuation_detail_kv1.png"),
        ("odte1_um", 1.775, 1.835, 11.0, "continuation_detail_isola_1.8.png"),
        ("odte1_um", 1.935, 1.99, 9.0, "continuation_detail_isola_1.96.png"),
    ):
        fig = plot_response(res, metric, sweeps=sw,
                            title=f"Continuation detail {lo} <= omega_h <= {hi}: {plotting.METRIC_LABELS[metric]}")
        ax = fig.axes[0]
        ax.set_xlim(lo, hi)
        vals = [b.column(metric)[(b.lam >= lo) & (b.lam <= hi)] for b in res.branches]
        vals = np.concatenate([v[np.isfinite(v) & (v > floor)] for v in vals if len(v)])
        pad = 0.05 * (vals.max() - vals.min())
        ax.set_ylim(vals.min() - pad, vals.max() + pad)
        savefig(fig, stem)
    savefig(plot_multipliers(res), "continuation_multipliers.png")


class _AsSweep:
    """A sweep table that answers ``column(name)`` and ``direction`` like a SweepResult (for plot_response)."""

    def __init__(self, df: pd.DataFrame, direction: str):
        self.df, self.direction = df, direction

    def column(self, name: str) -> np.ndarray:
        return self.df[name].to_numpy()
