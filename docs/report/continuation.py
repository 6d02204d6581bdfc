"""Section 5: periodic-orbit continuation against the sweeps (jumps, bifurcations, branches)."""

from __future__ import annotations

import numpy as np
import pandas as pd

from twospeed import plotting
from twospeed.analysis.frequency_response import continue_response
from twospeed.analysis.protocol import SweepSettings
from twospeed.plotting import plot_multipliers, plot_response

from .attractors import attractors_and_landing
from .common import DATA, P, log, note, savefig, significant, write_table
from .sweeps import jumps, standard_sweeps


def run() -> None:
    """Continuation over 0.1-2.5, its bifurcations against the sweeps' jumps, stable branches against sweep points."""
    log("continuation 0.1 <= omega_h <= 2.5 (warm-up first, then timed)")
    continue_response(P, omega_h_start=0.8, omega_h_stop=0.82, seed_from_sweeps=False)
    res = continue_response(P, omega_h_start=0.1, omega_h_stop=2.5, grid=SweepSettings(), seed_from_sweeps=True)
    note("cont_wall_s", round(res.wall_time_s, 1))
    note("cont_evaluations", res.evaluations)
    res.to_csv(DATA / "continuation.csv")
    br = []
    for b in res.branches:
        br.append(
            {
                "branch": b.index,
                "multiple": b.multiple,
                "orbits": len(b.points),
                "omega_h_min": b.lam.min(),
                "omega_h_max": b.lam.max(),
                "stable_orbits": int(b.stable.sum()),
                "parent": b.parent,
                "stop_reason": b.stop_reason,
            }
        )
    brt = pd.DataFrame(br)
    write_table(brt, "continuation_branches.csv", digits=6)
    bt = res.bifurcation_table()
    cols = [
        "kind",
        "branch",
        "omega_h",
        "critical_multiplier_re",
        "critical_multiplier_im",
        "critical_multiplier_abs",
        "odte1_um",
        "odte2_um",
        "kv1",
        "child_branch",
        "changes_stability",
    ]
    print(bt[cols].to_string(index=False, float_format=lambda x: f"{x:.5g}"))
    note("cont_branches", len(res.branches))
    note("cont_bifurcations", len(res.bifurcations))
    note("cont_bif_kinds", bt.kind.value_counts().to_dict())
    solid = bt[(bt.omega_h >= 0.72)]
    note(
        "cont_bif_above_0_72",
        [
            (
                r.kind,
                round(r.omega_h, 4),
                r.branch,
                round(abs(complex(r.critical_multiplier_re, r.critical_multiplier_im)), 3),
            )
            for r in solid.itertuples()
        ],
    )
    low = bt[bt.omega_h < 0.72]
    note("cont_bif_below_0_72", len(low))
    note("cont_bif_below_0_72_near_zero_multiplier", int((low.critical_multiplier_abs < 0.2).sum()))
    note("cont_stop_reasons", brt.stop_reason.value_counts().to_dict())

    up, down = standard_sweeps()
    # jumps of the sweeps vs bifurcations; a candidate step whose two points lie on one stable segment of a
    # continued branch is a steep part of the curve (the superharmonic wiggles below 0.25), not a jump
    segments = _stable_segments(res)
    for name, df in (("up", up), ("down", down)):
        out, steep = [], []
        rows = df.set_index("omega_h")
        for a, b, _metric, _change in jumps(df):
            if _joined(segments, rows.loc[a], rows.loc[b]):
                steep.append((a, b))
                continue
            mid = 0.5 * (a + b)
            seen = bt[bt.changes_stability]  # what a sweep can meet
            dist = np.abs(seen.omega_h.to_numpy() - mid)
            k = int(np.argmin(dist))
            out.append((a, b, seen.kind.iloc[k], round(float(seen.omega_h.iloc[k]), 4), round(float(dist[k]), 4)))
        note(f"cont_{name}_jumps_nearest_bifurcation", out)
        note(f"cont_{name}_jump_candidates_on_one_stable_segment", steep)
    # stable branches against periodic sweep points
    for name, df in (("up", up), ("down", down)):
        errs = []
        for _, row in df[df.period_multiple > 0].iterrows():
            best = np.inf
            for b in res.branches:
                if row.period_multiple % b.multiple:  # a period-1 orbit also repeats after 2 and 4 periods
                    continue
                lam, val, st = b.lam, b.column("odte1_um"), b.stable
                for i in range(len(lam) - 1):
                    if st[i] and st[i + 1] and min(lam[i], lam[i + 1]) <= row.omega_h <= max(lam[i], lam[i + 1]):
                        f = 0.0 if lam[i + 1] == lam[i] else (row.omega_h - lam[i]) / (lam[i + 1] - lam[i])
                        v = val[i] + f * (val[i + 1] - val[i])
                        best = min(best, abs(v - row.odte1_um) / row.odte1_um)
            errs.append(best)
        errs = np.array(errs)
        labels = df[df.period_multiple > 0].period_multiple.to_numpy()
        on1 = [
            (float(w), int(k))
            for w, k, e in zip(df[df.period_multiple > 0].omega_h, labels, errs)
            if k > 1 and e < 0.01
        ]
        note(f"cont_{name}_sweep_label_2_or_4_but_on_period1_branch", len([1 for w, k in on1 if _on_p1(res, w)]))
        note(f"cont_{name}_periodic_points_on_stable_branch_1pct", (int((errs < 0.01).sum()), len(errs)))
        note(f"cont_{name}_periodic_points_median_rel", significant(np.median(errs[np.isfinite(errs)])))
    sw = [_AsSweep(up, "up"), _AsSweep(down, "down")]
    fig = plot_response(
        res,
        "odte1_um",
        sweeps=sw,
        title="Continuation, pair 12 ODTE: stable solid, unstable dashed; sweeps: up dots, down +",
    )
    savefig(fig, "continuation_odte1.png")
    fig = plot_response(res, "odte2_um", sweeps=sw, title="Continuation, pair 34 ODTE: stable solid, unstable dashed")
    savefig(fig, "continuation_odte2.png")
    for metric, lo, hi, stem in (
        ("odte2_um", 0.55, 1.26, "continuation_detail_odte2.png"),
        ("kv1", 0.78, 1.26, "continuation_detail_kv1.png"),
    ):
        fig = plot_response(
            res,
            metric,
            sweeps=sw,
            title=f"Continuation detail {lo} <= omega_h <= {hi}: {plotting.METRIC_LABELS[metric]}",
        )
        ax = fig.axes[0]
        ax.set_xlim(lo, hi)
        vals = [b.column(metric)[(b.lam >= lo) & (b.lam <= hi)] for b in res.branches]
        vals = np.concatenate([v[np.isfinite(v)] for v in vals if len(v)])
        ax.set_ylim(0.95 * vals.min(), 1.05 * vals.max())
        savefig(fig, stem)
    fig = plot_multipliers(res)
    savefig(fig, "continuation_multipliers.png")
    attractors_and_landing(res)


def _stable_segments(res) -> list[pd.DataFrame]:
    """The stable runs of every branch (``Branch.stable_segments``), split where omega_h turns
    (a non-smooth fold can pass without a change of stability), sorted by omega_h."""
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


def _on_p1(res, omega_h: float) -> bool:
    """Whether a stable period-1 branch passes omega_h (used to tell mislabelled sweep points)."""
    return any(
        b.multiple == 1
        and any(
            min(a.lam, c.lam) <= omega_h <= max(a.lam, c.lam) and a.stable and c.stable
            for a, c in zip(b.points[:-1], b.points[1:])
        )
        for b in res.branches
    )


class _AsSweep:
    """A sweep table that answers ``column(name)`` and ``direction`` like a SweepResult (for plot_response)."""

    def __init__(self, df: pd.DataFrame, direction: str):
        self.df, self.direction = df, direction

    def column(self, name: str) -> np.ndarray:
        return self.df[name].to_numpy()
