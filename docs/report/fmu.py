"""Section 6: the FMU-driven stepped sweep against the library sweep, the FMU run-up and run-down."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from .common import DATA, ROOT, XLABEL, log, max_and_median, note, note_rows, plt, rel, savefig, write_table
from .scenarios import ensure_fmus, run_scenario_afresh, scenario_copy, scratch_folder
from .sweeps import standard_sweeps


def _run_in(tmp: Path) -> None:
    ensure_fmus()
    log("FMU-driven stepped sweep (scenarios/standard_sweep.toml) against the library sweep")
    rep = run_scenario_afresh(scenario_copy(ROOT / "scenarios" / "standard_sweep.toml", tmp), tmp / "standard_sweep")
    note("fmu_sweep_wall_s", round(rep.wall_time_s, 1))
    fm = pd.read_csv(rep.tables["sweep"])
    fm.to_csv(DATA / "fmu_standard_sweep.csv", index=False, float_format="%.8g")
    metrics = ["rms_dte1_um", "odte1_um", "kv1", "rms_dte2_um", "odte2_um", "kv2", "rms_windup_mrad", "osc_windup_mrad"]
    rows = []
    fig, axes = plt().subplots(3, 1, figsize=(10, 10), sharex=True, constrained_layout=True)
    for k, (direction, lib) in enumerate(zip(("up", "down"), standard_sweeps())):
        f = fm[fm.table == f"sweep_{direction}"].reset_index(drop=True)
        assert np.allclose(f.omega_h, lib.omega_h)
        periodic = (lib.period_multiple > 0).to_numpy()
        for c in metrics:
            r_ = rel(f[c], lib[c])
            rows.append(
                {
                    "direction": direction,
                    "metric": c,
                    **max_and_median(r_, np.ones_like(periodic), "all"),
                    **max_and_median(r_, periodic, "periodic"),
                    "periodic_points": int(periodic.sum()),
                    "points_over_2pct": int((r_ > 0.02).sum()),
                }
            )
        axes[0].plot(
            lib.omega_h,
            lib.odte1_um,
            "-" if direction == "up" else "--",
            color=f"C{k}",
            lw=1,
            label=f"library {direction}",
        )
        axes[0].plot(
            f.omega_h, f.odte1_um, "." if direction == "up" else "+", color=f"C{k}", ms=3, label=f"FMU {direction}"
        )
        w = np.max(np.column_stack([rel(f[c], lib[c]) for c in metrics[:6]]), axis=1)
        axes[1 + k].semilogy(
            lib.omega_h[periodic], w[periodic] + 1e-16, "o", ms=3, mfc="none", color="C0", label="periodic points"
        )
        axes[1 + k].semilogy(lib.omega_h[~periodic], w[~periodic] + 1e-16, "x", ms=3, color="C3", label="not periodic")
        axes[1 + k].set_ylabel(f"{direction}: max rel. diff (-)")
        axes[1 + k].legend(fontsize=7)
        axes[1 + k].grid(True, alpha=0.3, which="both")
        note(f"fmu_rigid_speed_error_max_{direction}", float(f"{f.omega_rigid_error.abs().max():.2e}"))
    axes[0].set_ylabel("ODTE pair 12 (um)")
    axes[0].legend(fontsize=7, ncol=2)
    axes[0].grid(True, alpha=0.3)
    axes[2].set_xlabel(XLABEL)
    fig.suptitle("FMU-driven stepped sweep vs library sweep (largest rel. difference of the six mesh metrics)")
    savefig(fig, "fmu_vs_library.png")
    tab = pd.DataFrame(rows)
    write_table(tab, "fmu_vs_library.csv", digits=6, shown_digits=3)
    note_rows(tab, "fmu_{direction}_{metric}", rounded=("max_periodic", "median_periodic", "max_all", "median_all"),
              counts=("points_over_2pct",))

    log("run-up and run-down (scenarios/runup.toml, rundown.toml)")
    frames = []
    for name in ("runup", "rundown"):
        rep = run_scenario_afresh(scenario_copy(ROOT / "scenarios" / f"{name}.toml", tmp), tmp / name)
        df = pd.read_csv(rep.tables["runup"])
        df["run"] = name
        frames.append(df)
        note(f"{name}_wall_s", round(rep.wall_time_s, 1))
        # column names of the run-up table changed between library versions: accept both
        for new_name, old_name in (
            ("max_force1_N", "mesh_force_12_max_N"),
            ("max_force2_N", "mesh_force_34_max_N"),
            ("contact_loss1", "contact_lost_12"),
        ):
            if new_name not in df and old_name in df:
                df[new_name] = df[old_name]
        jump = np.argmax(np.abs(np.diff(df.max_force1_N.rolling(40, center=True).max().bfill().ffill())))
        note(
            f"{name}_max_force12_N",
            (round(df.max_force1_N.max(), 0), round(float(df.omega_h[df.max_force1_N.idxmax()]), 4)),
        )
        note(f"{name}_largest_force_change_at_omega_h", round(float(df.omega_h.iloc[jump]), 4))
        note(f"{name}_contact_loss12_fraction", round(float(df.contact_loss1.mean()), 4))
        note(f"{name}_clutch_disengaged_fraction", round(float(1 - df.clutch_engaged.mean()), 4))
    run = pd.concat(frames)
    run.iloc[::8].to_csv(DATA / "runup_rundown.csv", index=False, float_format="%.7g")
    up, down = standard_sweeps()
    fig, axes = plt().subplots(2, 1, figsize=(10, 7.5), sharex=True, constrained_layout=True)
    for (name, g), c in zip(run.groupby("run", sort=False), ("C0", "C1")):
        for ax, force in zip(axes, ("max_force1_N", "max_force2_N")):
            # envelope: the largest force over 40 output rows (20 ms, 1.3 % of the ramp)
            ax.plot(g.omega_h, g[force].rolling(40, center=True).max(), lw=1.0, color=c,
                    label=f"{name} (FMU, 2 s ramp), max over 20 ms")
    for df, mk, name in ((up, "k.", "library up sweep: max force"), (down, "r+", "library down sweep: max force")):
        sel = (df.omega_h >= 0.6) & (df.omega_h <= 1.4)
        axes[0].plot(df.omega_h[sel], df.max_force1_N[sel], mk, ms=4, label=name)
        axes[1].plot(df.omega_h[sel], df.max_force2_N[sel], mk, ms=4, label=name)
    axes[0].set_ylabel("max mesh force 12 per output step (N)")
    axes[1].set_ylabel("max mesh force 34 per output step (N)")
    axes[1].set_xlabel(XLABEL)
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("Torque-driven run-up (0.6 -> 1.4) and run-down (1.4 -> 0.6) through the FMU vs stepped sweeps")
    savefig(fig, "runup_rundown.png")


def run() -> None:
    """The FMU-driven stepped sweep and the run-up and run-down, through the scenario runner."""
    with scratch_folder() as tmp:
        _run_in(tmp)
