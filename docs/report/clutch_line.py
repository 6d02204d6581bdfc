"""Section 3.3: the sensitivity run, a changed clutch line that makes the clutch stiffness matter."""

from __future__ import annotations

from twospeed import plotting, study
from twospeed.analysis.sweep import clutch_stiffness_variants

from .common import DATA, P, log, note, plt, savefig
from .study_tables import clutch_effect, note_modes, study_summary

SENS_LINE = dict(
    shaft_diameter_1_m=0.12,
    shaft_diameter_2_m=0.12,
    clutch_inertia_1_kgm2=0.1,
    clutch_inertia_2_kgm2=0.1,
    clutch_stiffness_Nm_per_rad=2.0e6,
)
SENS_TEXT = "shafts d = 120 mm (k_a 1.08e7 N m/rad), I_c1 = I_c2 = 0.1 kg m^2, K_c = 2e6 N m/rad"


def run() -> None:
    """The clutch-stiffness study on a clutch line where the clutch matters (SENS_LINE), with its modes."""
    log(f"clutch-line sensitivity: {SENS_TEXT}; K_c x 0.1, 1, 5, 10")
    base = P.replace(**SENS_LINE)
    note("sens_shaft_stiffness_Nm_per_rad", round(base.derived.shaft_stiffness_Nm_per_rad[0], 0))
    note_modes("sens_modes", clutch_stiffness_variants(base), lambda x, omega_n: (
        round(x.omega_rad_s / omega_n, 3),
        x.dominant_element,
        round(x.strain_energy_fraction["mesh12"], 2),
        round(x.strain_energy_fraction["clutch"], 2),
    ))
    res = study(clutch_stiffness_variants(base), name="clutch_line_sensitivity", workers=2)
    res.to_csv(DATA / "clutch_line_sensitivity.csv")
    study_summary(res, "clutch_line_sensitivity")
    clutch_effect(res, "sens")
    curves = res.ordered()
    fig, axes = plt().subplots(2, 2, figsize=(12, 8.5), sharex=True, constrained_layout=True)
    for ax, metric in zip(axes.ravel(), ["odte1_um", "kv1", "kv2", "overrun"]):
        plotting.plot_metric(ax, curves, metric)
        if metric == "overrun":
            ax.set_ylabel("clutch overrun fraction (-)")
    axes[0, 0].legend(fontsize=6, ncol=2, title="solid: up, dashed: down", title_fontsize=6)
    fig.suptitle("Sensitivity run, changed clutch line: " + SENS_TEXT + "; K_c x 0.1, 1, 5, 10")
    savefig(fig, "clutch_line_sensitivity.png")
