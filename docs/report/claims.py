"""Section 2: the paper's statements judged on the study tables under every fair reading; the table, the noise floor
it rests on and one figure of the readings written into docs/validation.md."""

from __future__ import annotations

import pandas as pd

from twospeed.analysis.claim_relations import JUMP_WINDOW, RESOLUTION, with_windup_length
from twospeed.analysis.claims import DECIDES, PAPER_CLAIMS, VERDICTS, claim, claims_table
from twospeed.analysis.jumps import find_jumps
from twospeed.analysis.sweep import CLUTCH_STIFFNESS_FACTORS, clutch_stiffness_variants, module_variants

from .attractors import write_stable_branch_block
from .common import DATA, XLABEL, P, log, note, plt, savefig, write_block

CLAIMS_BEGIN = "<!-- claims table: written by docs/make_report.py (section claims) -->"
CLAIMS_END = "<!-- end of claims table -->"
FLOOR_METRICS = ("rms_dte1_um", "odte1_um", "kv1", "odte2_um", "kv2", "rms_windup_mrad", "osc_windup_mrad")


def _inputs() -> tuple[dict[str, pd.DataFrame], dict[str, dict[str, float]]]:
    """The study tables (the module table with the windup also in um) and each study's parameter values."""
    modules = module_variants(P)
    radius = {label: p.derived.base_radius_m[1] for label, p in modules.items()}
    tables = {"module": with_windup_length(pd.read_csv(DATA / "module_study.csv"), radius),
              "clutch_stiffness": pd.read_csv(DATA / "clutch_stiffness_study.csv")}
    parameter = {"module": {label: p.module_m * 1e3 for label, p in modules.items()},
                 "clutch_stiffness": dict(zip(clutch_stiffness_variants(P), CLUTCH_STIFFNESS_FACTORS))}
    return tables, parameter


def _judged(tables, parameter) -> pd.DataFrame:
    """The claims table, with the stiffer clutch line's verdict beside each clutch-stiffness reading."""
    table = claims_table(tables, parameter, classification=pd.read_csv(DATA / "bifurcation_up.csv"))
    clutch = [c for c in PAPER_CLAIMS if c.study == "clutch_stiffness"]
    sens = claims_table({"clutch_stiffness": pd.read_csv(DATA / "clutch_line_sensitivity.csv")}, parameter,
                        claims=clutch)
    sens = sens[["key", "reading_index", "verdict", "our_numbers"]].rename(
        columns={"verdict": "sensitivity_verdict", "our_numbers": "sensitivity_numbers"})
    return table.merge(sens, on=["key", "reading_index"], how="left")


def _floor_lines() -> list[str]:
    """What the step, the transient and the record window change by themselves (section 7), against the floor."""
    transient = pd.read_csv(DATA / "transient_length.csv").query("transient_periods == 100").set_index("metric")
    window = pd.read_csv(DATA / "record_window.csv").query("record_periods == 50").set_index("metric")
    step = pd.read_csv(DATA / "step_halving.csv").groupby("metric").max(numeric_only=True)
    lines = [f"| metric | transient 100 vs 20000 periods: max at periodic points (points > {RESOLUTION:.0%} of 241) "
             f"| record window up vs down: max / 90 % | step halving: max at periodic points |", "|---|---|---|---|"]
    for m in FLOOR_METRICS:
        t = (f"{transient.loc[m, 'max_rel_periodic']:.2g} ({int(transient.loc[m, 'points_over_1pct'])})"
             if m in transient.index else "-")
        w = f"{window.loc[m, 'max_rel']:.2g} / {window.loc[m, 'p90_rel']:.2g}" if m in window.index else "-"
        s = f"{step.loc[m, 'max_periodic']:.2g}" if m in step.index else "-"
        lines.append(f"| {m} | {t} | {w} | {s} |")
    return lines


def _cell(text: str) -> str:
    return text.replace("|", "/")


def _table_lines(table: pd.DataFrame) -> list[str]:
    lines = ["| # | Fig. | the paper says (our words) | omega_h | reading | our numbers (this run) | verdict | "
             "with the stiffer clutch line (3.3) | what decides it |", "|---|---|---|---|---|---|---|---|---|"]
    number = 0
    for r in table.itertuples():
        first = r.reading_index == 0
        number += first
        sens = f"{r.sensitivity_verdict}: {r.sensitivity_numbers}" if isinstance(r.sensitivity_verdict, str) else ""
        head = (f"| {number} | {r.figure} | {r.statement} | {r.omega_h_from:g}-{r.omega_h_to:g} |" if first
                else "| | | | |")
        lines.append(f"{head} {r.reading} | {_cell(r.our_numbers)} | **{r.verdict}** | {_cell(sens)} | "
                     f"{r.decides if first else ''} |")
    return lines


