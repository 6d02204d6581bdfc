"""Section 3.1: the standard set's up and down sweeps, with the periodicity of every point."""

from __future__ import annotations

from .common import DATA, XLABEL, log, note, plt, rel, savefig
from .sweeps import jumps, standard_sweeps


def run() -> None:
    """The standard up and down sweeps: periodicity, jumps, largest Kv, contact loss, hysteresis; one figure."""
    log("standard sweeps (library) with periodicity of every point")
    up, down = standard_sweeps()
    up.to_csv(DATA / "standard_sweep_up.csv", index=False, float_format="%.8g")
    down.to_csv(DATA / "standard_sweep_down.csv", index=False, float_format="%.8g")
    for name, df in (("up", up), ("down", down)):
        note(f"sweep_{name}_periodic_points", int((df.period_multiple > 0).sum()))
        note(f"sweep_{name}_period2_points", int((df.period_multiple == 2).sum()))
        note(f"sweep_{name}_period4_points", int((df.period_multiple == 4).sum()))
        note(f"sweep_{name}_jumps", jumps(df))
        i = int(df.kv1.idxmax())
        note(f"sweep_{name}_kv1_max", (round(df.kv1[i], 3), float(df.omega_h[i])))
        i = int(df.kv2.idxmax())
        note(f"sweep_{name}_kv2_max", (round(df.kv2[i], 3), float(df.omega_h[i])))
        loss = df.omega_h[df.contact_loss1 > 0]
        note(
            f"sweep_{name}_contact_loss1_range",
            (float(loss.min()), float(loss.max()), int(len(loss))) if len(loss) else None,
        )
        loss = df.omega_h[df.contact_loss2 > 0]
        note(
            f"sweep_{name}_contact_loss2_range",
            (float(loss.min()), float(loss.max()), int(len(loss))) if len(loss) else None,
        )
        note(f"sweep_{name}_back_contact1_max", round(float(df.back_contact1.max()), 4))
        note(f"sweep_{name}_overrun_max", round(float(df.overrun.max()), 4))
        note(
            f"sweep_{name}_contact_loss1_max",
            (round(float(df.contact_loss1.max()), 4), float(df.omega_h[df.contact_loss1.idxmax()])),
        )
    # hysteresis: points where up and down differ by > 5 % in ODTE1
    m = up.merge(down, on="omega_h", suffixes=("_up", "_down"))
    diff = m.omega_h[rel(m.odte1_um_up, m.odte1_um_down) > 0.05]
    note("hysteresis_points_odte1_5pct", [float(x) for x in diff])

    fig, axes = plt().subplots(3, 2, figsize=(12, 10), sharex=True, constrained_layout=True)
    for ax, col, lab in zip(
        axes.ravel(),
        ["odte1_um", "odte2_um", "kv1", "kv2", "contact_loss1", "contact_loss2"],
        [
            "ODTE pair 12 (µm)",
            "ODTE pair 34 (µm)",
            "Kv pair 12 (-)",
            "Kv pair 34 (-)",
            "contact-loss fraction pair 12 (-)",
            "contact-loss fraction pair 34 (-)",
        ],
    ):
        for df, style, name in ((up, "-", "up"), (down, "--", "down")):
            ax.plot(df.omega_h, df[col], style, lw=1.2, label=f"{name} sweep")
            per = df.period_multiple == 0
            ax.plot(df.omega_h[per], df[col][per], "x", ms=3, color="C0" if name == "up" else "C1")
        ax.set_ylabel(lab)
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(title="x: sweep end state not periodic (1, 2, 4 common periods)", fontsize=7, title_fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel(XLABEL)
    overrun = max(float(up.overrun.max()), float(down.overrun.max()))
    clutch = "the clutch never overruns" if overrun == 0 else f"clutch overrun up to {overrun:.3g} of the time"
    fig.suptitle("Standard set (5 mm module): up (acceleration) and down (deceleration) sweeps, "
                 f"docs/model.md procedure; {clutch}")
    savefig(fig, "standard_sweeps.png")
