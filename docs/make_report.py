"""Regenerate the validation report's data and figures (docs/data/*.csv, docs/figures/*.png).

    .venv/bin/python docs/make_report.py            # everything, 45 min on a shared 2-core machine
    .venv/bin/python docs/make_report.py --no-bench # skip the benchmark scripts
    .venv/bin/python docs/make_report.py --only continuation,fmu   # some sections (others untouched)

Every study and analysis runs through the library APIs (twospeed.analysis.sweep, .nonlinear,
.continuation, .eigen) or the scenario runner (twospeed.cosim.runner, the FMUs in
dist/, built by build_fmu.py when missing). Each section prints the numbers the
text of docs/validation.md cites; all of them are also written to
docs/data/numbers.json. Nothing in the library or the scenarios is modified:
scenario variants (the other clutch law) are copies in a temporary folder.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd

for _threads in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    # one BLAS thread: the report runs two worker processes on a shared 2-core machine, and threaded BLAS
    # turns the shooting's 100-600-unknown solves from 0.5 ms into 0.2 s there
    os.environ.setdefault(_threads, "1")

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
DATA = DOCS / "data"
FIG = DOCS / "figures"
DPI = 110

from twospeed import Parameters, SweepSettings, modes, plotting, study, sweep  # noqa: E402
from twospeed.analysis.sweep import clutch_stiffness_variants, module_variants  # noqa: E402

NUMBERS: dict[str, object] = {}
T0 = time.perf_counter()


def log(msg: str) -> None:
    print(f"[{time.perf_counter() - T0:7.1f} s] {msg}", flush=True)


def note(key: str, value) -> None:
    """Record a number the text cites and print it."""
    if isinstance(value, (np.floating, np.integer)):
        value = value.item()
    NUMBERS[key] = value
    print(f"    {key} = {value}", flush=True)


def plt():
    return plotting._pyplot()


def savefig(fig, name: str) -> None:
    plotting.save(fig, FIG / name, dpi=DPI)
    log(f"figure docs/figures/{name}")


def rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return np.abs(a - b) / np.maximum(np.abs(b), 1e-300)


P = Parameters()
OMEGA_N = P.derived.omega_n_rad_s
XLABEL = "omega_h = omega_m1 / omega_n (-)"


# ---------------------------------------------------------------------------------------------
# standard sweeps with a periodicity flag per point (needed by several sections)
# ---------------------------------------------------------------------------------------------

_STATES: dict[tuple, pd.DataFrame] = {}


def sweep_table(p: Parameters, direction: str, settings: SweepSettings | None = None) -> pd.DataFrame:
    """A sweep (exactly twospeed.analysis.sweep) with the periodicity of every end state: period_multiple 1, 2, 4
    or 0."""
    from twospeed.analysis.frequency_response import sweep_states

    key = (id(p), direction, settings)
    if key not in _STATES:
        sts = sweep_states(p, direction, settings=settings)
        df = pd.DataFrame([s.row for s in sts])
        df["period_multiple"] = [s.period_multiple or 0 for s in sts]
        df["periodicity_residual"] = [s.periodicity_residual for s in sts]
        _STATES[key] = df
    return _STATES[key]


def standard_sweeps() -> tuple[pd.DataFrame, pd.DataFrame]:
    return sweep_table(P, "up"), sweep_table(P, "down")


def jumps(df: pd.DataFrame, factor: float = 3.0, min_rel: float = 0.005) -> list[tuple[float, float, str, float]]:
    """Jumps of a sweep (in run order): a step of ODTE1 or Kv1 above min_rel of the value that is either more
    than factor times both neighbouring steps or against the direction of both.

    Returns (omega_h before, after, metric, relative change) per jump.
    """
    out = []
    x = df["omega_h"].to_numpy()
    for metric in ("odte1_um", "kv1"):
        y = df[metric].to_numpy()
        d = np.diff(y)
        for i in range(1, len(d) - 1):
            big = abs(d[i]) > factor * max(abs(d[i - 1]), abs(d[i + 1]))
            against = np.sign(d[i]) != np.sign(d[i - 1]) and np.sign(d[i]) != np.sign(d[i + 1])
            if (big or against) and abs(d[i]) > min_rel * abs(y[i]):
                out.append((float(x[i]), float(x[i + 1]), metric, round(float(d[i] / y[i]), 4)))
    merged: dict[tuple[float, float], tuple] = {}
    for j in out:
        merged.setdefault((j[0], j[1]), j)
    return sorted(merged.values(), key=lambda j: j[0] if x[0] < x[-1] else -j[0])


# ---------------------------------------------------------------------------------------------
# sections
# ---------------------------------------------------------------------------------------------


def section_checks() -> None:
    """The checks of docs/model.md with measured numbers (the same procedures as tests/test_physics.py)."""
    from twospeed.core import kernels as K
    from twospeed.model.equations import P_TD, P_TL, energy_py, pack, static_state

    log("checks of docs/model.md")
    d = P.derived
    note("contact_ratio_12", round(d.contact_ratio[0], 5))
    note("contact_ratio_34", round(d.contact_ratio[1], 5))
    unexc = dict(ste_amplitude_1_m=0.0, ste_amplitude_2_m=0.0, stiffness_variation=0.0)
    undamped = dict(mesh_damping_ratio=0.0, clutch_damping_ratio=0.0, shaft_damping_ratio=0.0)

    def history(p, x0, h, n):
        v = pack(p)
        tab = K.excitation_table(64, 1, 1.0, v)
        out = np.empty((n, x0.size))
        code = K.integrate_history(x0.copy(), tab, 0, h, 1.0, 1.0, n, v[P_TD], v[P_TL], v, out)
        assert code >= 0
        return np.vstack([x0, out])

    def deflections(p, s):
        rb = p.derived.base_radius_m
        th = s[:, :6]
        return np.column_stack(
            [
                rb[0] * th[:, 0] - rb[1] * th[:, 1],
                th[:, 1] - th[:, 2],
                th[:, 2] - th[:, 3],
                th[:, 3] - th[:, 4],
                rb[2] * th[:, 4] - rb[3] * th[:, 5],
            ]
        )

    # statics
    p = Parameters(**unexc)
    dd = p.derived
    wmax = modes(p).modes[-1].omega_rad_s
    s = history(p, static_state(p), 2 * math.pi / (64 * wmax), 2000)
    q = deflections(p, s)
    expected = [
        p.backlash_half_1_m + dd.static_force_N[0] / dd.mean_stiffness_N_per_m[0],
        dd.clutch_torque_static_Nm / p.clutch_stiffness_Nm_per_rad,
        p.backlash_half_2_m + dd.static_force_N[1] / dd.mean_stiffness_N_per_m[1],
    ]
    err = max(np.max(rel(q[:, 0], expected[0])), np.max(rel(q[:, 2], expected[1])), np.max(rel(q[:, 4], expected[2])))
    note("statics_max_rel_error", float(f"{err:.2e}"))
    note("statics_max_rate_rad_s", float(f"{np.max(np.abs(s[:, 6:])):.2e}"))
    note("static_windup_mrad", round(expected[1] * 1e3, 4))

    # eigen vs free-vibration spectrum
    p = Parameters(**unexc, **undamped)
    m = modes(p)
    wmax = m.modes[-1].omega_rad_s
    h = 2 * math.pi / (64 * wmax)
    x0 = static_state(p)
    x0[6:] += np.random.default_rng(3).normal(scale=0.02, size=6)
    q = deflections(p, history(p, x0, h, int(2.0 / h)))
    q = (q - q.mean(axis=0)) / q.std(axis=0)
    win = np.hanning(len(q))
    power = np.sum(np.abs(np.fft.rfft(q * win[:, None], axis=0)) ** 2, axis=1)
    freqs = np.fft.rfftfreq(len(q), d=h) * 2 * math.pi
    rows = []
    for i, mode in enumerate(m.modes, 1):
        band = np.flatnonzero(np.abs(freqs / mode.omega_rad_s - 1.0) < 0.03)
        k = band[np.argmax(power[band])]
        a, b, c = np.log(power[k - 1 : k + 2])
        peak = freqs[k] + 0.5 * (a - c) / (a - 2 * b + c) * (freqs[1] - freqs[0])
        rows.append(
            {
                "mode": i,
                "eigen_rad_s": mode.omega_rad_s,
                "fft_rad_s": peak,
                "rel_diff": peak / mode.omega_rad_s - 1,
                "resolution_rad_s": freqs[1] - freqs[0],
            }
        )
    eig = pd.DataFrame(rows)
    eig.to_csv(DATA / "check_eigen_vs_fft.csv", index=False, float_format="%.8g")
    print(eig.to_string(index=False))
    note("eigen_fft_max_rel_diff", float(f"{eig.rel_diff.abs().max():.2e}"))
    note("fft_resolution_rad_s", round(float(freqs[1] - freqs[0]), 3))

    # energy drift
    v = pack(p)
    k1, k2 = p.derived.mean_stiffness_N_per_m
    drifts = {}
    for spp in (64, 128, 256):
        h = 2 * math.pi / (spp * wmax)
        x0 = static_state(p)
        x0[6:] += np.random.default_rng(3).normal(scale=0.05, size=6)
        st = history(p, x0, h, int(round(0.25 / h)))
        e = np.array([energy_py(x, v, k1, k2) for x in st[::50]])
        vib = energy_py(x0, v, k1, k2) - energy_py(static_state(p), v, k1, k2)
        drifts[spp] = float(np.max(np.abs(e - e[0])) / vib)
        note(f"energy_drift_{spp}", float(f"{drifts[spp]:.3e}"))
    note("energy_drift_ratio_128_256", round(drifts[128] / drifts[256], 2))
    note("energy_drift_ratio_64_128", round(drifts[64] / drifts[128], 2))

    # linear modes table
    tab = pd.DataFrame(modes(P).table())
    tab.to_csv(DATA / "modes.csv", index=False, float_format="%.6g")
    print(
        tab[
            ["mode", "omega_rad_s", "frequency_hz", "omega_over_omega_n", "damping_ratio", "dominant_element"]
        ].to_string(index=False)
    )
    fig = plotting.plot_campbell(P)
    savefig(fig, "campbell.png")


def section_standard() -> None:
    log("standard sweeps (library) with periodicity of every point")
    up, down = standard_sweeps()
    up.to_csv(DATA / "standard_sweep_up.csv", index=False, float_format="%.8g")
    down.to_csv(DATA / "standard_sweep_down.csv", index=False, float_format="%.8g")
    for name, df in (("up", up), ("down", down)):
        note(f"sweep_{name}_periodic_points", int((df.period_multiple > 0).sum()))
        note(f"sweep_{name}_period2_points", int((df.period_multiple == 2).sum()))
        note(f"sweep_{name}_period4_points", int((df.period_multiple == 4).sum()))
        note(f"sweep_{name}_jumps", jumps(df))
        i = int(df.kv1.idxmax())
        note(f"sweep_{name}_kv1_max", (round(df.kv1[i], 3), float(df.omega_h[i])))
        i = int(df.kv2.idxmax())
        note(f"sweep_{name}_kv2_max", (round(df.kv2[i], 3), float(df.omega_h[i])))
        loss = df.omega_h[df.contact_loss1 > 0]
        note(
            f"sweep_{name}_contact_loss1_range",
            (float(loss.min()), float(loss.max()), int(len(loss))) if len(loss) else None,
        )
        loss = df.omega_h[df.contact_loss2 > 0]
        note(
            f"sweep_{name}_contact_loss2_range",
            (float(loss.min()), float(loss.max()), int(len(loss))) if len(loss) else None,
        )
        note(f"sweep_{name}_back_contact1_max", round(float(df.back_contact1.max()), 4))
        note(f"sweep_{name}_overrun_max", round(float(df.overrun.max()), 4))
        note(
            f"sweep_{name}_contact_loss1_max",
            (round(float(df.contact_loss1.max()), 4), float(df.omega_h[df.contact_loss1.idxmax()])),
        )
    # hysteresis: points where up and down differ by > 5 % in ODTE1
    m = up.merge(down, on="omega_h", suffixes=("_up", "_down"))
    diff = m.omega_h[rel(m.odte1_um_up, m.odte1_um_down) > 0.05]
    note("hysteresis_points_odte1_5pct", [float(x) for x in diff])

    fig, axes = plt().subplots(3, 2, figsize=(12, 10), sharex=True, constrained_layout=True)
    for ax, col, lab in zip(
        axes.ravel(),
        ["odte1_um", "odte2_um", "kv1", "kv2", "contact_loss1", "contact_loss2"],
        [
            "ODTE pair 12 (µm)",
            "ODTE pair 34 (µm)",
            "Kv pair 12 (-)",
            "Kv pair 34 (-)",
            "contact-loss fraction pair 12 (-)",
            "contact-loss fraction pair 34 (-)",
        ],
    ):
        for df, style, name in ((up, "-", "up"), (down, "--", "down")):
            ax.plot(df.omega_h, df[col], style, lw=1.2, label=f"{name} sweep")
            per = df.period_multiple == 0
            ax.plot(df.omega_h[per], df[col][per], "x", ms=3, color="C0" if name == "up" else "C1")
        ax.set_ylabel(lab)
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(title="x: sweep end state not periodic (1, 2, 4 common periods)", fontsize=7, title_fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel(XLABEL)
    overrun = max(float(up.overrun.max()), float(down.overrun.max()))
    clutch = "the clutch never overruns" if overrun == 0 else f"clutch overrun up to {overrun:.3g} of the time"
    fig.suptitle("Standard set (5 mm module): up (acceleration) and down (deceleration) sweeps, "
                 f"docs/model.md procedure; {clutch}")
    savefig(fig, "standard_sweeps.png")


def _study_numbers(res, key: str) -> pd.DataFrame:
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
    out.to_csv(DATA / f"{key}_summary.csv", index=False, float_format="%.6g")
    print(out.to_string(index=False, float_format=lambda x: f"{x:.4g}"))
    return out


# The paper's Figs. 3-16: (figure, study, metric, zoomed band of panel (b) or None, directions drawn)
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
        from twospeed.analysis.results import SweepResult

        out = []
        for (label, direction), g in self.frame.groupby(["variant", "direction"], sort=False):
            out.append((label, direction, SweepResult(params=P, settings=SweepSettings(), direction=direction,
                                                      fresh=False, rows=g.to_dict("records"))))
        return out


def section_figures() -> None:
    """Figs. 3-16 redrawn from the study tables in docs/data (no integration)."""
    log("the paper's Figs. 3-16 from docs/data/module_study.csv and clutch_stiffness_study.csv")
    _paper_figures({"module": _StudyTable(DATA / "module_study.csv"),
                    "clutch_stiffness": _StudyTable(DATA / "clutch_stiffness_study.csv")})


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
        note(f"settled_{direction}_first_point_osc_windup", (float(end.omega_h), float(f"{end.osc_windup_mrad:.3g}"),
                                                            float(f"{end.settled_osc_windup_mrad:.3g}")))
    out = pd.DataFrame(rows)
    out.to_csv(DATA / "settled_vs_protocol.csv", index=False, float_format="%.4g")
    print(out.to_string(index=False, float_format=lambda x: f"{x:.3g}"))
    for r in out.itertuples():
        note(f"settled_vs_protocol[{r.direction},{r.metric}]", (float(f"{r.max_rel:.3g}"), r.points_over_1pct,
                                                               r.at_max))


def section_studies() -> None:
    log("module study (7 variants x up/down, settled metrics beside the protocol's)")
    sweep(P, "up", settings=SweepSettings(omega_h_start=2.0, omega_h_stop=2.0), settled=True)  # compile once here
    res = study(module_variants(P), name="module_study", workers=2, settled=True, progress=True)
    note("module_study_wall_s", round(res.wall_time_s, 2))
    res.to_csv(DATA / "module_study.csv")
    _study_numbers(res, "module_study")
    _settled_vs_protocol(res)
    for label, pm in module_variants(P).items():
        mm = modes(pm)
        note(f"modes_over_omega_n[{label}]", [round(x.omega_rad_s / mm.omega_n_rad_s, 3) for x in mm.modes])
    log("clutch-stiffness study (K_c x 0.1, 1, 5, 10; up/down)")
    res = study(clutch_stiffness_variants(P), name="clutch_stiffness_study", workers=2, progress=True)
    res.to_csv(DATA / "clutch_stiffness_study.csv")
    _study_numbers(res, "clutch_stiffness_study")
    _clutch_effect(res, "standard")
    for label, pk in clutch_stiffness_variants(P).items():
        mk = modes(pk)
        note(
            f"modes[{label}]",
            [
                (
                    round(x.omega_rad_s / mk.omega_n_rad_s, 3),
                    x.dominant_element,
                    round(x.strain_energy_fraction["mesh12"] + x.strain_energy_fraction["mesh34"], 3),
                )
                for x in mk.modes
            ],
        )


BRANCHES_BEGIN = "<!-- stable branches: written by docs/make_report.py (section claims) -->"
BRANCHES_END = "<!-- end of stable branches -->"
CLAIMS_BEGIN = "<!-- claims table: written by docs/make_report.py (section claims) -->"
CLAIMS_END = "<!-- end of claims table -->"


def section_claims() -> None:
    """The paper's statements evaluated on the study tables (docs/data), the table written into validation.md."""
    from twospeed.analysis.claims import DECIDES, PAPER_CLAIMS, VERDICTS, evaluate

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
        _stable_branch_block()