def _counts(table: pd.DataFrame) -> list[str]:
    own = table[table.reading_index == 0]
    counts = own.verdict.value_counts().reindex(list(VERDICTS), fill_value=0).to_dict()
    per_claim = table.groupby("key", sort=False).verdict
    any_reproduced = int(per_claim.apply(lambda v: (v == "reproduced").any()).sum())
    split = int((per_claim.nunique() > 1).sum())
    windup = table[table.metric.str.contains("windup") & ~table.reading.str.contains("alike")]
    by_unit = {unit: windup[windup.metric.str.endswith(unit)].verdict.value_counts().get("reproduced", 0)
               for unit in ("mrad", "um")}
    rows_of = {unit: int(windup.metric.str.endswith(unit).sum()) for unit in ("mrad", "um")}
    note("claims_rows", len(own))
    note("claims_readings", len(table))
    note("claims_verdicts", counts)
    note("claims_reproduced_in_some_reading", any_reproduced)
    note("claims_verdict_depends_on_reading", split)
    note("claims_windup_reproduced_mrad_um", (int(by_unit["mrad"]), int(by_unit["um"]), rows_of["mrad"]))
    clutch = own[own.study == "clutch_stiffness"]
    note("claims_clutch_verdicts", clutch.verdict.value_counts().to_dict())
    note("claims_clutch_sensitivity_verdicts", clutch.sensitivity_verdict.value_counts().to_dict())
    return [f"{len(own)} statements, {len(table)} readings. The statements' own readings: "
            + ", ".join(f"**{v}** {n}" for v, n in counts.items())
            + f"; reproduced under at least one reading: {any_reproduced}; the verdict depends on the reading for "
            f"{split}. Windup readings that compare variants: {by_unit['mrad']} of {rows_of['mrad']} reproduced as "
            f"angles (mrad), {by_unit['um']} of {rows_of['um']} as lengths on the line of action (um)."]


