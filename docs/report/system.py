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
    # speed reversal across the clutch: input side (gear 2 = gear 1 z1/z2) catches the output side
    # (gear 3 = gear 4 z4/z3)
    w_in = df["transmission.omega_1_rad_s"] * P.teeth_1 / P.teeth_2
    w_out = df["transmission.omega_4_rad_s"] * P.teeth_4 / P.teeth_3
    slip = (w_in - w_out).to_numpy()
    cross = np.flatnonzero(post[1:] & (slip[:-1] < 0) & (slip[1:] >= 0))
    note(f"{tag}_speed_reversal_s", float(t[cross[0] + 1]) if len(cross) else None)
    if len(re_idx):
        note(f"{tag}_slip_at_reengage_rad_s", round(float(slip[re_idx[0]]), 2))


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
        w_in = d["transmission.omega_1_rad_s"] * P.teeth_1 / P.teeth_2
        w_out = d["transmission.omega_4_rad_s"] * P.teeth_4 / P.teeth_3
        axes[0].plot(d.time_s, w_in - w_out, color=c, lw=0.9, label=f"{law}: clutch input - output speed")
        axes[1].plot(d.time_s, d["transmission.clutch_windup_rad"], color=c, lw=0.9, label=f"{law}: windup")
        axes[2].plot(d.time_s, d["transmission.clutch_torque_Nm"], color=c, lw=0.9, label=f"{law}: clutch torque")
        axes[3].plot(
            d.time_s, d["transmission.mesh_force_34_max_N"], color=c, lw=0.9, label=f"{law}: max mesh force 34"
        )
    axes[0].set_ylabel("slip speed (rad/s)")
    axes[1].set_ylabel("clutch windup d (rad)")
    axes[1].set_yscale("symlog", linthresh=0.01)
    axes[2].set_ylabel("clutch torque (N m)")
    axes[3].set_ylabel("max mesh force 34 (N)")
    axes[3].set_xlabel("time (s)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
        ax.axvline(1.0, color="k", lw=0.6)
        ax.axvline(2.0, color="k", lw=0.6)
    fig.suptitle(
        "Engine power loss at 1 s, power back at 2 s: clutch_law = 'sprag' (ratchet) vs 'displacement' "
        "(docs/model.md)"
    )
    savefig(fig, "power_loss_clutch_laws.png")


def run() -> None:
    """The system run-up and the engine power loss with both clutch laws, through the scenario runner."""
    with scratch_folder() as tmp:
        _run_in(tmp)