def _stable_branch_block() -> None:
    """The list of stable branches (docs/data/stable_branches.csv, fresh_start_landing.csv) into validation.md."""
    lines = ["| branch | period | stable omega_h ranges | largest Kv1 / ODTE1 (um) on them | found by the search at "
             "(basin fraction) | a start from rest lands on it at | how the branch ends |",
             "|---|---|---|---|---|---|---|"]
    stable = pd.read_csv(DATA / "stable_branches.csv", keep_default_na=False)
    fdf = pd.read_csv(DATA / "fresh_start_landing.csv")
    for r in stable.to_dict("records"):
        pairs = zip(str(r["found_by_search_at"]).split(", "), str(r["basin_fraction"]).split(", "))
        found = ", ".join(f"{w} ({b})" for w, b in pairs) if r["found_by_search_at"] else "-"
        rest = fdf.omega_h[fdf.branch == r["branch"]]
        rest_text = f"{len(rest)} points, {rest.min():.2f}-{rest.max():.2f}" if len(rest) else "-"
        lines.append(f"| {r['branch']} | {r['period_multiple']} | {r['stable_ranges']} | {r['kv1_max_stable']:.3g} / "
                     f"{r['odte1_max_stable_um']:.3g} | {found} | {rest_text} | {r['stop_reason']} |")
    write_block(BRANCHES_BEGIN, BRANCHES_END, lines)


