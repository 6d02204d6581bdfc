"""Section 6: system runs (engine + transmission + rotor FMUs), the power loss with both clutch laws."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd

from twospeed import plotting

from .common import DATA, ROOT, P, log, note, plt, savefig
from .scenarios import ensure_fmus, run_scenario_afresh, scenario_copy, scratch_folder


def _system_metrics(df: pd.DataFrame, tag: str) -> None:
    """The power-loss run's numbers: first overrun, re-engagement (s), peak loads after 2 s (N m, N), slip (rad/s)."""
    t = df.time_s.to_numpy()
    e = df["transmission.clutch_engaged"].to_numpy()
    after = t > 2.0
    re_idx = np.flatnonzero(after & (e > 0.5))
    t_re = float(t[re_idx[0]]) if len(re_idx) else math.nan
    first_off = np.flatnonzero((t > 1.0) & (e < 0.5))
    note(f"{tag}_first_overrun_s", float(t[first_off[0]]) if len(first_off) else None)
    note(f"{tag}_reengage_s", t_re)
    post = t >= 2.0
    note(f"{tag}_peak_clutch_torque_after_2s_Nm", round(float(df["transmission.clutch_torque_Nm"][post].max()), 0))
    note(f"{tag}_peak_mesh12_after_2s_N", round(float(df["transmission.mesh_force_12_max_N"][post].max()), 0))
    note(f"{tag}_peak_mesh34_after_2s_N", round(float(df["transmission.mesh_force_34_max_N"][post].max()), 0))
    note(f"{tag}_min_windup_rad", round(float(df["transmission.clutch_windup_rad"].min()), 3))
    slip = _slip_rad_s(df)  # the input side catches the output side where it turns positive
    cross = np.flatnonzero(post[1:] & (slip[:-1] < 0) & (slip[1:] >= 0))
    note(f"{tag}_speed_reversal_s", float(t[cross[0] + 1]) if len(cross) else None)
    if len(re_idx):
        note(f"{tag}_slip_at_reengage_rad_s", round(float(slip[re_idx[0]]), 2))


BEFORE_FIX = DATA / "power_loss_sprag_before_ratchet_fix.csv"
"""The sprag run's rows 1.0-2.2 s of system_power_loss_both_laws.csv as this section wrote them at commit 5f5486d,
before the ratchet fix (b3280b5): kept to show what the fix changed."""


def _slip_rad_s(df: pd.DataFrame) -> np.ndarray:
    """Speed across the clutch (rad/s) from the rigid speeds of gears 2 (z1/z2 omega_1) and 3 (z4/z3 omega_4)."""
    w_in = df["transmission.omega_1_rad_s"] * P.teeth_1 / P.teeth_2
    w_out = df["transmission.omega_4_rad_s"] * P.teeth_4 / P.teeth_3
    return (w_in - w_out).to_numpy()


def _label_panels(axes, ylabels: tuple[str, ...], *, events_s: tuple[float, ...]) -> None:
    """Stacked time panels: their y labels, time (s) below the last, grid, legend, a line at each event time (s)."""
    for ax, label in zip(axes, ylabels):
        ax.set_ylabel(label)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
        for t in events_s:
            ax.axvline(t, color="k", lw=0.6)
    axes[-1].set_xlabel("time (s)")


def _reengagement_figure(after: pd.DataFrame) -> None:
    """The sprag run around its re-engagement, before and after the ratchet fix: flag, torque, windup, slip."""
    before = pd.read_csv(BEFORE_FIX)
    fig, axes = plt().subplots(4, 1, figsize=(10, 10), sharex=True, constrained_layout=True)
    for df, name, c in ((before, "before the fix (5f5486d)", "C1"), (after, "this run", "C0")):
        overrun = (df.time_s > 1.2) & (df.time_s < 2.05)
        note(f"power_loss_sprag_engaged_samples_1_2_to_2_05[{name}]",
             (int(df["transmission.clutch_engaged"][overrun].sum()), int(overrun.sum())))
        df = df[(df.time_s >= 1.95) & (df.time_s <= 2.1)]
        axes[0].step(df.time_s, df["transmission.clutch_engaged"], where="post", color=c, lw=0.9, label=name)
        axes[1].plot(df.time_s, df["transmission.clutch_torque_Nm"], ".-", color=c, lw=0.7, ms=3, label=name)
        axes[2].plot(df.time_s, df["transmission.clutch_windup_rad"], ".-", color=c, lw=0.7, ms=3, label=name)
        axes[3].plot(df.time_s, _slip_rad_s(df), color=c, lw=0.9, label=name)
    _label_panels(axes, ("clutch_engaged (output)", "clutch torque (N m), cut at 600", "clutch windup d (rad)",
                         "slip speed, gear 2 - gear 3 (rad/s)"), events_s=(2.0,))
    axes[1].set_ylim(-120, 600)
    axes[2].set_yscale("symlog", linthresh=1e-15)
    axes[2].set_ylim(-1e-13, 0.05)
    axes[3].axhline(0.0, color="k", lw=0.6)
    fig.suptitle("Sprag re-engagement after the power loss (power back at 2 s): before the fix, the flag and the "
                 "pulling torque\nwere the round-off of the ratcheted windup; now the clutch engages at the speed "
                 "reversal")
    savefig(fig, "power_loss_sprag_reengagement.png")


