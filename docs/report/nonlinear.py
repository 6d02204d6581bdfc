"""Section 4: periods, Poincare sections, Lyapunov exponents (bifurcation diagrams and phase portraits)."""

from __future__ import annotations

import numpy as np

from twospeed.analysis.nonlinear import bifurcation_diagram, poincare_section, time_history
from twospeed.plotting import plot_bifurcation, plot_phase_portrait

from .common import DATA, P, log, note, plt, savefig
from .sweeps import sweep_table


def run() -> None:
    """Bifurcation diagrams (up and down), the chaotic section's two bands and phase portraits of picked points."""
    res = {}
    for direction in ("up", "down"):
        log(f"bifurcation diagram ({direction}): classification + Lyapunov exponent of every sweep point (~60-90 s)")
        r = bifurcation_diagram(P, direction, progress=True)
        res[direction] = r
        r.to_csv(DATA / f"bifurcation_{direction}.csv", sections=None)
        sec = r.sections_dataframe("common")  # compact: the plotted coordinate only
        keep = [c for c in sec.columns if c in ("omega_h", "dte1_m", "dte1_um")]
        sec[keep].to_csv(DATA / f"bifurcation_{direction}_sections.csv", index=False, float_format="%.7g")
        note(f"bif_{direction}_wall_s", round(r.wall_time_s, 1))
        note(f"bif_{direction}_counts", r.counts())
        note(f"bif_{direction}_ranges", [(lab, a, b, n) for lab, a, b, n in r.ranges()])
        df = r.to_dataframe()
        ch = df[df.kind == "chaotic"]
        if len(ch):
            note(f"bif_{direction}_chaotic_omega_h", [float(x) for x in ch.omega_h])
            note(
                f"bif_{direction}_chaotic_lyapunov_range",
                (round(ch.lyapunov_per_s.min(), 1), round(ch.lyapunov_per_s.max(), 1)),
            )
            note(
                f"bif_{direction}_chaotic_lyap_per_mesh_period",
                (round(ch.lyapunov_per_mesh_period.min(), 3), round(ch.lyapunov_per_mesh_period.max(), 3)),
            )
        # compare with what the sweep alone suggests (sweep end state not periodic)
        sw = sweep_table(P, direction)
        m = df.merge(sw[["omega_h", "period_multiple"]], on="omega_h")
        nonper = m.period_multiple == 0
        note(f"bif_{direction}_sweep_nonperiodic_points", int(nonper.sum()))
        note(f"bif_{direction}_sweep_nonperiodic_by_kind", m[nonper].kind.value_counts().to_dict())
        note(f"bif_{direction}_chaotic_and_sweep_periodic", int(((m.kind == "chaotic") & ~nonper).sum()))
    fig = plot_bifurcation(
        [res["up"], res["down"]],
        coordinate="dte1_um",
        per="common",
        title="Standard set: common-section DTE1 and largest Lyapunov exponent, every sweep point",
    )
    savefig(fig, "bifurcation_diagram.png")
    # phase portraits: the most chaotic point and a period-1 point near resonance
    up = res["up"]
    df = up.to_dataframe()
    picks = []
    ch = df[df.kind == "chaotic"]
    if len(ch):
        picks.append(int(ch.lyapunov_per_s.idxmax()))
    sub = df[df.kind == "subharmonic"]
    if len(sub):
        picks.append(int(sub.index[len(sub) // 2]))
    if len(ch):
        c = up.points[int(ch.lyapunov_per_s.idxmax())]
        sec = poincare_section(
            P,
            c.omega_h,
            state=c.final_state,
            period_index=c.final_period_index,
            points=600,
            per="common",
            transient_periods=0,
        )
        x, v = sec.elastic[:, 0] * 1e6, sec.elastic[:, 5] * 1e3
        band = x > np.median(x)
        fig, axes = plt().subplots(1, 2, figsize=(10, 4.2), constrained_layout=True)
        for ax, sel, name in ((axes[0], ~band, "band A"), (axes[1], band, "band B")):
            ax.plot(x[sel], v[sel], ".", ms=2.5, color="C3")
            ax.set_xlabel("DTE pair 12 (um)")
            ax.set_ylabel("DTE rate pair 12 (mm/s)")
            ax.set_title(f"{name}: {int(sel.sum())} points, spread {np.ptp(x[sel]) * 1e3:.0f} nm")
            ax.grid(True, alpha=0.3)
        fig.suptitle(
            f"Common section (1 point per 16 mesh periods), omega_h = {c.omega_h:g}, 600 points:\n"
            f"two-band chaotic attractor, lambda = {c.lyapunov_per_s:.0f} 1/s",
            fontsize=10,
        )
        savefig(fig, f"chaotic_section_{c.omega_h:.2f}.png")
        note(
            "chaotic_section_band_spread_nm",
            (round(float(np.ptp(x[~band])) * 1e3, 1), round(float(np.ptp(x[band])) * 1e3, 1)),
        )
        note("chaotic_section_band_gap_um", round(float(x[band].mean() - x[~band].mean()), 3))
    for i in picks:
        c = up.points[i]
        hist = time_history(P, c.omega_h, state=c.final_state, period_index=c.final_period_index, periods=16 * 16)
        sec = poincare_section(
            P,
            c.omega_h,
            state=c.final_state,
            period_index=c.final_period_index,
            points=16 * 64,
            per="mesh",
            transient_periods=0,
        )
        fig = plot_phase_portrait(
            hist,
            sec,
            title=f"up sweep, omega_h = {c.omega_h:g}: {c.kind}"
            f"{' period ' + str(c.period_common) if c.period_common else ''}, "
            f"lambda = {c.lyapunov_per_s:.3g} 1/s",
        )
        savefig(fig, f"phase_portrait_{c.omega_h:.2f}.png")
        note(f"phase_portrait_{c.omega_h:.2f}", (c.kind, c.period_common, round(c.lyapunov_per_s, 2)))