def write_block(begin: str, end: str, lines: list[str]) -> None:
    """Replace the text between two marker lines of docs/validation.md by lines (the generated tables)."""
    doc = DOCS / "validation.md"
    text = doc.read_text()
    if begin in text and end in text:
        head, rest = text.split(begin, 1)
        tail = rest.split(end, 1)[1]
        doc.write_text(head + "\n".join([begin, "", *lines, "", end]) + tail)
        log(f"table written into docs/validation.md after {begin!r}")
    else:
        log(f"docs/validation.md lacks the marker {begin!r}: table only in docs/data")


def _clutch_effect(res, tag: str) -> None:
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


# clutch line of the sensitivity run: every changed parameter named here, in the figures and the text
SENS_LINE = dict(
    shaft_diameter_1_m=0.12,
    shaft_diameter_2_m=0.12,
    clutch_inertia_1_kgm2=0.1,
    clutch_inertia_2_kgm2=0.1,
    clutch_stiffness_Nm_per_rad=2.0e6,
)
SENS_TEXT = "shafts d = 120 mm (k_a 1.08e7 N m/rad), I_c1 = I_c2 = 0.1 kg m^2, K_c = 2e6 N m/rad"


def section_clutch_line() -> None:
    log(f"clutch-line sensitivity: {SENS_TEXT}; K_c x 0.1, 1, 5, 10")
    base = P.replace(**SENS_LINE)
    note("sens_shaft_stiffness_Nm_per_rad", round(base.derived.shaft_stiffness_Nm_per_rad[0], 0))
    for label, pk in clutch_stiffness_variants(base).items():
        mk = modes(pk)
        note(
            f"sens_modes[{label}]",
            [
                (
                    round(x.omega_rad_s / mk.omega_n_rad_s, 3),
                    x.dominant_element,
                    round(x.strain_energy_fraction["mesh12"], 2),
                    round(x.strain_energy_fraction["clutch"], 2),
                )
                for x in mk.modes
            ],
        )
    res = study(clutch_stiffness_variants(base), name="clutch_line_sensitivity", workers=2)
    res.to_csv(DATA / "clutch_line_sensitivity.csv")
    _study_numbers(res, "clutch_line_sensitivity")
    _clutch_effect(res, "sens")
    curves = res.ordered()
    fig, axes = plt().subplots(2, 2, figsize=(12, 8.5), sharex=True, constrained_layout=True)
    for ax, metric in zip(axes.ravel(), ["odte1_um", "kv1", "kv2", "overrun"]):
        plotting.plot_metric(ax, curves, metric)
        if metric == "overrun":
            ax.set_ylabel("clutch overrun fraction (-)")
    axes[0, 0].legend(fontsize=6, ncol=2, title="solid: up, dashed: down", title_fontsize=6)
    fig.suptitle("Sensitivity run, changed clutch line: " + SENS_TEXT + "; K_c x 0.1, 1, 5, 10")
    savefig(fig, "clutch_line_sensitivity.png")


VELOCITY_CONVERGED_RATIO = 4.0
"""A metric converges with the step when each halving cuts its change by at least this (first order is 2, RK4 16)."""
VELOCITY_SETTLED_DIFF = 1e-4
"""... or when its last change is below this (relative)."""
VELOCITY_RANGE = SweepSettings(omega_h_start=0.5, omega_h_stop=1.5, omega_h_step=0.05)
VELOCITY_REFINEMENTS = (1, 2, 4, 8)
VELOCITY_METRICS = ("overrun", "osc_windup_mrad", "rms_windup_mrad", "odte1_um", "kv1", "odte2_um", "kv2")


