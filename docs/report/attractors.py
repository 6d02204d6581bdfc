"""Section 5: every coexisting stable orbit (the attractor search), where a start from rest lands, the stable
branches."""

from __future__ import annotations

import numpy as np
import pandas as pd

from twospeed import plotting, sweep
from twospeed.analysis.attractors import AttractorSettings, TransmissionAtlas, atlas_point, default_seed_grid
from twospeed.analysis.continuation import ContinuationResult

from .common import DATA, P, log, note, savefig, write_block, write_table

BRANCHES_BEGIN = "<!-- stable branches: written by docs/make_report.py (section claims) -->"
BRANCHES_END = "<!-- end of stable branches -->"


def write_stable_branch_block() -> None:
    """The list of stable branches (docs/data/stable_branches.csv, fresh_start_landing.csv) into validation.md."""
    lines = ["| branch | period | stable omega_h ranges | largest Kv1 / ODTE1 (um) on them | found by the search at "
             "(basin fraction) | a start from rest lands on it at | how the branch ends |",
             "|---|---|---|---|---|---|---|"]
    stable = pd.read_csv(DATA / "stable_branches.csv", keep_default_na=False)
    fdf = pd.read_csv(DATA / "fresh_start_landing.csv")
    for r in stable.to_dict("records"):
        pairs = zip(str(r["found_by_search_at"]).split(", "), str(r["basin_fraction"]).split(", "))
        found = ", ".join(f"{w} ({b})" for w, b in pairs) if r["found_by_search_at"] else "-"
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


def attractors_and_landing(res: ContinuationResult) -> None:
    """The attractor search over omega_h, the fresh-start sweep's landing branches, every stable branch's table."""
    grid = default_seed_grid(0.1, 2.5)
    settings = AttractorSettings(states=16)
    log(f"attractor atlas at {len(grid)} omega_h: rest + {settings.states} box states each")
    model = TransmissionAtlas(P)
    table = pd.DataFrame([row for w in grid for row in atlas_point(model, w, settings=settings).rows()])
    unresolved = table[table.kind == "unresolved"].groupby("omega_h").basin_fraction.sum()
    table = table[table.kind == "periodic"].reset_index(drop=True)
    table["from_rest"] = table.reached_from.fillna("").str.split(";").apply(lambda o: "rest" in o)
    table["branch"] = [_match_branch(res, r.omega_h, r._asdict()) for r in table.itertuples()]
    table.to_csv(DATA / "attractors.csv", index=False, float_format="%.6g")
    note("attractors_per_omega_h", {float(w): int(n) for w, n in table.groupby("omega_h").size().items()})
    multi = table.groupby("omega_h").size()
    note("attractors_coexisting_omega_h", [float(w) for w in multi[multi > 1].index])
    note("attractors_unresolved_fraction", {float(w): round(float(f), 2) for w, f in unresolved.items() if f > 0})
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
    # every stable branch: its stable omega_h ranges, largest Kv1, basin fraction where the search measured it
    rows = []
    for b in res.branches:
        segs = [b.lam[s] for s in res.stable_segments(b)]
        if not segs:
            continue
        found = table[table.branch == b.index]
        rows.append({"branch": b.index, "period_multiple": b.multiple,
                     "stable_ranges": "; ".join(f"{x.min():.3f}-{x.max():.3f}" for x in segs if len(x) > 1),
                     "kv1_max_stable": float(np.nanmax(np.concatenate([b.column("kv1")[s]
                                                                       for s in res.stable_segments(b)]))),
                     "odte1_max_stable_um": float(np.nanmax(np.concatenate([b.column("odte1_um")[s]
                                                                            for s in res.stable_segments(b)]))),
                     "found_by_search_at": ", ".join(f"{w:g}" for w in found.omega_h),
                     "basin_fraction": ", ".join(f"{f:.2f}" for f in found.basin_fraction),
                     "from_rest_at": ", ".join(f"{w:g}" for w in found.omega_h[found.from_rest.astype(bool)]),
                     "stop_reason": b.stop_reason})
    stable = pd.DataFrame(rows)
    write_table(stable, "stable_branches.csv", digits=4)

    for r in rows:
        note(f"stable_branch[{r['branch']}]", {k: r[k] for k in ("period_multiple", "stable_ranges", "kv1_max_stable",
                                                                 "found_by_search_at", "basin_fraction")})
    for omega_h in (1.3, 1.7):
        at = table[np.isclose(table.omega_h, omega_h)]
        note(f"attractors_at_{omega_h}", [(round(r.odte1_um, 2), round(r.kv1, 3), round(r.basin_fraction, 2),
                                           bool(r.from_rest)) for r in at.itertuples()])
