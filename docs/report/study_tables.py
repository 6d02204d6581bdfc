"""What the studies of section 3 (module, clutch stiffness, the changed clutch line) report from their curves."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pandas as pd

from twospeed import Parameters, modes
from twospeed.analysis.results import StudyResult
from twospeed.model.eigen import Mode

from .common import note, rel, write_table


def study_summary(res: StudyResult, key: str) -> pd.DataFrame:
    """One row per curve of a study (largest Kv, ODTE, windup, contact loss and where), to docs/data/key_summary.csv."""
    rows = []
    for label, direction, r in res.ordered():
        df = r.to_dataframe()
        i = int(df.kv1.idxmax())
        j = int(df.kv2.idxmax())
        rows.append(
            {
                "variant": label,
                "direction": direction,
                "kv1_max": df.kv1[i],
                "kv1_max_at": df.omega_h[i],
                "kv2_max": df.kv2[j],
                "kv2_max_at": df.omega_h[j],
                "odte1_max_um": df.odte1_um.max(),
                "odte1_max_at": df.omega_h[df.odte1_um.idxmax()],
                "odte2_max_um": df.odte2_um.max(),
                "rms_windup_mean_mrad": df.rms_windup_mrad.mean(),
                "osc_windup_max_mrad": df.osc_windup_mrad.max(),
                "contact_loss1_points": int((df.contact_loss1 > 0).sum()),
                "contact_loss1_max": df.contact_loss1.max(),
                "contact_loss2_points": int((df.contact_loss2 > 0).sum()),
                "overrun_max": df.overrun.max(),
                "back_contact1_max": df.back_contact1.max(),
            }
        )
    out = pd.DataFrame(rows)
    write_table(out, f"{key}_summary.csv", digits=6, shown_digits=4)
    return out


def clutch_effect(res: StudyResult, tag: str) -> None:
    """How much the meshes feel the clutch stiffness: spread of Kv1/ODTE1 over the variants, per point."""
    frames = {lab: r.to_dataframe().set_index("omega_h") for lab, d, r in res.ordered() if d == "up"}
    base_label = [k for k in frames if "x 1" in k and "x 10" not in k][0]
    base = frames[base_label]
    for metric in ("kv1", "odte1_um", "kv2", "odte2_um"):
        worst = 0.0
        at = None
        for lab, f in frames.items():
            r_ = rel(f[metric], base[metric])
            if r_.max() > worst:
                worst, at = float(r_.max()), (lab, float(f.index[int(np.argmax(r_))]))
        med = float(np.median(np.concatenate([rel(f[metric], base[metric]) for f in frames.values()])))
        note(f"clutch_effect_{tag}_{metric}_max_rel", (round(worst, 4), at))
        note(f"clutch_effect_{tag}_{metric}_median_rel", round(med, 5))


def note_modes(key: str, variants: dict[str, Parameters], describe: Callable[[Mode, float], object]) -> None:
    """Note the linear modes of every variant as key[label]: describe(mode, omega_n in rad/s) per mode."""
    for label, p in variants.items():
        found = modes(p)
        note(f"{key}[{label}]", [describe(mode, found.omega_n_rad_s) for mode in found.modes])
