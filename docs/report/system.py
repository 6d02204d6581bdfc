"""Section 6: system runs (engine + transmission + rotor FMUs), the power loss with both clutch laws."""

from __future__ import annotations

import math
import time
from pathlib import Path

import numpy as np
import pandas as pd

from twospeed import plotting
from twospeed.cosim.scenario import load_scenario
from twospeed.cosim.system import simulate_system

from .common import DATA, ROOT, P, log, note, plt, savefig, significant, write_block, write_table
from .scenarios import ensure_fmus, run_scenario_afresh, scenario_copy, scratch_folder

LAWS = ("sprag", "displacement")
"""The clutch laws the power-loss run is shown with (copies of scenarios/system_power_loss.toml)."""
LAW_COLOURS = {"sprag": "C0", "displacement": "C3"}


def _power_loss_metrics(df: pd.DataFrame) -> dict[str, float]:
    """The power-loss run's numbers (NaN where the event does not happen): first overrun, speed reversal and
    re-engagement (s), the slip there (rad/s), peak loads after 2 s (N m, N), lowest windup (rad)."""
    t = df.time_s.to_numpy()
    e = df["transmission.clutch_engaged"].to_numpy()
    post = t >= 2.0
    re_idx = np.flatnonzero((t > 2.0) & (e > 0.5))
    first_off = np.flatnonzero((t > 1.0) & (e < 0.5))
    slip = _slip_rad_s(df)  # the input side catches the output side where it turns positive
    cross = np.flatnonzero(post[1:] & (slip[:-1] < 0) & (slip[1:] >= 0))
    return {
        "first_overrun_s": float(t[first_off[0]]) if len(first_off) else math.nan,
        "speed_reversal_s": float(t[cross[0] + 1]) if len(cross) else math.nan,
        "reengage_s": float(t[re_idx[0]]) if len(re_idx) else math.nan,
        "slip_at_reengage_rad_s": float(slip[re_idx[0]]) if len(re_idx) else math.nan,
        "peak_clutch_torque_after_2s_Nm": float(df["transmission.clutch_torque_Nm"][post].max()),
        "peak_mesh12_after_2s_N": float(df["transmission.mesh_force_12_max_N"][post].max()),
        "peak_mesh34_after_2s_N": float(df["transmission.mesh_force_34_max_N"][post].max()),
        "min_windup_rad": float(df["transmission.clutch_windup_rad"].min()) + 0.0,  # + 0.0: no -0
    }


#: Decimals the notes round each metric of :func:`_power_loss_metrics` to (None: as sampled).
NOTE_DECIMALS = {"slip_at_reengage_rad_s": 2, "peak_clutch_torque_after_2s_Nm": 0, "peak_mesh12_after_2s_N": 0,
                 "peak_mesh34_after_2s_N": 0, "min_windup_rad": 3}


def _system_metrics(df: pd.DataFrame, tag: str) -> dict[str, float]:
    """Note the power-loss run's numbers (:func:`_power_loss_metrics`) under tag_<metric>; returns them unrounded."""
    metrics = _power_loss_metrics(df)
    for name, value in metrics.items():
        digits = NOTE_DECIMALS.get(name)
        note(f"{tag}_{name}", None if math.isnan(value) else value if digits is None else round(value, digits))
    return metrics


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


# ---- the power-loss run's sensitivity: the same run with one start value a few units in the last place apart ----

SHIFT = 1e-13
"""Relative shift of one start value in the sensitivity runs (about 450 units in the last place of a float64)."""
SHIFTED_STARTS = ("omega_1_start_rad_s = 85.0", "torque_start_Nm = 988.6", "omega_start_rad_s = 59.645")
"""One start value of each FMU (transmission, engine, rotor) as scenarios/system_power_loss.toml writes it."""
HALF_MASTER_STEP = {"step_s = 1e-4": "step_s = 5e-5", "output_every = 5": "output_every = 10"}
"""The master at half its communication step, the outputs sampled as before (the FMU's RK4 step stays 1e-4/6 s)."""
HALF_STEP_RUN = "master step 5e-5 s"
ENVELOPE_SAMPLES = 20
"""Output samples (0.5 ms each) of the rolling maximum whose growth the divergence rate is fitted to: 10 ms."""
SATURATED_RAD_S = 1e-3
"""Speed difference (rad/s) where the fit of the divergence's growth ends: the runs no longer stay close."""


def _shifted(start: str, sign: float) -> tuple[str, dict[str, str]]:
    """The label of the run that shifts start ("name = value") by sign * SHIFT relative, and its scenario-text
    replacement."""
    name, value = start.split(" = ")
    return f"{name} {sign * SHIFT:+.0e}", {start: f"{name} = {float(value) * (1.0 + sign * SHIFT)!r}"}


