"""Section 7.1: the clutch mode does not settle in the protocol's 100 transient periods."""

from __future__ import annotations

import math
import time

import numpy as np
import pandas as pd

from twospeed import SweepSettings, modes, sweep

from .common import DATA, OMEGA_N, XLABEL, P, log, note, plt, rel, savefig, write_table
from .sweeps import standard_sweeps


def run() -> None:
    """Up sweeps with 100, 1000 and 20000 transient periods per point against each other; the clutch mode's decay."""
    log("transient length: up sweeps with 100, 1000, 20000 transient periods per point")
    out = {}
    for tp in (100, 1000, 20000):
        s = SweepSettings(transient_periods=tp, first_transient_periods=max(400, tp))
        t = time.perf_counter()
        out[tp] = sweep(P, "up", settings=s).to_dataframe()
        log(f"  transient {tp}: {time.perf_counter() - t:.1f} s")
    ref = out[20000]
    up = standard_sweeps()[0]
    periodic = (up.period_multiple > 0).to_numpy()
    rows = []
    for tp in (100, 1000):
        for metric in ("osc_windup_mrad", "rms_windup_mrad", "kv1", "odte1_um", "rms_dte1_um", "kv2", "odte2_um"):
            r_ = rel(out[tp][metric], ref[metric])
            rows.append(
                {
                    "transient_periods": tp,
                    "metric": metric,
                    "max_rel": r_.max(),
                    "median_rel": np.median(r_),
                    "max_rel_periodic": r_[periodic].max() if periodic.any() else np.nan,
                    "points_over_1pct": int((r_ > 0.01).sum()),
                    "omega_h_at_max": float(ref.omega_h[np.argmax(r_)]),
                }
            )
    tab = pd.DataFrame(rows)
    write_table(tab, "transient_length.csv", digits=6, shown_digits=4)
    for _, r in tab.iterrows():
        note(
            f"transient_{r.transient_periods}_{r.metric}",
            (round(r.max_rel, 4), round(r.median_rel, 5), int(r.points_over_1pct), r.omega_h_at_max),
        )
    both = pd.DataFrame(
        {
            "omega_h": ref.omega_h,
            **{f"osc_windup_T{tp}": out[tp].osc_windup_mrad for tp in out},
            **{f"kv1_T{tp}": out[tp].kv1 for tp in out},
            **{f"odte1_T{tp}": out[tp].odte1_um for tp in out},
        }
    )
    both.to_csv(DATA / "transient_length_points.csv", index=False, float_format="%.8g")
    # the clutch mode: decay time in mesh periods
    m1 = modes(P).modes[0]
    sigma = m1.damping_ratio * m1.omega_rad_s
    note("clutch_mode_decay_rate_per_s", round(sigma, 3))
    note("clutch_mode_decay_in_100_periods_at_1_0", round(math.exp(-sigma * 100 * 2 * math.pi / OMEGA_N), 4))
    note("clutch_mode_decay_in_100_periods_at_0_1", round(math.exp(-sigma * 100 * 2 * math.pi / (0.1 * OMEGA_N)), 4))

    fig, axes = plt().subplots(3, 1, figsize=(10, 10), sharex=True, constrained_layout=True)
    for tp, st in ((100, "-"), (1000, "--"), (20000, ":")):
        axes[0].semilogy(ref.omega_h, out[tp].osc_windup_mrad, st, lw=1.2, label=f"{tp} transient periods per point")
    axes[0].set_ylabel("oscillating windup (mrad)")
    axes[0].legend(fontsize=8)
    for tp, c in ((100, "C0"), (1000, "C1")):
        axes[1].semilogy(
            ref.omega_h,
            rel(out[tp].osc_windup_mrad, ref.osc_windup_mrad) + 1e-12,
            ".",
            ms=3,
            color=c,
            label=f"osc. windup, {tp} vs 20000",
        )
        axes[2].semilogy(
            ref.omega_h, rel(out[tp].kv1, ref.kv1) + 1e-12, ".", ms=3, color=c, label=f"Kv1, {tp} vs 20000"
        )
        axes[2].semilogy(
            ref.omega_h, rel(out[tp].odte1_um, ref.odte1_um) + 1e-12, "x", ms=3, color=c, label=f"ODTE1, {tp} vs 20000"
        )
    axes[1].set_ylabel("relative difference (-)")
    axes[2].set_ylabel("relative difference (-)")
    axes[1].set_ylim(1e-8, 10)
    axes[2].set_ylim(1e-10, 10)
    for ax in axes:
        ax.grid(True, alpha=0.3, which="both")
    axes[1].legend(fontsize=8)
    axes[2].legend(fontsize=8, ncol=2)
    axes[2].set_xlabel(XLABEL)
    fig.suptitle("Transient per point: the protocol's 100 mesh periods against 1000 and 20000 (standard up sweep)")
    savefig(fig, "transient_length.png")