def section_velocity() -> None:
    """The velocity (printed) clutch law: do its metrics converge as the RK4 step is halved?"""
    log("velocity clutch law: up sweeps 0.5-1.5 at n, 2n, 4n, 8n steps per mesh period")
    pv = P.replace(clutch_law="velocity")
    runs = {}
    for k in VELOCITY_REFINEMENTS:
        runs[k] = sweep(pv, "up", settings=dataclasses.replace(VELOCITY_RANGE, step_refinement=k)).to_dataframe()
        log(f"  {k} n: {runs[k].steps_per_period.iloc[0]} steps per mesh period at omega_h 0.5")
    rows = []
    for metric in VELOCITY_METRICS:
        means = [float(runs[k][metric].mean()) for k in VELOCITY_REFINEMENTS]
        diffs = [float(np.max(np.abs(runs[b][metric] - runs[a][metric]) / np.maximum(np.abs(runs[b][metric]), 1e-12)))
                 for a, b in zip(VELOCITY_REFINEMENTS[:-1], VELOCITY_REFINEMENTS[1:])]
        ratios = [d0 / d1 if d1 > 0 else math.inf for d0, d1 in zip(diffs[:-1], diffs[1:])]
        converged = all(r >= VELOCITY_CONVERGED_RATIO for r in ratios) or diffs[-1] < VELOCITY_SETTLED_DIFF
        rows.append({"metric": metric, **{f"mean_{k}n": m for k, m in zip(VELOCITY_REFINEMENTS, means)},
                     **{f"max_rel_change_{a}n_{b}n": d for a, b, d in zip(VELOCITY_REFINEMENTS[:-1],
                                                                          VELOCITY_REFINEMENTS[1:], diffs)},
                     "halving_ratios": " / ".join(f"{r:.2g}" for r in ratios), "converged": converged})
    table = pd.DataFrame(rows)
    table.to_csv(DATA / "velocity_law_convergence.csv", index=False, float_format="%.5g")
    print(table.to_string(index=False, float_format=lambda x: f"{x:.4g}"))
    for r in rows:
        note(f"velocity[{r['metric']}]", {"means": [float(f"{r[f'mean_{k}n']:.4g}") for k in VELOCITY_REFINEMENTS],
                                          "max_rel_changes": [float(f"{r[c]:.3g}") for c in r if
                                                              c.startswith("max_rel_change")],
                                          "converged": bool(r["converged"])})
    fig, axes = plt().subplots(1, 2, figsize=(12, 4.4), constrained_layout=True)
    for k, style in zip(VELOCITY_REFINEMENTS, ("-", "--", "-.", ":")):
        axes[0].plot(runs[k].omega_h, runs[k].overrun, style, label=f"{runs[k].steps_per_period.iloc[0]} steps/period")
        axes[1].plot(runs[k].omega_h, runs[k].osc_windup_mrad, style,
                     label=f"{runs[k].steps_per_period.iloc[0]} steps/period")
    axes[0].set_ylabel("clutch overrun fraction (-)")
    axes[1].set_ylabel("oscillating clutch windup, RMS (mrad)")
    for ax in axes:
        ax.set_xlabel(XLABEL)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle("clutch_law = 'velocity' (engaged while the windup rate is positive): up sweep at n, 2n, 4n, 8n "
                 "RK4 steps per mesh period")
    savefig(fig, "velocity_law_step_halving.png")


def section_transient() -> None:
    log("transient length: up sweeps with 100, 1000, 20000 transient periods per point")
    out = {}
    for tp in (100, 1000, 20000):
        s = SweepSettings(transient_periods=tp, first_transient_periods=max(400, tp))
        t = time.perf_counter()
        out[tp] = sweep(P, "up", settings=s).to_dataframe()
        log(f"  transient {tp}: {time.perf_counter() - t:.1f} s")
    ref = out[20000]
    up = standard_sweeps()[0]
    periodic = (up.period_multiple > 0).to_numpy()
    rows = []
    for tp in (100, 1000):
        for metric in ("osc_windup_mrad", "rms_windup_mrad", "kv1", "odte1_um", "rms_dte1_um", "kv2", "odte2_um"):
            r_ = rel(out[tp][metric], ref[metric])
            rows.append(
                {
                    "transient_periods": tp,
                    "metric": metric,
                    "max_rel": r_.max(),
                    "median_rel": np.median(r_),
                    "max_rel_periodic": r_[periodic].max() if periodic.any() else np.nan,
                    "points_over_1pct": int((r_ > 0.01).sum()),
                    "omega_h_at_max": float(ref.omega_h[np.argmax(r_)]),
                }
            )
    tab = pd.DataFrame(rows)
    tab.to_csv(DATA / "transient_length.csv", index=False, float_format="%.6g")
    print(tab.to_string(index=False, float_format=lambda x: f"{x:.4g}"))
    for _, r in tab.iterrows():
        note(
            f"transient_{r.transient_periods}_{r.metric}",
            (round(r.max_rel, 4), round(r.median_rel, 5), int(r.points_over_1pct), r.omega_h_at_max),
        )
    both = pd.DataFrame(
        {
            "omega_h": ref.omega_h,
            **{f"osc_windup_T{tp}": out[tp].osc_windup_mrad for tp in out},
            **{f"kv1_T{tp}": out[tp].kv1 for tp in out},
            **{f"odte1_T{tp}": out[tp].odte1_um for tp in out},
        }
    )
    both.to_csv(DATA / "transient_length_points.csv", index=False, float_format="%.8g")
    # the clutch mode: decay time in mesh periods
    m1 = modes(P).modes[0]
    sigma = m1.damping_ratio * m1.omega_rad_s
    note("clutch_mode_decay_rate_per_s", round(sigma, 3))
    note("clutch_mode_decay_in_100_periods_at_1_0", round(math.exp(-sigma * 100 * 2 * math.pi / OMEGA_N), 4))
    note("clutch_mode_decay_in_100_periods_at_0_1", round(math.exp(-sigma * 100 * 2 * math.pi / (0.1 * OMEGA_N)), 4))

    fig, axes = plt().subplots(3, 1, figsize=(10, 10), sharex=True, constrained_layout=True)
    for tp, st in ((100, "-"), (1000, "--"), (20000, ":")):
        axes[0].semilogy(ref.omega_h, out[tp].osc_windup_mrad, st, lw=1.2, label=f"{tp} transient periods per point")
    axes[0].set_ylabel("oscillating windup (mrad)")
    axes[0].legend(fontsize=8)
    for tp, c in ((100, "C0"), (1000, "C1")):
        axes[1].semilogy(
            ref.omega_h,
            rel(out[tp].osc_windup_mrad, ref.osc_windup_mrad) + 1e-12,
            ".",
            ms=3,
            color=c,
            label=f"osc. windup, {tp} vs 20000",
        )
        axes[2].semilogy(
            ref.omega_h, rel(out[tp].kv1, ref.kv1) + 1e-12, ".", ms=3, color=c, label=f"Kv1, {tp} vs 20000"
        )
        axes[2].semilogy(
            ref.omega_h, rel(out[tp].odte1_um, ref.odte1_um) + 1e-12, "x", ms=3, color=c, label=f"ODTE1, {tp} vs 20000"
        )
    axes[1].set_ylabel("relative difference (-)")
    axes[2].set_ylabel("relative difference (-)")
    axes[1].set_ylim(1e-8, 10)
    axes[2].set_ylim(1e-10, 10)
    for ax in axes:
        ax.grid(True, alpha=0.3, which="both")
    axes[1].legend(fontsize=8)
    axes[2].legend(fontsize=8, ncol=2)
    axes[2].set_xlabel(XLABEL)
    fig.suptitle("Transient per point: the protocol's 100 mesh periods against 1000 and 20000 (standard up sweep)")
    savefig(fig, "transient_length.png")


