"""Section 3.2: the module and clutch-stiffness studies (the paper's Figs. 3-16), settled metrics beside the
protocol's."""

from __future__ import annotations

import numpy as np
import pandas as pd

from twospeed import SweepSettings, study, sweep
from twospeed.analysis.sweep import clutch_stiffness_variants, module_variants

from .common import DATA, P, log, note, rel, significant, write_table
from .study_tables import clutch_effect, note_modes, study_summary


def _settled_vs_protocol(res) -> None:
    """Protocol (100-period transient) against settled metrics, standard set (m = 5 mm) of the module study."""
    rows = []
    for label, direction, r in res.ordered():
        if label != "m = 5 mm":
            continue
        df = r.to_dataframe()
        for metric in ("odte1_um", "kv1", "odte2_um", "kv2", "rms_windup_mrad", "osc_windup_mrad"):
            d = rel(df[metric], df[f"settled_{metric}"])
            periodic = (df.settled_method != 3).to_numpy()
            rows.append({"direction": direction, "metric": metric, "max_rel": float(d[periodic].max()),
                         "median_rel": float(np.median(d[periodic])),
                         "points_over_1pct": int((d[periodic] > 0.01).sum()),
                         "at_max": float(df.omega_h[periodic].iloc[int(np.argmax(d[periodic]))])})
        note(f"settled_{direction}_methods", df.settled_method.value_counts().sort_index().to_dict())
        note(f"settled_{direction}_non_periodic_omega_h", [float(w) for w in df.omega_h[df.settled_method == 3]])
        end = df.iloc[0]
        note(f"settled_{direction}_first_point_osc_windup", (float(end.omega_h), significant(end.osc_windup_mrad),
                                                            significant(end.settled_osc_windup_mrad)))
    out = pd.DataFrame(rows)
    write_table(out, "settled_vs_protocol.csv", digits=4, shown_digits=3)
    for r in out.itertuples():
        note(f"settled_vs_protocol[{r.direction},{r.metric}]", (significant(r.max_rel), r.points_over_1pct,
                                                               r.at_max))


def run() -> None:
    """The module study (settled metrics too) and the clutch-stiffness study, their summaries and modes."""
    log("module study (7 variants x up/down, settled metrics beside the protocol's)")
    sweep(P, "up", settings=SweepSettings(omega_h_start=2.0, omega_h_stop=2.0), settled=True)  # compile once here
    res = study(module_variants(P), name="module_study", workers=2, settled=True, progress=True)
    note("module_study_wall_s", round(res.wall_time_s, 2))
    res.to_csv(DATA / "module_study.csv")
    study_summary(res, "module_study")
    _settled_vs_protocol(res)
    note_modes("modes_over_omega_n", module_variants(P), lambda x, omega_n: round(x.omega_rad_s / omega_n, 3))
    log("clutch-stiffness study (K_c x 0.1, 1, 5, 10; up/down)")
    res = study(clutch_stiffness_variants(P), name="clutch_stiffness_study", workers=2, progress=True)
    res.to_csv(DATA / "clutch_stiffness_study.csv")
    study_summary(res, "clutch_stiffness_study")
    clutch_effect(res, "standard")
    note_modes("modes", clutch_stiffness_variants(P), lambda x, omega_n: (
        round(x.omega_rad_s / omega_n, 3),
        x.dominant_element,
        round(x.strain_energy_fraction["mesh12"] + x.strain_energy_fraction["mesh34"], 3),
    ))
