"""Section 7.2: the 50-period record window and the up/down agreement on one branch."""

from __future__ import annotations

import numpy as np
import pandas as pd

from twospeed import SweepSettings

from .common import XLABEL, P, log, note_rows, plt, rel, savefig, write_table
from .sweeps import sweep_table


def run() -> None:
    """Up against down on the same period-1 branch, with the protocol's 50 recorded periods and with 48."""
    log("record window: up vs down on the same branch, 50 (the protocol) and 48 (= 3 x 16) recorded periods")
    res = {}
    for rp in (50, 48):
        s = SweepSettings(record_periods=rp)
        res[rp] = (sweep_table(P, "up", s if rp != 50 else None), sweep_table(P, "down", s if rp != 50 else None))
    rows = []
    fig, ax = plt().subplots(figsize=(10, 4.8), constrained_layout=True)
    for rp, (u, d) in res.items():
        m = u.merge(d, on="omega_h", suffixes=("_u", "_d"))
        # same branch: both sweep end states period-1 and both meshes' ODTE within 2 %
        same = (
            (m.period_multiple_u == 1)
            & (m.period_multiple_d == 1)
            & (rel(m.odte1_um_u, m.odte1_um_d) < 0.02)
            & (rel(m.odte2_um_u, m.odte2_um_d) < 0.02)
        )
        for metric in ("kv1", "odte1_um", "rms_dte1_um", "kv2", "odte2_um", "osc_windup_mrad"):
            r_ = rel(m[f"{metric}_u"][same], m[f"{metric}_d"][same])
            rows.append(
                {
                    "record_periods": rp,
                    "metric": metric,
                    "points_same_branch": int(same.sum()),
                    "max_rel": r_.max(),
                    "p90_rel": np.quantile(r_, 0.9),
                    "median_rel": np.median(r_),
                    "points_over_1e_4": int((r_ > 1e-4).sum()),
                }
            )
        for metric, mk in (("kv1", "o"), ("odte2_um", "x")):
            ax.semilogy(
                m.omega_h[same],
                rel(m[f"{metric}_u"][same], m[f"{metric}_d"][same]) + 1e-16,
                mk,
                ms=3,
                label=f"{metric}, record {rp} periods",
            )
    tab = pd.DataFrame(rows)
    write_table(tab, "record_window.csv", digits=6, shown_digits=3)
    note_rows(tab, "updown_record{record_periods}_{metric}", rounded=("max_rel", "p90_rel", "median_rel"),
              counts=("points_over_1e_4", "points_same_branch"))
    ax.axhline(1e-4, color="k", lw=0.8)
    ax.set_xlabel(XLABEL)
    ax.set_ylabel("|up - down| / down (-)")
    ax.set_title("Up vs down sweep at points where both are period-1 on the same branch")
    ax.grid(True, alpha=0.3, which="both")
    ax.legend(fontsize=7, ncol=2)
    savefig(fig, "record_window.png")