def _run_in(tmp: Path) -> None:
    ensure_fmus()
    log("system run-up (scenarios/system_runup.toml)")
    rep = run_scenario_afresh(scenario_copy(ROOT / "scenarios" / "system_runup.toml", tmp), tmp / "system_runup")
    df = pd.read_csv(rep.tables["system"])
    df.iloc[::2].to_csv(DATA / "system_runup.csv", index=False, float_format="%.7g")
    note("system_runup_wall_s", round(rep.wall_time_s, 1))
    note("system_runup_peak_mesh12_N", round(df["transmission.mesh_force_12_max_N"].max(), 0))
    note("system_runup_clutch_disengaged_fraction", round(float(1 - df["transmission.clutch_engaged"].mean()), 4))
    late = df.time_s > 8.0
    note("system_runup_final_speed_rad_s", round(float(df["transmission.omega_1_rad_s"][late].mean()), 2))
    note(
        "system_runup_mast_torque_before_after_step",
        (
            round(float(df["rotor.torque_mast_Nm"][(df.time_s > 5) & (df.time_s < 6)].mean()), 0),
            round(float(df["rotor.torque_mast_Nm"][late].mean()), 0),
        ),
    )
    panels = [
        (("engine.speed_reference_rad_s", "transmission.omega_1_rad_s"), "speed, gear 1 side (rad/s)"),
        (("engine.torque_Nm",), "engine torque (N m)"),
        (("transmission.mesh_force_12_max_N", "transmission.mesh_force_34_max_N"), "max mesh force per step (N)"),
        (("transmission.clutch_windup_rad",), "clutch windup (rad)"),
        (("rotor.torque_mast_Nm",), "rotor mast torque (N m)"),
    ]
    fig = plotting.plot_time_history(
        df,
        panels,
        title="System run-up: engine + transmission + rotor FMUs "
        "(idle 30 -> cruise 85 rad/s, collective 0.5 -> 0.7 at 6 s)",
    )
    savefig(fig, "system_runup.png")

    log("engine power loss with both clutch laws (scenario copies: clutch_law sprag / displacement)")
    runs = {}
    src = ROOT / "scenarios" / "system_power_loss.toml"
    for law in ("sprag", "displacement"):
        folder = tmp / f"power_loss_{law}"
        folder.mkdir(exist_ok=True)
        sc = scenario_copy(src, folder, {'clutch_law = "sprag"': f'clutch_law = "{law}"'})
        rep = run_scenario_afresh(sc, folder / "out")
        d = pd.read_csv(rep.tables["system"])
        d["clutch_law"] = law
        runs[law] = d
        note(f"power_loss_{law}_wall_s", round(rep.wall_time_s, 1))
        _system_metrics(d, f"power_loss_{law}")
    both = pd.concat(runs.values())
    both.iloc[::5].to_csv(DATA / "system_power_loss_both_laws.csv", index=False, float_format="%.7g")
    fig, axes = plt().subplots(4, 1, figsize=(10, 11), sharex=True, constrained_layout=True)
    for law, c in (("sprag", "C0"), ("displacement", "C3")):
        d = runs[law]
        axes[0].plot(d.time_s, _slip_rad_s(d), color=c, lw=0.9, label=f"{law}: clutch input - output speed")
        axes[1].plot(d.time_s, d["transmission.clutch_windup_rad"], color=c, lw=0.9, label=f"{law}: windup")
        axes[2].plot(d.time_s, d["transmission.clutch_torque_Nm"], color=c, lw=0.9, label=f"{law}: clutch torque")
        axes[3].plot(
            d.time_s, d["transmission.mesh_force_34_max_N"], color=c, lw=0.9, label=f"{law}: max mesh force 34"
        )
    _label_panels(axes, ("slip speed (rad/s)", "clutch windup d (rad)", "clutch torque (N m)",
                         "max mesh force 34 (N)"), events_s=(1.0, 2.0))
    axes[1].set_yscale("symlog", linthresh=0.01)
    fig.suptitle(
        "Engine power loss at 1 s, power back at 2 s: clutch_law = 'sprag' (ratchet) vs 'displacement' "
        "(docs/model.md)"
    )
    savefig(fig, "power_loss_clutch_laws.png")
    _reengagement_figure(runs["sprag"].iloc[::5])


def run() -> None:
    """The system run-up and the engine power loss with both clutch laws, through the scenario runner."""
    with scratch_folder() as tmp:
        _run_in(tmp)
