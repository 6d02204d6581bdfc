"""Section 3.2: the paper's Figs. 3-16 redrawn from the study tables in docs/data (no integration)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from twospeed import SweepSettings, plotting
from twospeed.analysis.results import SweepResult

from .common import DATA, P, log, savefig

PAPER_FIGURES: tuple[tuple[str, str, str, tuple[float, float] | None, tuple[str, ...]], ...] = (
    ("03", "module", "rms_dte1_um", (0.55, 1.2), ("up", "down")),
    ("04", "module", "odte1_um", (0.1, 0.95), ("up",)),
    ("05", "module", "kv1", None, ("up",)),
    ("06", "module", "rms_dte2_um", (0.3, 1.1), ("up",)),
    ("07", "module", "odte2_um", (0.3, 1.05), ("up",)),
    ("08", "module", "kv2", None, ("up",)),
    ("09", "module", "settled_rms_windup_mrad", None, ("up", "down")),
    ("10", "module", "settled_osc_windup_mrad", None, ("up",)),
    ("11", "clutch_stiffness", "rms_dte1_um", (0.5, 1.5), ("up",)),
    ("12", "clutch_stiffness", "odte1_um", (0.55, 0.95), ("up",)),
    ("13", "clutch_stiffness", "kv1", None, ("up",)),
    ("14", "clutch_stiffness", "rms_dte2_um", (0.4, 0.85), ("up",)),
    ("15", "clutch_stiffness", "odte2_um", (0.35, 1.5), ("up",)),
    ("16", "clutch_stiffness", "kv2", None, ("up",)),
)
PAPER_CAPTION = {
    "rms_dte1_um": "RMS DTE, pair 1", "odte1_um": "ODTE, pair 1", "kv1": "dynamic load factor Kv, pair 1",
    "rms_dte2_um": "RMS DTE, pair 2", "odte2_um": "ODTE, pair 2", "kv2": "dynamic load factor Kv, pair 2",
    "settled_rms_windup_mrad": "RMS clutch windup (settled response)",
    "settled_osc_windup_mrad": "oscillating clutch windup (settled response)",
}
STUDY_TEXT = {"module": "gear module m = 2 .. 8 mm",
              "clutch_stiffness": "clutch stiffness K_c x 0.1, 1, 5, 10 (m = 5 mm)"}


def _paper_figures(results: dict[str, object]) -> None:
    """Draw every figure of PAPER_FIGURES from results (study name -> its ordered curves)."""
    for fig_no, which, metric, zoom, directions in PAPER_FIGURES:
        curves = [c for c in results[which].ordered() if c[1] in directions]
        unit = plotting.METRIC_LABELS.get(metric.removeprefix("settled_"), metric).split("(")[-1]
        fig = plotting.plot_paper_figure(
            curves, metric, zoom=zoom, ylabel=f"{PAPER_CAPTION[metric]} ({unit}",
            title=f"Fig. {int(fig_no)} (paper numbering): {PAPER_CAPTION[metric]}\n{STUDY_TEXT[which]}, "
                  f"{' and '.join(d + ' sweep' for d in directions)}")
        savefig(fig, f"fig{fig_no}_{which}_{metric}.png")


class _StudyTable:
    """A study read back from its CSV (docs/data): the ordered (label, direction, SweepResult) curves."""

    def __init__(self, path: Path):
        self.frame = pd.read_csv(path)

    def ordered(self) -> list[tuple[str, str, object]]:
        out = []
        for (label, direction), g in self.frame.groupby(["variant", "direction"], sort=False):
            out.append((label, direction, SweepResult(params=P, settings=SweepSettings(), direction=direction,
                                                      fresh=False, rows=g.to_dict("records"))))
        return out


def run() -> None:
    """Figs. 3-16 redrawn from the study tables in docs/data (no integration)."""
    log("the paper's Figs. 3-16 from docs/data/module_study.csv and clutch_stiffness_study.csv")
    _paper_figures({"module": _StudyTable(DATA / "module_study.csv"),
                    "clutch_stiffness": _StudyTable(DATA / "clutch_stiffness_study.csv")})
