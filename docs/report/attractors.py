"""Section 5: the attractor atlas over omega_h 1.10-2.06 (families, danger band, the non-periodic parts, the
parameter plane over the driving torque), and the continuation's stable branches with where a start from rest
lands.

The atlas and the plane resume from their checkpoints in docs/data/atlas/ and docs/data/attractor_plane/
(every finished point is kept there), so a rerun only repeats the continuation that names the transitions.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from twospeed import plotting, sweep
from twospeed.analysis.atlas import attractor_atlas, attractor_plane_of, omega_h_grid
from twospeed.analysis.attractors import AtlasResult, AttractorSettings
from twospeed.analysis.continuation import ContinuationResult
from twospeed.cosim.scenario import load_scenario
from twospeed.plotting import atlas as atlas_figures

from .common import DATA, ROOT, P, log, note, savefig, significant, write_block, write_table

ATLAS = DATA / "atlas"
PLANE = DATA / "attractor_plane"
PLANE_SCENARIO = ROOT / "scenarios" / "attractor_plane_torque.toml"
ATLAS_GRID = (1.10, 2.06, 0.01)
"""omega_h start, stop, step of the atlas (issue 19's range)."""
ATLAS_STATES = 64
WORKERS = 2
BRANCHES_BEGIN = "<!-- stable branches: written by docs/make_report.py (section claims) -->"
BRANCHES_END = "<!-- end of stable branches -->"
FAMILIES_BEGIN = "<!-- attractor families: written by docs/make_report.py (section attractors) -->"
FAMILIES_END = "<!-- end of attractor families -->"
BAND_BEGIN = "<!-- danger band: written by docs/make_report.py (section attractors) -->"
BAND_END = "<!-- end of danger band -->"
CLOUDS_BEGIN = "<!-- non-periodic attractors: written by docs/make_report.py (section attractors) -->"
CLOUDS_END = "<!-- end of non-periodic attractors -->"
PLANE_BEGIN = "<!-- parameter plane: written by docs/make_report.py (section attractors) -->"
PLANE_END = "<!-- end of parameter plane -->"


def run() -> None:
    """The atlas (resumed from docs/data/atlas/), its tables in validation.md and figures, then the plane."""
    atlas = standard_atlas()
    families_block(atlas)
    danger_block(atlas)
    clouds_block(atlas)
    heading = f"Attractor atlas, standard set, {ATLAS_STATES} box states per omega_h"
    for metric in ("kv1", "kv2"):
        title = f"{heading}: {plotting.METRIC_LABELS[metric]}\ncolour: kind; marker area: basin fraction"
        savefig(atlas_figures.plot_atlas(atlas, metric, title=title), f"atlas_{metric}.png")
    savefig(atlas_figures.plot_design_chart(atlas), "atlas_design_chart.png")
    plane_section()


def standard_atlas() -> AtlasResult:
    """The standard set's atlas over ATLAS_GRID (resumed from its checkpoint), written to docs/data/atlas/."""
    points = omega_h_grid(*ATLAS_GRID)
    log(f"attractor atlas at {len(points)} omega_h, {ATLAS_STATES} box states each (resumes from {ATLAS})")
    result = attractor_atlas(P, points, settings=AttractorSettings(states=ATLAS_STATES), workers=WORKERS,
                             checkpoint=ATLAS, progress=True)
    result.write(ATLAS)
    meta = result.metadata
    note("atlas_points", len(points))
    note("atlas_points_resumed", meta["points_resumed"])
    note("atlas_points_cpu_s", round(sum(meta["point_wall_time_s"].values()), 1))
    note("atlas_rows_by_kind", result.table.kind.value_counts().to_dict())
    note("atlas_families", len(result.families))
    return result


def _range(lo: float, hi: float) -> str:
    return f"{lo:.2f}" if lo == hi else f"{lo:.2f}-{hi:.2f}"


def _spread(values: pd.Series, fmt: str) -> str:
    """'low-high' of values in fmt, one value when they are all equal."""
    lo, hi = format(values.min(), fmt), format(values.max(), fmt)
    return lo if lo == hi else f"{lo} to {hi}" if lo.startswith("-") or hi.startswith("-") else f"{lo}-{hi}"


def _transition(kind: str, at: float, events: str, end: str) -> str:
    text = f"{end} of the range" if kind == "range_end" else f"{kind.replace('_', ' ')} at {at:.5g}"
    return text + (f"; events: {events}" if isinstance(events, str) and events else "")


def families_block(atlas: AtlasResult) -> None:
    """Every family: kind, extent, birth and death, copies, basin, worst loads."""
    table = atlas.table
    lines = ["| family | kind | omega_h | born (how, where) | dies (how, where) | copies | largest basin | "
             "largest Kv1 / Kv2 | largest ODTE1 (um) |", "|---|---|---|---|---|---|---|---|---|"]
    for f in atlas.families:
        rows = table[table.family == f.family]
        kind = f"periodic-{f.period_multiple}" if f.kind == "periodic" else f.kind
        lines.append(f"| {f.family} | {kind} | {_range(f.start, f.stop)} | "
                     f"{_transition(f.birth, f.birth_at, f.birth_events, 'start')} | "
                     f"{_transition(f.death, f.death_at, f.death_events, 'end')} | {f.copies} | "
                     f"{f.max_basin_fraction:.2f} | {f.max_kv1:.3f} / {f.max_kv2:.3f} | {rows.odte1_um.max():.3g} |")
        note(f"atlas_family[{f.family}]", (kind, f.start, f.stop, f.birth, significant(f.birth_at, 5), f.death,
                                           significant(f.death_at, 5), f.copies, significant(f.max_basin_fraction),
                                           significant(f.max_kv1, 4), significant(f.max_kv2, 4)))
    write_block(FAMILIES_BEGIN, FAMILIES_END, lines)
    copies = table[table.copies > 1]
    note("atlas_copies_max", int(table.copies.max()))
    note("atlas_copy_rows", len(copies))
    spread = copies.groupby(["omega_h", "copy_of"]).agg(kv1=("kv1", lambda x: x.max() / x.min() - 1),
                                                       kv2=("kv2", lambda x: x.max() / x.min() - 1))
    note("atlas_copies_kv1_spread_max", significant(float(spread.kv1.max()), 2))
    note("atlas_copies_kv2_spread_max", significant(float(spread.kv2.max()), 2))


def danger_block(atlas: AtlasResult) -> None:
    """The danger band: its edges and, per metric, the worst attainable value against the main branch's."""
    chart = atlas.chart
    lines = ["| band (grid points) | metric | worst attainable (at omega_h) | main branch there | main branch's "
             "largest in the band |", "|---|---|---|---|---|"]
    for b in atlas.bands:
        part = chart[(chart.omega_h >= b.omega_h_low - 1e-9) & (chart.omega_h <= b.omega_h_high + 1e-9)]
        for m, name in (("kv1", "Kv1"), ("kv2", "Kv2"), ("odte1_um", "ODTE1 (um)"), ("odte2_um", "ODTE2 (um)"),
                        ("osc_windup_mrad", "oscillating windup (mrad)")):
            k = part[f"worst_{m}"].idxmax()
            lines.append(f"| {b.omega_h_low:.2f}-{b.omega_h_high:.2f} ({b.points}) | {name} | "
                         f"{chart.loc[k, f'worst_{m}']:.4g} ({chart.loc[k, 'omega_h']:.2f}) | "
                         f"{chart.loc[k, f'main_{m}']:.4g} | {part[f'main_{m}'].max():.4g} |")
            note(f"danger[{b.omega_h_low:.2f}-{b.omega_h_high:.2f}].{m}",
                 (significant(chart.loc[k, f"worst_{m}"], 4), float(chart.loc[k, "omega_h"]),
                  significant(chart.loc[k, f"main_{m}"], 4), significant(part[f"main_{m}"].max(), 4)))
    write_block(BAND_BEGIN, BAND_END, lines)
    danger = chart[chart.danger]
    ratio = danger.worst_kv1 / danger.main_kv1
    note("danger_kv1_ratio_min_max", (significant(ratio.min()), significant(ratio.max())))
    note("danger_points", (len(danger), len(chart)))
    main_basin = _main_basin(atlas)
    for lo, hi in ((1.10, 1.245), (1.245, 1.775), (1.775, 1.795), (1.795, 2.045)):
        part = main_basin[(main_basin.omega_h >= lo) & (main_basin.omega_h < hi)].basin
        note(f"main_branch_basin[{lo:.3g}-{hi:.3g}]", (significant(part.min(), 2), significant(part.max(), 2)))


def _main_basin(atlas: AtlasResult) -> pd.DataFrame:
    """The main branch's (the up sweep's attractor's) share of the box per omega_h, its copies summed."""
    table = atlas.table
    rows = table[table.reached_from.fillna("").str.split(";").apply(lambda o: "sweep_up" in o)]
    return pd.DataFrame({"omega_h": rows.omega_h, "basin": rows.response_basin_fraction})


def clouds_block(atlas: AtlasResult) -> None:
    """The chaotic, quasi-periodic and unresolved attractors: where, how large a basin, the exponent, loads."""
    table = atlas.table
    lines = ["| kind | family | omega_h | copies | basin (summed copies) | largest Lyapunov exponent (1/s) | Kv1 | "
             "ODTE1 (um) | Kv2 |", "|---|---|---|---|---|---|---|---|---|"]
    clouds = table[(table.kind != "periodic") & (table.copy_of == table.attractor)]
    for (kind, fam), rows in clouds.groupby(["kind", "family"]):
        fam_text = "-" if fam < 0 else str(int(fam))
        lines.append(f"| {kind} | {fam_text} | {_range(rows.omega_h.min(), rows.omega_h.max())} | "
                     f"{int(rows.copies.max())} | {_spread(rows.response_basin_fraction, '.2f')} | "
                     f"{_spread(rows.lyapunov_per_s, '.3g')} | {_spread(rows.kv1, '.3f')} | "
                     f"{_spread(rows.odte1_um, '.3g')} | {_spread(rows.kv2, '.3f')} |")
    write_block(CLOUDS_BEGIN, CLOUDS_END, lines)
    unresolved = table[table.kind == "unresolved"]
    note("atlas_unresolved", [(float(r.omega_h), significant(r.basin_fraction, 2), r.reason)
                              for r in unresolved.itertuples()])


def plane_section() -> None:
    """The plane over omega_h x the driving torque (scenarios/attractor_plane_torque.toml, resumed from
    docs/data/attractor_plane/): its danger region per torque and the map of the worst Kv1."""
    scenario = load_scenario(PLANE_SCENARIO)
    log(f"parameter plane {PLANE_SCENARIO.name} (resumes from {PLANE})")
    plane = attractor_plane_of(scenario.params, scenario.section("attractor_plane"), checkpoint=PLANE,
                               workers=WORKERS, progress=True)
    plane.write(PLANE)
    note("plane_points", len(plane.chart))
    lines = ["| T_D (N m) | danger region: omega_h grid points (of the 0.02 grid) | worst Kv1 (at omega_h) | main "
             "branch there | worst Kv2 | worst ODTE1 (um) |", "|---|---|---|---|---|---|"]
    for value, atlas in plane.atlases.items():
        chart = atlas.chart
        ranges = ", ".join(_range(b.omega_h_low, b.omega_h_high) for b in atlas.bands) or "none"
        danger = chart[chart.danger]
        if len(danger):
            k = danger.worst_kv1.idxmax()
            lines.append(f"| {value:g} | {ranges} ({len(danger)} of {len(chart)}) | {danger.worst_kv1.max():.3f} "
                         f"({chart.loc[k, 'omega_h']:.2f}) | {chart.loc[k, 'main_kv1']:.3f} | "
                         f"{danger.worst_kv2.max():.3f} | {danger.worst_odte1_um.max():.3g} |")
        else:
            lines.append(f"| {value:g} | none | - | - | - | - |")
        note(f"plane[{value:g}]", (ranges, len(danger), significant(chart.worst_kv1.max(), 4)))
    write_block(PLANE_BEGIN, PLANE_END, lines)
    for metric in ("kv1", "kv2"):
        title = (f"Parameter plane, standard set over omega_h x the driving torque ({ATLAS_STATES} box states per "
                 f"point):\nworst attainable {plotting.METRIC_LABELS[metric]}; hatched: the danger region")
        savefig(atlas_figures.plot_plane(plane, metric, title=title), f"atlas_plane_{metric}.png")


# ---- the continuation's stable branches, where the atlas finds them, and where a start from rest lands ----

def write_stable_branch_block() -> None:
    """The list of stable branches (docs/data/stable_branches.csv, fresh_start_landing.csv) into validation.md."""
    lines = ["| branch | period | stable omega_h ranges | largest Kv1 / ODTE1 (um) on them | the atlas finds it at "
             "(largest basin) | a start from rest lands on it at | how the branch ends |",
             "|---|---|---|---|---|---|---|"]
    stable = pd.read_csv(DATA / "stable_branches.csv", keep_default_na=False)
    fdf = pd.read_csv(DATA / "fresh_start_landing.csv")
    for r in stable.to_dict("records"):
        found = f"{r['found_by_atlas_at']} ({r['atlas_basin_max']})" if r["found_by_atlas_at"] else "-"
        rest = fdf.omega_h[fdf.branch == r["branch"]]
        rest_text = f"{len(rest)} points, {rest.min():.2f}-{rest.max():.2f}" if len(rest) else "-"
        lines.append(f"| {r['branch']} | {r['period_multiple']} | {r['stable_ranges']} | {r['kv1_max_stable']:.3g} / "
                     f"{r['odte1_max_stable_um']:.3g} | {found} | {rest_text} | {r['stop_reason']} |")
    write_block(BRANCHES_BEGIN, BRANCHES_END, lines)


def _match_branch(res, omega_h: float, row, rel_tol: float = 0.01) -> int | None:
    """The continued branch with a stable orbit within 0.006 of omega_h whose ODTE1 and Kv1 match row's."""
    best, found = np.inf, None
    for b in res.branches:
        lam, st = b.lam, b.stable
        o1, k1 = b.column("odte1_um"), b.column("kv1")
        near = np.flatnonzero(st & (np.abs(lam - omega_h) <= 0.006))
        for i in near:
            d = max(abs(o1[i] - row["odte1_um"]) / row["odte1_um"], abs(k1[i] - row["kv1"]) / row["kv1"])
            if d < best:
                best, found = d, b.index
    return found if best <= rel_tol else None


def _grid_ranges(values: np.ndarray, step: float) -> str:
    """Sorted grid values as contiguous ranges: '1.24-1.80, 1.95-2.04'."""
    values = np.sort(np.unique(np.round(values, 6)))
    if not len(values):
        return ""
    breaks = np.flatnonzero(np.diff(values) > 1.5 * step)
    starts, stops = np.r_[0, breaks + 1], np.r_[breaks, len(values) - 1]
    return ", ".join(_range(values[a], values[b]) for a, b in zip(starts, stops))


def attractors_and_landing(res: ContinuationResult) -> None:
    """Which continued branch each periodic attractor of the atlas lies on, where a fresh start from rest lands,
    every stable branch's table."""
    table = pd.read_csv(ATLAS / "attractors.csv")
    periodic = table[table.kind == "periodic"].reset_index(drop=True)
    periodic["branch"] = [_match_branch(res, r.omega_h, r._asdict()) for r in periodic.itertuples()]
    on_branch = periodic.branch.notna()
    note("atlas_periodic_rows_on_a_continued_branch", (int(on_branch.sum()), len(periodic)))
    off = periodic[~on_branch]
    note("atlas_periodic_off_the_continuation", _grid_ranges(off.omega_h.to_numpy(), ATLAS_GRID[2]))
    log("fresh-start sweep: which branch a start from rest lands on")
    fresh = sweep(P, "up", fresh=True)
    landed = [_match_branch(res, r["omega_h"], r) for r in fresh.rows]
    fdf = fresh.to_dataframe()
    fdf["branch"] = landed
    fdf.to_csv(DATA / "fresh_start_landing.csv", index=False, float_format="%.6g")
    counts = pd.Series([-1 if b is None else b for b in landed]).value_counts().to_dict()
    note("landing_counts_by_branch", {int(k): int(v) for k, v in counts.items()})
    fig = plotting.plot_landing(res, fresh, landed, "kv1",
                                title="Start from rest (400 transient periods) at every omega_h: the stable branch "
                                      "it lands on (Kv, pair 1)")
    savefig(fig, "landing_from_rest.png")
    rows = []
    for b in res.branches:
        segs = [b.lam[s] for s in b.stable_segments()]
        if not any(len(x) > 1 for x in segs):  # no stable range (single stable orbits only)
            continue
        found = periodic[periodic.branch == b.index]
        rows.append({"branch": b.index, "period_multiple": b.multiple,
                     "stable_ranges": "; ".join(f"{x.min():.3f}-{x.max():.3f}" for x in segs if len(x) > 1),
                     "kv1_max_stable": float(np.nanmax(np.concatenate([b.column("kv1")[s]
                                                                       for s in b.stable_segments()]))),
                     "odte1_max_stable_um": float(np.nanmax(np.concatenate([b.column("odte1_um")[s]
                                                                            for s in b.stable_segments()]))),
                     "found_by_atlas_at": _grid_ranges(found.omega_h.to_numpy(), ATLAS_GRID[2]),
                     "atlas_basin_max": f"{found.response_basin_fraction.max():.2f}" if len(found) else "",
                     "stop_reason": b.stop_reason})
    write_table(pd.DataFrame(rows), "stable_branches.csv", digits=4)
    for r in rows:
        note(f"stable_branch[{r['branch']}]", {k: r[k] for k in ("period_multiple", "stable_ranges", "kv1_max_stable",
                                                                 "found_by_atlas_at", "atlas_basin_max")})