def _sensitivity_runs(scenario: Path, folder: Path) -> dict[str, pd.DataFrame]:
    """The scenario again with each start of SHIFTED_STARTS shifted both ways, and at half the master step:
    the outputs by run label, at full precision (simulate_system, no CSV in between)."""
    variants = dict(_shifted(start, sign) for start in SHIFTED_STARTS for sign in (1.0, -1.0))
    variants[HALF_STEP_RUN] = HALF_MASTER_STEP
    runs = {}
    for k, (label, replace) in enumerate(variants.items()):
        sub = folder / f"shifted_{k}"
        sub.mkdir()
        t = time.perf_counter()
        runs[label] = simulate_system(load_scenario(scenario_copy(scenario, sub, replace))).to_dataframe()
        log(f"  {scenario.parent.name}, {label}: {time.perf_counter() - t:.1f} s ({k + 1} of {len(variants)})")
    return runs


def _divergence(plus: pd.DataFrame, minus: pd.DataFrame) -> tuple[np.ndarray, dict[str, float]]:
    """The 10 ms envelope of |omega_1(plus) - omega_1(minus)| (rad/s) of two runs 2 SHIFT apart, and how the
    difference grows: its largest value before the power loss (rad/s), the onset (s, the envelope ten times that)
    and the exponential rate (1/s) fitted to the envelope from the onset until it reaches SATURATED_RAD_S."""
    t = plus.time_s.to_numpy()
    gap = np.abs(plus["transmission.omega_1_rad_s"] - minus["transmission.omega_1_rad_s"]).to_numpy()
    envelope = pd.Series(gap).rolling(ENVELOPE_SAMPLES, center=True, min_periods=1).max().to_numpy()
    before = float(gap[t < 1.0].max())
    onset = np.flatnonzero((t > 1.0) & (envelope > 10.0 * before))[0]
    end = np.flatnonzero((t > t[onset]) & (envelope > SATURATED_RAD_S))[0]
    rate = np.polyfit(t[onset:end], np.log(envelope[onset:end]), 1)[0]
    return envelope, {"before_1s_rad_s": before, "onset_s": float(t[onset]), "growth_1_s": float(rate)}


#: Rows of the generated power-loss table: label, metric of :func:`_power_loss_metrics`, scale, format.
TABLE_ROWS = (
    ("first overrun (s)", "first_overrun_s", 1.0, "{:.4f}"),
    ("lowest windup (rad)", "min_windup_rad", 1.0, "{:.2f}"),
    ("speed reversal across the clutch (s)", "speed_reversal_s", 1.0, "{:.4f}"),
    ("re-engagement (s)", "reengage_s", 1.0, "{:.4f}"),
    ("slip at re-engagement (rad/s)", "slip_at_reengage_rad_s", 1.0, "{:#.3g}"),
    ("peak clutch torque after 2 s (kN m)", "peak_clutch_torque_after_2s_Nm", 1e-3, "{:#.3g}"),
    ("peak mesh force 12 after 2 s (kN)", "peak_mesh12_after_2s_N", 1e-3, "{:#.3g}"),
    ("peak mesh force 34 after 2 s (kN)", "peak_mesh34_after_2s_N", 1e-3, "{:#.3g}"),
)
TABLE_BEGIN = "<!-- power-loss table: written by docs/make_report.py (section system) -->"
TABLE_END = "<!-- end of power-loss table -->"


def _sensitivity_table(table: pd.DataFrame) -> None:
    """The power-loss table of docs/validation.md: per law this run, the range over it and its runs with a start
    value shifted by SHIFT, and the run at half the master step."""
    runs = len(table[table.clutch_law == LAWS[0]]) - 1
    head = "| | " + " | ".join(f"{law}: this run | {law}: {runs} runs, a start {SHIFT:.0e} off (min - max) | "
                                f"{law}: half master step" for law in LAWS) + " |"
    lines = [head, "|---" * (1 + 3 * len(LAWS)) + "|"]
    for label, metric, scale, fmt in TABLE_ROWS:
        cells = []
        for law in LAWS:
            rows = table[table.clutch_law == law].set_index("run")[metric] * scale
            shifted = rows.drop(HALF_STEP_RUN)
            cells += [fmt.format(rows["this run"]), f"{fmt.format(shifted.min())} - {fmt.format(shifted.max())}",
                      fmt.format(rows[HALF_STEP_RUN])]
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    write_block(TABLE_BEGIN, TABLE_END, lines)


