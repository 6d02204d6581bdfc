"""Section 2: the paper's statements judged on the study tables, the table written into docs/validation.md."""

from __future__ import annotations

import pandas as pd

from twospeed.analysis.claims import DECIDES, PAPER_CLAIMS, VERDICTS, evaluate
from twospeed.analysis.sweep import clutch_stiffness_variants, module_variants

from .attractors import write_stable_branch_block
from .common import DATA, P, log, note, write_block

CLAIMS_BEGIN = "<!-- claims table: written by docs/make_report.py (section claims) -->"
CLAIMS_END = "<!-- end of claims table -->"


def run() -> None:
    """The paper's statements evaluated on the study tables (docs/data), the table written into validation.md."""
    log("claims table: the paper's statements of sections 3.1-3.3 and its conclusions, on our study tables")
    tables = {"module": pd.read_csv(DATA / "module_study.csv"),
              "clutch_stiffness": pd.read_csv(DATA / "clutch_stiffness_study.csv")}
    sens = pd.read_csv(DATA / "clutch_line_sensitivity.csv")
    classification = pd.read_csv(DATA / "bifurcation_up.csv")
    parameter = {"module": {label: p.module_m * 1e3 for label, p in module_variants(P).items()},
                 "clutch_stiffness": {label: f for label, f in zip(clutch_stiffness_variants(P),
                                                                   (0.1, 1.0, 5.0, 10.0))}}
    rows = []
    for claim in PAPER_CLAIMS:
        if claim.study == "standard":
            res = evaluate(claim, tables["module"], parameter["module"], classification=classification)
        else:
            res = evaluate(claim, tables[claim.study], parameter[claim.study])
        row = res.row()
        if claim.study == "clutch_stiffness":
            alt = evaluate(claim, sens, parameter["clutch_stiffness"])
            row["sensitivity_verdict"] = alt.verdict
            row["sensitivity_numbers"] = alt.numbers
        rows.append(row)
    table = pd.DataFrame(rows)
    table.to_csv(DATA / "claims.csv", index=False, float_format="%.4g")
    counts = table.verdict.value_counts().reindex(list(VERDICTS), fill_value=0).to_dict()
    note("claims_rows", len(table))
    note("claims_verdicts", counts)
    clutch = table[table.study == "clutch_stiffness"]
    note("claims_clutch_verdicts", clutch.verdict.value_counts().to_dict())
    note("claims_clutch_sensitivity_verdicts", clutch.sensitivity_verdict.value_counts().to_dict())
    lines = [f"{len(table)} statements: " + ", ".join(f"**{v}** {n}" for v, n in counts.items()) + ".", "",
             "| # | Fig. | the paper says (our words) | omega_h | our numbers (this run) | verdict | "
             "with the stiffer clutch line (3.3) | what decides it |",
             "|---|---|---|---|---|---|---|---|"]
    for i, r in enumerate(table.itertuples(), 1):
        sensv = (f"{r.sensitivity_verdict}: {r.sensitivity_numbers}" if isinstance(r.sensitivity_verdict, str)
                 else "")
        lines.append(f"| {i} | {r.figure} | {r.statement} | {r.omega_h_from:g}-{r.omega_h_to:g} | {r.our_numbers} | "
                     f"**{r.verdict}** | {sensv} | {r.decides} |")
    lines += ["", "What decides it:", ""]
    lines += [f"- **{tag}**: {text}" for tag, text in DECIDES.items() if tag in set(table.decides)]
    write_block(CLAIMS_BEGIN, CLAIMS_END, lines)
    if (DATA / "stable_branches.csv").exists():
        write_stable_branch_block()