def _figure(tables: dict[str, pd.DataFrame], table: pd.DataFrame) -> None:
    """Four rows of the table drawn: a trend on its branches, an agreement, the windup in two units, a jump's peak."""
    verdict = {(r.key, r.reading): r.verdict for r in table.itertuples()}
    mod, kc = tables["module"], tables["clutch_stiffness"]
    fig, axes = plt().subplots(2, 2, figsize=(13, 9), constrained_layout=True)
    ax = axes[0, 0]
    c = claim("f3_rise")
    for label, g in mod[mod.direction == "up"].groupby("variant", sort=False):
        g = g[(g.omega_h >= 0.55) & (g.omega_h <= 0.98)].sort_values("omega_h")
        (line,) = ax.plot(g.omega_h, g.rms_dte1_um, lw=1.0, label=label)
        for j in find_jumps(g.omega_h.to_numpy(), g.rms_dte1_um.to_numpy()):
            if c.omega_h[0] <= j.omega_h_before <= c.omega_h[1]:
                ax.axvline(0.5 * (j.omega_h_before + j.omega_h_after), color=line.get_color(), ls=":", lw=0.8)
    ax.axvspan(*c.omega_h, color="0.9", zorder=0)
    ax.set(xlabel=XLABEL, ylabel="RMS DTE1 (um), up sweep",
           title=f"Fig. 3, 'RMS DTE1 rises on 0.59-0.94': on each branch {verdict[(c.key, 'on each branch')]},\n"
                 f"across the jumps (dotted) {verdict[(c.key, 'across the range')]}")
    ax.set_ylim(bottom=ax.get_ylim()[0] - 8)  # room for the legend below the curves
    ax.legend(fontsize=7, ncol=4, loc="lower right")
    ax = axes[0, 1]
    c = claim("f3_down_hi")
    wide = mod.pivot_table(index=["variant", "omega_h"], columns="direction", values="rms_dte1_um").reset_index()
    for label, g in wide.groupby("variant", sort=False):
        g = g[(g.omega_h >= c.omega_h[0] - 1e-9) & (g.omega_h <= c.omega_h[1] + 1e-9)]
        ax.plot(g.omega_h, 100 * (g.down / g.up - 1.0), ".", ms=3, label=label)
    ax.axhspan(-100 * RESOLUTION, 100 * RESOLUTION, color="0.85", zorder=0, label=f"+-{RESOLUTION:.0%} (noise floor)")
    ax.set(xlabel=XLABEL, ylabel="RMS DTE1: down / up - 1 (%)", ylim=(-6, 6),
           title=f"Fig. 3, 'down consistent with up on 1.47-2.5': {verdict[(c.key, 'pointwise, within 1%')]}\n"
                 f"(the old test asked down > up, a coin toss inside the floor)")
    ax.legend(fontsize=7, ncol=2)
    ax = axes[1, 0]
    c = claim("f9_m")
    up = mod[mod.direction == "up"]
    per = up.groupby("variant", sort=False)[["settled_rms_windup_mrad", "settled_rms_windup_um"]].median()
    modules_mm = [float(v.split()[2]) for v in per.index]
    ax.plot(modules_mm, per.settled_rms_windup_mrad, "o-", color="C0", label="angle (mrad, left)")
    ax.set(xlabel="gear module m (mm)", ylabel="RMS windup, median over omega_h (mrad)",
           ylim=(0, 1.2 * per.settled_rms_windup_mrad.max()))
    twin = ax.twinx()
    twin.plot(modules_mm, per.settled_rms_windup_um, "s-", color="C3", label="R_b2 x angle (um, right)")
    twin.set(ylabel="RMS windup on the line of action (um)", ylim=(0, 1.2 * per.settled_rms_windup_um.max()))
    length = verdict[(c.key, "pointwise (um on the line of action)")]
    ax.set_title(f"Fig. 9, 'the larger m, the larger the RMS windup': as an angle "
                 f"{verdict[(c.key, 'pointwise (mrad)')]},\nas a length {length}")
    ax.legend(loc="lower left", fontsize=8)
    twin.legend(loc="lower right", fontsize=8)
    ax = axes[1, 1]
    c = claim("f12_085")
    model_reading = c.readings[0].name
    for label, g in kc[kc.direction == "up"].groupby("variant", sort=False):
        g = g[(g.omega_h >= 0.55) & (g.omega_h <= 0.95)].sort_values("omega_h")
        ax.plot(g.omega_h, g.odte1_um, lw=1.0, label=label)
    ax.axvspan(*c.omega_h, color="C1", alpha=0.15, label=f"the paper's jump, {c.omega_h[0]:g}-{c.omega_h[1]:g}")
    band = c.readings[0].omega_h
    for i, (_, g) in enumerate(kc[kc.direction == "up"].groupby("variant", sort=False)):
        g = g.sort_values("omega_h")
        found = [j for j in find_jumps(g.omega_h.to_numpy(), g.odte1_um.to_numpy())
                 if band[0] <= j.omega_h_before <= band[1]]
        j = max(found, key=lambda j: abs(j.relative_change))
        ax.axvspan(j.omega_h_before - JUMP_WINDOW, j.omega_h_after + JUMP_WINDOW, color="C2", alpha=0.06,
                   label=f"the model's jump +- {JUMP_WINDOW:g} (each variant)" if i == 0 else None)
    ax.set(xlabel=XLABEL, ylabel="ODTE1 (um), up sweep",
           title=f"Fig. 12, 'the larger K_c, the smaller the ODTE1 peak at the jump':\nat the paper's 0.85 "
                 f"{verdict[(c.key, c.reading)]}, at the model's jump {verdict[(c.key, model_reading)]}")
    ax.legend(fontsize=7, loc="upper left")
    fig.suptitle("Claims table: readings of four statements (docs/data/claims.csv)")
    savefig(fig, "claims_readings.png")


def run() -> None:
    """The paper's statements judged on the study tables (docs/data), the table written into validation.md."""
    log("claims table: the paper's statements (abstract, sections 3.1-3.3, conclusions) under every reading")
    tables, parameter = _inputs()
    table = _judged(tables, parameter)
    table.to_csv(DATA / "claims.csv", index=False, float_format="%.4g")
    lines = _counts(table) + ["", *_table_lines(table), "", "What decides it:", ""]
    lines += [f"- **{tag}**: {text}" for tag, text in DECIDES.items() if tag in set(table.decides)]
    lines += ["", f"The noise floor ({RESOLUTION:.0%} of the value) against what section 7 measures, relative "
              "changes (`docs/data/transient_length.csv`, `record_window.csv`, `step_halving.csv`):", "",
              *_floor_lines()]
    write_block(CLAIMS_BEGIN, CLAIMS_END, lines)
    _figure(tables, table)
    if (DATA / "stable_branches.csv").exists():
        write_stable_branch_block()