def section_record_window() -> None:
    log("record window: up vs down on the same branch, 50 (the protocol) and 48 (= 3 x 16) recorded periods")
    res = {}
    for rp in (50, 48):
        s = SweepSettings(record_periods=rp)
        res[rp] = (sweep_table(P, "up", s if rp != 50 else None), sweep_table(P, "down", s if rp != 50 else None))
    rows = []
    fig, ax = plt().subplots(figsize=(10, 4.8), constrained_layout=True)
    for rp, (u, d) in res.items():
        m = u.merge(d, on="omega_h", suffixes=("_u", "_d"))
        # same branch: both sweep end states period-1 and both meshes' ODTE within 2 %
        same = (
            (m.period_multiple_u == 1)
            & (m.period_multiple_d == 1)
            & (rel(m.odte1_um_u, m.odte1_um_d) < 0.02)
            & (rel(m.odte2_um_u, m.odte2_um_d) < 0.02)
        )
        for metric in ("kv1", "odte1_um", "rms_dte1_um", "kv2", "odte2_um", "osc_windup_mrad"):
            r_ = rel(m[f"{metric}_u"][same], m[f"{metric}_d"][same])
            rows.append(
                {
                    "record_periods": rp,
                    "metric": metric,
                    "points_same_branch": int(same.sum()),
                    "max_rel": r_.max(),
                    "p90_rel": np.quantile(r_, 0.9),
                    "median_rel": np.median(r_),
                    "points_over_1e_4": int((r_ > 1e-4).sum()),
                }
            )
        for metric, mk in (("kv1", "o"), ("odte2_um", "x")):
            ax.semilogy(
                m.omega_h[same],
                rel(m[f"{metric}_u"][same], m[f"{metric}_d"][same]) + 1e-16,
                mk,
                ms=3,
                label=f"{metric}, record {rp} periods",
            )
    tab = pd.DataFrame(rows)
    tab.to_csv(DATA / "record_window.csv", index=False, float_format="%.6g")
    print(tab.to_string(index=False, float_format=lambda x: f"{x:.3g}"))
    for _, r in tab.iterrows():
        note(
            f"updown_record{r.record_periods}_{r.metric}",
            (
                float(f"{r.max_rel:.3g}"),
                float(f"{r.p90_rel:.3g}"),
                float(f"{r.median_rel:.3g}"),
                int(r.points_over_1e_4),
                int(r.points_same_branch),
            ),
        )
    ax.axhline(1e-4, color="k", lw=0.8)
    ax.set_xlabel(XLABEL)
    ax.set_ylabel("|up - down| / down (-)")
    ax.set_title("Up vs down sweep at points where both are period-1 on the same branch")
    ax.grid(True, alpha=0.3, which="both")
    ax.legend(fontsize=7, ncol=2)
    savefig(fig, "record_window.png")


def section_step() -> None:
    log("step halving: full standard sweeps, n and 2n steps per mesh period")
    rows = []
    cols = ["rms_dte1_um", "odte1_um", "kv1", "rms_windup_mrad", "osc_windup_mrad", "kv2"]
    fig, ax = plt().subplots(figsize=(10, 4.8), constrained_layout=True)
    for direction in ("up", "down"):
        a = sweep_table(P, direction)
        b = sweep(P, direction, settings=SweepSettings(step_refinement=2)).to_dataframe()
        periodic = (a.period_multiple > 0).to_numpy()
        for c in cols:
            r_ = rel(b[c], a[c])
            rows.append(
                {
                    "direction": direction,
                    "metric": c,
                    "max_periodic": r_[periodic].max(),
                    "median_periodic": np.median(r_[periodic]),
                    "max_nonperiodic": r_[~periodic].max(),
                    "median_nonperiodic": np.median(r_[~periodic]),
                    "periodic_points": int(periodic.sum()),
                }
            )
        worst = np.max(np.column_stack([rel(b[c], a[c]) for c in cols[:4]]), axis=1)
        ax.semilogy(
            a.omega_h[periodic],
            worst[periodic] + 1e-16,
            "o" if direction == "up" else "s",
            ms=3,
            mfc="none",
            color="C0",
            label=f"{direction}: periodic points",
        )
        ax.semilogy(
            a.omega_h[~periodic],
            worst[~periodic] + 1e-16,
            "x" if direction == "up" else "+",
            ms=4,
            color="C3",
            label=f"{direction}: not periodic",
        )
    tab = pd.DataFrame(rows)
    tab.to_csv(DATA / "step_halving.csv", index=False, float_format="%.6g")
    print(tab.to_string(index=False, float_format=lambda x: f"{x:.3g}"))
    for _, r in tab.iterrows():
        note(
            f"step_{r.direction}_{r.metric}",
            (
                float(f"{r.max_periodic:.3g}"),
                float(f"{r.median_periodic:.3g}"),
                float(f"{r.max_nonperiodic:.3g}"),
                float(f"{r.median_nonperiodic:.3g}"),
            ),
        )
    ax.axhline(5e-3, color="k", lw=0.8, label="0.5 % (docs/model.md)")
    ax.set_xlabel(XLABEL)
    ax.set_ylabel("largest rel. change of RMS DTE1, ODTE1, Kv1, RMS windup")
    ax.set_title("Step halving (n -> 2n steps per mesh period), full standard sweeps")
    ax.grid(True, alpha=0.3, which="both")
    ax.legend(fontsize=7, ncol=3)
    savefig(fig, "step_halving.png")


