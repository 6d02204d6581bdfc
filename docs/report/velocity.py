"""Section 7.5: the velocity (printed) clutch law, whether its metrics converge as the RK4 step is halved."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pandas as pd

from twospeed import SweepSettings, sweep

from .common import XLABEL, P, log, note, plt, savefig, significant, write_table

VELOCITY_CONVERGED_RATIO = 4.0
"""A metric converges with the step when each halving cuts its change by at least this (first order is 2, RK4 16)."""
VELOCITY_SETTLED_DIFF = 1e-4
"""... or when its last change is below this (relative)."""
VELOCITY_RANGE = SweepSettings(omega_h_start=0.5, omega_h_stop=1.5, omega_h_step=0.05)
VELOCITY_REFINEMENTS = (1, 2, 4, 8)
VELOCITY_METRICS = ("overrun", "osc_windup_mrad", "rms_windup_mrad", "odte1_um", "kv1", "odte2_um", "kv2")


def run() -> None:
    """The velocity (printed) clutch law: do its metrics converge as the RK4 step is halved?"""
    log("velocity clutch law: up sweeps 0.5-1.5 at n, 2n, 4n, 8n steps per mesh period")
    pv = P.replace(clutch_law="velocity")
    runs = {}
    for k in VELOCITY_REFINEMENTS:
        runs[k] = sweep(pv, "up", settings=dataclasses.replace(VELOCITY_RANGE, step_refinement=k)).to_dataframe()
        log(f"  {k} n: {runs[k].steps_per_period.iloc[0]} steps per mesh period at omega_h 0.5")
    rows = []
    for metric in VELOCITY_METRICS:
        means = [float(runs[k][metric].mean()) for k in VELOCITY_REFINEMENTS]
        diffs = [float(np.max(np.abs(runs[b][metric] - runs[a][metric]) / np.maximum(np.abs(runs[b][metric]), 1e-12)))
                 for a, b in zip(VELOCITY_REFINEMENTS[:-1], VELOCITY_REFINEMENTS[1:])]
        ratios = [d0 / d1 if d1 > 0 else math.inf for d0, d1 in zip(diffs[:-1], diffs[1:])]
        converged = all(r >= VELOCITY_CONVERGED_RATIO for r in ratios) or diffs[-1] < VELOCITY_SETTLED_DIFF
        rows.append({"metric": metric, **{f"mean_{k}n": m for k, m in zip(VELOCITY_REFINEMENTS, means)},
                     **{f"max_rel_change_{a}n_{b}n": d for a, b, d in zip(VELOCITY_REFINEMENTS[:-1],
                                                                          VELOCITY_REFINEMENTS[1:], diffs)},
                     "halving_ratios": " / ".join(f"{r:.2g}" for r in ratios), "converged": converged})
    table = pd.DataFrame(rows)
    write_table(table, "velocity_law_convergence.csv", digits=5, shown_digits=4)
    for r in rows:
        note(f"velocity[{r['metric']}]", {"means": [significant(r[f'mean_{k}n'], 4) for k in VELOCITY_REFINEMENTS],
                                          "max_rel_changes": [significant(r[c]) for c in r if
                                                              c.startswith("max_rel_change")],
                                          "converged": bool(r["converged"])})
    fig, axes = plt().subplots(1, 2, figsize=(12, 4.4), constrained_layout=True)
    for k, style in zip(VELOCITY_REFINEMENTS, ("-", "--", "-.", ":")):
        axes[0].plot(runs[k].omega_h, runs[k].overrun, style, label=f"{runs[k].steps_per_period.iloc[0]} steps/period")
        axes[1].plot(runs[k].omega_h, runs[k].osc_windup_mrad, style,
                     label=f"{runs[k].steps_per_period.iloc[0]} steps/period")
    axes[0].set_ylabel("clutch overrun fraction (-)")
    axes[1].set_ylabel("oscillating clutch windup, RMS (mrad)")
    for ax in axes:
        ax.set_xlabel(XLABEL)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("clutch_law = 'velocity' (engaged while the windup rate is positive): up sweep at n, 2n, 4n, 8n "
                 "RK4 steps per mesh period")
    savefig(fig, "velocity_law_step_halving.png")