def _sensitivity_figure(runs: dict[str, dict[str, pd.DataFrame]], envelopes: dict[tuple[str, str], np.ndarray],
                        growth_1_s: tuple[float, float]) -> None:
    """How far runs a start value SHIFT apart part: their speed difference (the envelopes of :func:`_divergence`,
    growing at growth_1_s, the fitted range in 1/s), the windup at the first overrun and mesh force 34 at the
    displacement law's re-engagement, every run of the sensitivity study."""
    fig, axes = plt().subplots(3, 1, figsize=(10, 10), constrained_layout=True)
    for (law, start), envelope in envelopes.items():
        t = runs[law]["this run"].time_s
        axes[0].semilogy(t, envelope, color=f"C{[s.split(' = ')[0] for s in SHIFTED_STARTS].index(start)}",
                         lw=0.9 if law == "displacement" else 0.7, ls="-" if law == "displacement" else "--",
                         label=f"{law}: {start} {SHIFT:+.0e} vs {-SHIFT:+.0e}")
    for t_event in (1.0, 2.0):
        axes[0].axvline(t_event, color="k", lw=0.6)
    axes[0].text(1.12, 1e-9, f"grows like exp(r t), r = {growth_1_s[0]:.0f}-{growth_1_s[1]:.0f} 1/s", fontsize=8)
    axes[0].set_ylabel("|omega_1 difference|, 10 ms max (rad/s)")
    axes[0].set_title(f"two runs {2 * SHIFT:.0e} apart in one start value: the speed of gear 1", fontsize=9)
    for k, (label, df) in enumerate(runs["displacement"].items()):
        near = (df.time_s > 1.095) & (df.time_s < 1.12)
        axes[1].plot(df.time_s[near], 1e3 * df["transmission.clutch_windup_rad"][near], lw=0.8, color=f"C{k}",
                     label=label)
        late = (df.time_s > 2.74) & (df.time_s < 2.86)
        axes[2].plot(df.time_s[late], 1e-3 * df["transmission.mesh_force_34_max_N"][late], lw=0.8, color=f"C{k}",
                     label=label)
    axes[1].axhline(0.0, color="k", lw=0.6)
    axes[1].set_ylabel("clutch windup d (mrad)")
    axes[1].set_title("displacement law, the first overrun (d < 0): every run", fontsize=9)
    axes[2].set_ylabel("max mesh force 34 (kN)")
    axes[2].set_title("displacement law, the re-engagement: every run (colours as above)", fontsize=9)
    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.set_xlabel("time (s)")
    for ax in axes[:2]:
        ax.legend(fontsize=6, ncol=2)
    fig.suptitle("Engine power loss: the run is sensitive - runs a few units in the last place apart part from "
                 "about 1.05 s on,\nwhile the unloading meshes rattle; the first overrun and the peaks move with it")
    savefig(fig, "power_loss_sensitivity.png")


def _sensitivity(runs: dict[str, dict[str, pd.DataFrame]], metrics: dict[str, dict[str, float]]) -> None:
    """Table, notes and figure of the sensitivity runs; runs[law] holds this run ("this run") and the others."""
    rows = [{"clutch_law": law, "run": label, **(metrics[law] if label == "this run" else _power_loss_metrics(df))}
            for law in LAWS for label, df in runs[law].items()]
    table = pd.DataFrame(rows)
    write_table(table, "power_loss_sensitivity.csv", digits=7)
    for law in LAWS:
        shifted = table[(table.clutch_law == law) & (table.run != HALF_STEP_RUN)]
        for metric, digits in (("first_overrun_s", 4), ("reengage_s", 4), ("slip_at_reengage_rad_s", 2),
                               ("peak_clutch_torque_after_2s_Nm", 0), ("peak_mesh12_after_2s_N", 0),
                               ("peak_mesh34_after_2s_N", 0), ("min_windup_rad", 3)):
            note(f"power_loss_{law}_shifted_range[{metric}]",
                 (round(float(shifted[metric].min()), digits), round(float(shifted[metric].max()), digits)))
    envelopes, growth = {}, []
    for law in LAWS:
        for start in SHIFTED_STARTS:
            (plus, _), (minus, _) = _shifted(start, 1.0), _shifted(start, -1.0)
            envelopes[law, start.split(" = ")[0]], rates = _divergence(runs[law][plus], runs[law][minus])
            growth.append(rates)
    ranges = {key: (significant(min(g[key] for g in growth)), significant(max(g[key] for g in growth)))
              for key in growth[0]}
    for key, extremes in ranges.items():
        note(f"power_loss_divergence_{key}", extremes)
    _sensitivity_table(table)
    _sensitivity_figure(runs, envelopes, ranges["growth_1_s"])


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
    runs, metrics, sensitivity = {}, {}, {}
    src = ROOT / "scenarios" / "system_power_loss.toml"
    for law in LAWS:
        folder = tmp / f"power_loss_{law}"
        folder.mkdir(exist_ok=True)
        sc = scenario_copy(src, folder, {'clutch_law = "sprag"': f'clutch_law = "{law}"'})
        rep = run_scenario_afresh(sc, folder / "out")
        d = pd.read_csv(rep.tables["system"])
        d["clutch_law"] = law
        runs[law] = d
        note(f"power_loss_{law}_wall_s", round(rep.wall_time_s, 1))
        metrics[law] = _system_metrics(d, f"power_loss_{law}")
        log(f"the same run with a start value {SHIFT:.0e} relative apart and at half the master step ({law})")
        sensitivity[law] = {"this run": d, **_sensitivity_runs(sc, folder)}
    _sensitivity(sensitivity, metrics)
    both = pd.concat(runs.values())
    both.iloc[::5].to_csv(DATA / "system_power_loss_both_laws.csv", index=False, float_format="%.7g")
    fig, axes = plt().subplots(4, 1, figsize=(10, 11), sharex=True, constrained_layout=True)
    for law, c in LAW_COLOURS.items():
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
