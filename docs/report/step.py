"""Section 7.4: step-size convergence of the full standard sweeps, periodic and non-periodic points apart."""

from __future__ import annotations

import numpy as np
import pandas as pd

from twospeed import SweepSettings, sweep

from .common import XLABEL, P, log, max_and_median, note_rows, plt, rel, savefig, write_table
from .sweeps import sweep_table


def run() -> None:
    """The full standard sweeps at n and 2n RK4 steps per mesh period, periodic and non-periodic points apart."""
    log("step halving: full standard sweeps, n and 2n steps per mesh period")
    rows = []
    cols = ["rms_dte1_um", "odte1_um", "kv1", "rms_windup_mrad", "osc_windup_mrad", "kv2"]
    fig, ax = plt().subplots(figsize=(10, 4.8), constrained_layout=True)
    for direction in ("up", "down"):
        a = sweep_table(P, direction)
        b = sweep(P, direction, settings=SweepSettings(step_refinement=2)).to_dataframe()
        periodic = (a.period_multiple > 0).to_numpy()
        for c in cols:
            r_ = rel(b[c], a[c])
            rows.append(
                {
                    "direction": direction,
                    "metric": c,
                    **max_and_median(r_, periodic, "periodic"),
                    **max_and_median(r_, ~periodic, "nonperiodic"),
                    "periodic_points": int(periodic.sum()),
                }
            )
        worst = np.max(np.column_stack([rel(b[c], a[c]) for c in cols[:4]]), axis=1)
        ax.semilogy(
            a.omega_h[periodic],
            worst[periodic] + 1e-16,
            "o" if direction == "up" else "s",
            ms=3,
            mfc="none",
            color="C0",
            label=f"{direction}: periodic points",
        )
        ax.semilogy(
            a.omega_h[~periodic],
            worst[~periodic] + 1e-16,
            "x" if direction == "up" else "+",
            ms=4,
            color="C3",
            label=f"{direction}: not periodic",
        )
    tab = pd.DataFrame(rows)
    write_table(tab, "step_halving.csv", digits=6, shown_digits=3)
    note_rows(tab, "step_{direction}_{metric}",
              rounded=("max_periodic", "median_periodic", "max_nonperiodic", "median_nonperiodic"))
    ax.axhline(5e-3, color="k", lw=0.8, label="0.5 % (docs/model.md)")
    ax.set_xlabel(XLABEL)
    ax.set_ylabel("largest rel. change of RMS DTE1, ODTE1, Kv1, RMS windup")
    ax.set_title("Step halving (n -> 2n steps per mesh period), full standard sweeps")
    ax.grid(True, alpha=0.3, which="both")
    ax.legend(fontsize=7, ncol=3)
    savefig(fig, "step_halving.png")