def section_nonlinear() -> None:
    from twospeed.analysis.nonlinear import bifurcation_diagram, time_history
    from twospeed.plotting import plot_bifurcation, plot_phase_portrait

    res = {}
    for direction in ("up", "down"):
        log(f"bifurcation diagram ({direction}): classification + Lyapunov exponent of every sweep point (~60-90 s)")
        r = bifurcation_diagram(P, direction, progress=True)
        res[direction] = r
        r.to_csv(DATA / f"bifurcation_{direction}.csv", sections=None)
        sec = r.sections_dataframe("common")  # compact: the plotted coordinate only
        keep = [c for c in sec.columns if c in ("omega_h", "dte1_m", "dte1_um")]
        sec[keep].to_csv(DATA / f"bifurcation_{direction}_sections.csv", index=False, float_format="%.7g")
        note(f"bif_{direction}_wall_s", round(r.wall_time_s, 1))
        note(f"bif_{direction}_counts", r.counts())
        note(f"bif_{direction}_ranges", [(lab, a, b, n) for lab, a, b, n in r.ranges()])
        df = r.to_dataframe()
        ch = df[df.kind == "chaotic"]
        if len(ch):
            note(f"bif_{direction}_chaotic_omega_h", [float(x) for x in ch.omega_h])
            note(
                f"bif_{direction}_chaotic_lyapunov_range",
                (round(ch.lyapunov_per_s.min(), 1), round(ch.lyapunov_per_s.max(), 1)),
            )
            note(
                f"bif_{direction}_chaotic_lyap_per_mesh_period",
                (round(ch.lyapunov_per_mesh_period.min(), 3), round(ch.lyapunov_per_mesh_period.max(), 3)),
            )
        # compare with what the sweep alone suggests (sweep end state not periodic)
        sw = sweep_table(P, direction)
        m = df.merge(sw[["omega_h", "period_multiple"]], on="omega_h")
        nonper = m.period_multiple == 0
        note(f"bif_{direction}_sweep_nonperiodic_points", int(nonper.sum()))
        note(f"bif_{direction}_sweep_nonperiodic_by_kind", m[nonper].kind.value_counts().to_dict())
        note(f"bif_{direction}_chaotic_and_sweep_periodic", int(((m.kind == "chaotic") & ~nonper).sum()))
    fig = plot_bifurcation(
        [res["up"], res["down"]],
        coordinate="dte1_um",
        per="common",
        title="Standard set: common-section DTE1 and largest Lyapunov exponent, every sweep point",
    )
    savefig(fig, "bifurcation_diagram.png")
    # phase portraits: the most chaotic point and a period-1 point near resonance
    up = res["up"]
    df = up.to_dataframe()
    picks = []
    ch = df[df.kind == "chaotic"]
    if len(ch):
        picks.append(int(ch.lyapunov_per_s.idxmax()))
    sub = df[df.kind == "subharmonic"]
    if len(sub):
        picks.append(int(sub.index[len(sub) // 2]))
    if len(ch):
        c = up.points[int(ch.lyapunov_per_s.idxmax())]
        from twospeed.analysis.nonlinear import poincare_section

        sec = poincare_section(
            P,
            c.omega_h,
            state=c.final_state,
            period_index=c.final_period_index,
            points=600,
            per="common",
            transient_periods=0,
        )
        x, v = sec.elastic[:, 0] * 1e6, sec.elastic[:, 5] * 1e3
        band = x > np.median(x)
        fig, axes = plt().subplots(1, 2, figsize=(10, 4.2), constrained_layout=True)
        for ax, sel, name in ((axes[0], ~band, "band A"), (axes[1], band, "band B")):
            ax.plot(x[sel], v[sel], ".", ms=2.5, color="C3")
            ax.set_xlabel("DTE pair 12 (um)")
            ax.set_ylabel("DTE rate pair 12 (mm/s)")
            ax.set_title(f"{name}: {int(sel.sum())} points, spread {np.ptp(x[sel]) * 1e3:.0f} nm")
            ax.grid(True, alpha=0.3)
        fig.suptitle(
            f"Common section (1 point per 16 mesh periods), omega_h = {c.omega_h:g}, 600 points:\n"
            f"two-band chaotic attractor, lambda = {c.lyapunov_per_s:.0f} 1/s",
            fontsize=10,
        )
        savefig(fig, f"chaotic_section_{c.omega_h:.2f}.png")
        note(
            "chaotic_section_band_spread_nm",
            (round(float(np.ptp(x[~band])) * 1e3, 1), round(float(np.ptp(x[band])) * 1e3, 1)),
        )
        note("chaotic_section_band_gap_um", round(float(x[band].mean() - x[~band].mean()), 3))
    for i in picks:
        c = up.points[i]
        hist = time_history(P, c.omega_h, state=c.final_state, period_index=c.final_period_index, periods=16 * 16)
        from twospeed.analysis.nonlinear import poincare_section

        sec = poincare_section(
            P,
            c.omega_h,
            state=c.final_state,
            period_index=c.final_period_index,
            points=16 * 64,
            per="mesh",
            transient_periods=0,
        )
        fig = plot_phase_portrait(
            hist,
            sec,
            title=f"up sweep, omega_h = {c.omega_h:g}: {c.kind}"
            f"{' period ' + str(c.period_common) if c.period_common else ''}, "
            f"lambda = {c.lyapunov_per_s:.3g} 1/s",
        )
        savefig(fig, f"phase_portrait_{c.omega_h:.2f}.png")
        note(f"phase_portrait_{c.omega_h:.2f}", (c.kind, c.period_common, round(c.lyapunov_per_s, 2)))


def section_continuation() -> None:
    from twospeed.analysis.frequency_response import continue_response
    from twospeed.analysis.protocol import SweepSettings as SS
    from twospeed.plotting import plot_multipliers, plot_response

    log("continuation 0.1 <= omega_h <= 2.5 (warm-up first, then timed)")
    continue_response(P, omega_h_start=0.8, omega_h_stop=0.82, seed_from_sweeps=False)
    res = continue_response(P, omega_h_start=0.1, omega_h_stop=2.5, grid=SS(), seed_from_sweeps=True)
    note("cont_wall_s", round(res.wall_time_s, 1))
    note("cont_evaluations", res.evaluations)
    res.to_csv(DATA / "continuation.csv")
    br = []
    for b in res.branches:
        br.append(
            {
                "branch": b.index,
                "multiple": b.multiple,
                "orbits": len(b.points),
                "omega_h_min": b.lam.min(),
                "omega_h_max": b.lam.max(),
                "stable_orbits": int(b.stable.sum()),
                "parent": b.parent,
                "stop_reason": b.stop_reason,
            }
        )
    brt = pd.DataFrame(br)
    brt.to_csv(DATA / "continuation_branches.csv", index=False, float_format="%.6g")
    print(brt.to_string(index=False))
    bt = res.bifurcation_table()
    cols = [
        "kind",
        "branch",
        "omega_h",
        "critical_multiplier_re",
        "critical_multiplier_im",
        "critical_multiplier_abs",
        "odte1_um",
        "odte2_um",
        "kv1",
        "child_branch",
        "changes_stability",
    ]
    print(bt[cols].to_string(index=False, float_format=lambda x: f"{x:.5g}"))
    note("cont_branches", len(res.branches))
    note("cont_bifurcations", len(res.bifurcations))
    note("cont_bif_kinds", bt.kind.value_counts().to_dict())
    solid = bt[(bt.omega_h >= 0.72)]
    note(
        "cont_bif_above_0_72",
        [
            (
                r.kind,
                round(r.omega_h, 4),
                r.branch,
                round(abs(complex(r.critical_multiplier_re, r.critical_multiplier_im)), 3),
            )
            for r in solid.itertuples()
        ],
    )
    low = bt[bt.omega_h < 0.72]
    note("cont_bif_below_0_72", len(low))
    note("cont_bif_below_0_72_near_zero_multiplier", int((low.critical_multiplier_abs < 0.2).sum()))
    note("cont_stop_reasons", brt.stop_reason.value_counts().to_dict())

    up, down = standard_sweeps()
    # jumps of the sweeps vs bifurcations; a candidate step whose two points lie on one stable segment of a
    # continued branch is a steep part of the curve (the superharmonic wiggles below 0.25), not a jump
    segments = _stable_segments(res)
    for name, df in (("up", up), ("down", down)):
        out, steep = [], []
        rows = df.set_index("omega_h")
        for a, b, _metric, _change in jumps(df):
            if _joined(segments, rows.loc[a], rows.loc[b]):
                steep.append((a, b))
                continue
            mid = 0.5 * (a + b)
            seen = bt[bt.changes_stability]  # what a sweep can meet
            dist = np.abs(seen.omega_h.to_numpy() - mid)
            k = int(np.argmin(dist))
            out.append((a, b, seen.kind.iloc[k], round(float(seen.omega_h.iloc[k]), 4), round(float(dist[k]), 4)))
        note(f"cont_{name}_jumps_nearest_bifurcation", out)
        note(f"cont_{name}_jump_candidates_on_one_stable_segment", steep)
    # stable branches against periodic sweep points
    for name, df in (("up", up), ("down", down)):
        errs = []
        for _, row in df[df.period_multiple > 0].iterrows():
            best = np.inf
            for b in res.branches:
                if row.period_multiple % b.multiple:  # a period-1 orbit also repeats after 2 and 4 periods
                    continue
                lam, val, st = b.lam, b.column("odte1_um"), b.stable
                for i in range(len(lam) - 1):
                    if st[i] and st[i + 1] and min(lam[i], lam[i + 1]) <= row.omega_h <= max(lam[i], lam[i + 1]):
                        f = 0.0 if lam[i + 1] == lam[i] else (row.omega_h - lam[i]) / (lam[i + 1] - lam[i])
                        v = val[i] + f * (val[i + 1] - val[i])
                        best = min(best, abs(v - row.odte1_um) / row.odte1_um)
            errs.append(best)
        errs = np.array(errs)
        labels = df[df.period_multiple > 0].period_multiple.to_numpy()
        on1 = [
            (float(w), int(k))
            for w, k, e in zip(df[df.period_multiple > 0].omega_h, labels, errs)
            if k > 1 and e < 0.01
        ]
        note(f"cont_{name}_sweep_label_2_or_4_but_on_period1_branch", len([1 for w, k in on1 if _on_p1(res, w)]))
        note(f"cont_{name}_periodic_points_on_stable_branch_1pct", (int((errs < 0.01).sum()), len(errs)))
        note(f"cont_{name}_periodic_points_median_rel", float(f"{np.median(errs[np.isfinite(errs)]):.3g}"))
    sw = [_as_sweep(up, "up"), _as_sweep(down, "down")]
    fig = plot_response(
        res,
        "odte1_um",
        sweeps=sw,
        title="Continuation, pair 12 ODTE: stable solid, unstable dashed; sweeps: up dots, down +",
    )
    savefig(fig, "continuation_odte1.png")
    fig = plot_response(res, "odte2_um", sweeps=sw, title="Continuation, pair 34 ODTE: stable solid, unstable dashed")
    savefig(fig, "continuation_odte2.png")
    for metric, lo, hi, stem in (
        ("odte2_um", 0.55, 1.26, "continuation_detail_odte2.png"),
        ("kv1", 0.78, 1.26, "continuation_detail_kv1.png"),
    ):
        fig = plot_response(
            res,
            metric,
            sweeps=sw,
            title=f"Continuation detail {lo} <= omega_h <= {hi}: {plotting.METRIC_LABELS[metric]}",
        )
        ax = fig.axes[0]
        ax.set_xlim(lo, hi)
        vals = [b.column(metric)[(b.lam >= lo) & (b.lam <= hi)] for b in res.branches]
        vals = np.concatenate([v[np.isfinite(v)] for v in vals if len(v)])
        ax.set_ylim(0.95 * vals.min(), 1.05 * vals.max())
        savefig(fig, stem)
    fig = plot_multipliers(res)
    savefig(fig, "continuation_multipliers.png")
    _attractors_and_landing(res)


def _match_branch(res, omega_h: float, row, rel_tol: float = 0.01) -> int | None:
    """The continued branch with a stable orbit within 0.006 of omega_h whose ODTE1 and Kv1 match row's."""
    best, found = np.inf, None
    for b in res.branches:
        lam, st = b.lam, b.stable
        o1, k1 = b.column("odte1_um"), b.column("kv1")
        near = np.flatnonzero(st & (np.abs(lam - omega_h) <= 0.006))
        for i in near:
            d = max(abs(o1[i] - row["odte1_um"]) / row["odte1_um"], abs(k1[i] - row["kv1"]) / row["kv1"])
            if d < best:
                best, found = d, b.index
    return found if best <= rel_tol else None


def _attractors_and_landing(res) -> None:
    from twospeed.analysis.attractors import AttractorSettings, attractor_survey, default_seed_grid

    grid = default_seed_grid(0.1, 2.5)
    settings = AttractorSettings()
    log(f"attractor search at {len(grid)} omega_h: rest + {settings.samples} sampled mesh states each")
    survey = attractor_survey(P, grid, settings=settings, progress=True)
    table = survey.to_dataframe()
    table["branch"] = [_match_branch(res, r.omega_h, r._asdict()) for r in table.itertuples()]
    table.to_csv(DATA / "attractors.csv", index=False, float_format="%.6g")
    note("attractors_per_omega_h", {float(w): int(n) for w, n in table.groupby("omega_h").size().items()})
    multi = table.groupby("omega_h").size()
    note("attractors_coexisting_omega_h", [float(w) for w in multi[multi > 1].index])
    note("attractors_unresolved_fraction", {float(s.omega_h): round(s.unresolved / (s.samples + 1), 2)
                                            for s in survey.sets if s.unresolved})
    log("fresh-start sweep: which branch a start from rest lands on")
    fresh = sweep(P, "up", fresh=True)
    landed = [_match_branch(res, r["omega_h"], r) for r in fresh.rows]
    fdf = fresh.to_dataframe()
    fdf["branch"] = landed
    fdf.to_csv(DATA / "fresh_start_landing.csv", index=False, float_format="%.6g")
    counts = pd.Series([-1 if b is None else b for b in landed]).value_counts().to_dict()
    note("landing_counts_by_branch", {int(k): int(v) for k, v in counts.items()})
    fig = plotting.plot_landing(res, fresh, landed, "kv1",
                                title="Start from rest (400 transient periods) at every omega_h: the stable branch "
                                      "it lands on (Kv, pair 1)")
    savefig(fig, "landing_from_rest.png")
    # every stable branch: its stable omega_h ranges, largest Kv1, basin fraction where the search measured it
    rows = []
    for b in res.branches:
        segs = [b.lam[s] for s in res.stable_segments(b)]
        if not segs:
            continue
        found = table[table.branch == b.index]
        rows.append({"branch": b.index, "period_multiple": b.multiple,
                     "stable_ranges": "; ".join(f"{x.min():.3f}-{x.max():.3f}" for x in segs if len(x) > 1),
                     "kv1_max_stable": float(np.nanmax(np.concatenate([b.column("kv1")[s]
                                                                       for s in res.stable_segments(b)]))),
                     "odte1_max_stable_um": float(np.nanmax(np.concatenate([b.column("odte1_um")[s]
                                                                            for s in res.stable_segments(b)]))),
                     "found_by_search_at": ", ".join(f"{w:g}" for w in found.omega_h),
                     "basin_fraction": ", ".join(f"{f:.2f}" for f in found.basin_fraction),
                     "from_rest_at": ", ".join(f"{w:g}" for w in found.omega_h[found.from_rest.astype(bool)]),
                     "stop_reason": b.stop_reason})
    stable = pd.DataFrame(rows)
    stable.to_csv(DATA / "stable_branches.csv", index=False, float_format="%.4g")
    print(stable.to_string(index=False))

    for r in rows:
        note(f"stable_branch[{r['branch']}]", {k: r[k] for k in ("period_multiple", "stable_ranges", "kv1_max_stable",
                                                                 "found_by_search_at", "basin_fraction")})
    for omega_h in (1.3, 1.7):
        at = table[np.isclose(table.omega_h, omega_h)]
        note(f"attractors_at_{omega_h}", [(round(r.odte1_um, 2), round(r.kv1, 3), round(r.basin_fraction, 2),
                                           bool(r.from_rest)) for r in at.itertuples()])


def _stable_segments(res) -> list[pd.DataFrame]:
    """The stable runs of every branch (``ContinuationResult.stable_segments``), split where omega_h turns
    (a non-smooth fold can pass without a change of stability), sorted by omega_h."""
    out = []
    for b in res.branches:
        df = b.to_dataframe()
        turn = np.r_[False, np.diff(np.sign(np.diff(df.omega_h.to_numpy()))) != 0, False]
        for run in res.stable_segments(b):
            starts = [run.start] + [i for i in range(run.start, run.stop) if turn[i]] + [run.stop]
            for lo, hi in zip(starts[:-1], starts[1:]):
                if hi - lo > 1:
                    out.append(df.iloc[lo:hi].sort_values("omega_h"))
    return out


def _joined(segments: list[pd.DataFrame], a: pd.Series, b: pd.Series, rel: float = 0.01) -> bool:
    """Whether one stable segment passes both sweep points (ODTE1 and Kv1 within rel)."""
    for seg in segments:
        w = seg.omega_h.to_numpy()
        if not (w[0] <= min(a.name, b.name) and max(a.name, b.name) <= w[-1]):
            continue
        if all(abs(np.interp(pt.name, w, seg[m].to_numpy()) - pt[m]) <= rel * abs(pt[m])
               for pt in (a, b) for m in ("odte1_um", "kv1")):
            return True
    return False


def _on_p1(res, omega_h: float) -> bool:
    """Whether a stable period-1 branch passes omega_h (used to tell mislabelled sweep points)."""
    return any(
        b.multiple == 1
        and any(
            min(a.lam, c.lam) <= omega_h <= max(a.lam, c.lam) and a.stable and c.stable
            for a, c in zip(b.points[:-1], b.points[1:])
        )
        for b in res.branches
    )


class _AsSweep:
    def __init__(self, df, direction):
        self.df, self.direction = df, direction

    def column(self, name):
        return self.df[name].to_numpy()


def _as_sweep(df, direction):
    return _AsSweep(df, direction)


def _scenario_copy(src: Path, folder: Path, replace: dict[str, str] | None = None) -> Path:
    """A copy of a scenario file with absolute FMU paths (and optional text replacements)."""
    text = src.read_text()
    text = re.sub(r'path = "\.\./dist/', f'path = "{ROOT / "dist"}/', text)
    for a, b in (replace or {}).items():
        if a not in text:
            raise RuntimeError(f"{src.name}: {a!r} not found")
        text = text.replace(a, b)
    dst = folder / src.name
    dst.write_text(text)
    return dst


def _run(scenario: Path, out: Path):
    from twospeed.cosim.runner import run_scenario

    if out.exists():
        shutil.rmtree(out)  # the runner resumes from checkpoints: start clean
    t = time.perf_counter()
    rep = run_scenario(scenario, out, progress=False)
    log(f"  {scenario.name}: {time.perf_counter() - t:.1f} s, failures {rep.failures or 'none'}")
    if rep.failures:
        raise RuntimeError(f"{scenario}: {rep.failures}")
    return rep


def ensure_fmus() -> None:
    need = ["TwoSpeedTransmission.fmu", "TurboshaftEngine.fmu", "MainRotor.fmu"]
    if not all((ROOT / "dist" / n).exists() for n in need):
        log("building the FMUs (build_fmu.py)")
        subprocess.run([sys.executable, str(ROOT / "build_fmu.py")], cwd=ROOT, check=True)


def section_fmu(tmp: Path) -> None:
    ensure_fmus()
    log("FMU-driven stepped sweep (scenarios/standard_sweep.toml) against the library sweep")
    rep = _run(_scenario_copy(ROOT / "scenarios" / "standard_sweep.toml", tmp), tmp / "standard_sweep")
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
                    "max_all": r_.max(),
                    "median_all": np.median(r_),
                    "max_periodic": r_[periodic].max(),
                    "median_periodic": np.median(r_[periodic]),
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
    tab.to_csv(DATA / "fmu_vs_library.csv", index=False, float_format="%.6g")
    print(tab.to_string(index=False, float_format=lambda x: f"{x:.3g}"))
    for _, r in tab.iterrows():
        note(
            f"fmu_{r.direction}_{r.metric}",
            (
                float(f"{r.max_periodic:.3g}"),
                float(f"{r.median_periodic:.3g}"),
                float(f"{r.max_all:.3g}"),
                float(f"{r.median_all:.3g}"),
                int(r.points_over_2pct),
            ),
        )

    log("run-up and run-down (scenarios/runup.toml, rundown.toml)")
    frames = []
    for name in ("runup", "rundown"):
        rep = _run(_scenario_copy(ROOT / "scenarios" / f"{name}.toml", tmp), tmp / name)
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
        # envelope: the largest force over 40 output rows (20 ms, 1.3 % of the ramp)
        axes[0].plot(
            g.omega_h,
            g.max_force1_N.rolling(40, center=True).max(),
            lw=1.0,
            color=c,
            label=f"{name} (FMU, 2 s ramp), max over 20 ms",
        )
        axes[1].plot(
            g.omega_h,
            g.max_force2_N.rolling(40, center=True).max(),
            lw=1.0,
            color=c,
            label=f"{name} (FMU, 2 s ramp), max over 20 ms",
        )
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


def _system_metrics(df: pd.DataFrame, tag: str) -> None:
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


def section_system(tmp: Path) -> None:
    ensure_fmus()
    log("system run-up (scenarios/system_runup.toml)")
    rep = _run(_scenario_copy(ROOT / "scenarios" / "system_runup.toml", tmp), tmp / "system_runup")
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
        sc = _scenario_copy(src, folder, {'clutch_law = "sprag"': f'clutch_law = "{law}"'})
        rep = _run(sc, folder / "out")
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


def section_bench() -> None:
    for script, args in (("bench_core.py", ["--no-ivp"]), ("bench_fmu.py", [])):
        log(f"benchmark {script}")
        proc = subprocess.run(
            [sys.executable, str(ROOT / "benchmarks" / script), *args],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=1800,
        )
        text = proc.stdout + (f"\n[stderr]\n{proc.stderr[-2000:]}" if proc.returncode else "")
        (DATA / f"bench_{Path(script).stem}.txt").write_text(text)
        print(text)


SECTIONS = [
    "checks",
    "standard",
    "studies",
    "clutch_line",
    "velocity",
    "transient",
    "record_window",
    "step",
    "nonlinear",
    "continuation",
    "claims",
    "figures",
    "fmu",
    "system",
    "bench",
]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", default="", help=f"comma-separated sections out of {', '.join(SECTIONS)}")
    ap.add_argument("--no-bench", action="store_true", help="skip the benchmark scripts")
    args = ap.parse_args()
    chosen = [s for s in args.only.split(",") if s] or [s for s in SECTIONS if not (s == "bench" and args.no_bench)]
    bad = [s for s in chosen if s not in SECTIONS]
    if bad:
        ap.error(f"unknown section(s) {bad}; allowed: {SECTIONS}")
    DATA.mkdir(parents=True, exist_ok=True)
    FIG.mkdir(parents=True, exist_ok=True)
    numbers_path = DATA / "numbers.json"
    if args.only and numbers_path.exists():
        NUMBERS.update(json.loads(numbers_path.read_text()))
    log(f"sections: {', '.join(chosen)}; load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    with tempfile.TemporaryDirectory(prefix="twospeed_report_") as tmpdir:
        tmp = Path(tmpdir)
        for name in chosen:
            t = time.perf_counter()
            fn = globals()[f"section_{name}"]
            fn(tmp) if name in ("fmu", "system") else fn()
            NUMBERS[f"section_wall_s[{name}]"] = round(time.perf_counter() - t, 1)
            numbers_path.write_text(json.dumps(NUMBERS, indent=1, default=str))
    NUMBERS["total_wall_s"] = round(time.perf_counter() - T0, 1)
    numbers_path.write_text(json.dumps(NUMBERS, indent=1, default=str))
    log(
        f"done: docs/data/numbers.json, {len(list(FIG.glob('*.png')))} figures, "
        f"{sum(f.stat().st_size for f in FIG.glob('*.png')) / 1e6:.2f} MB"
    )


if __name__ == "__main__":
    main()
