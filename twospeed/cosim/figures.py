"""Figures of scenario runs, composed from :mod:`twospeed.plotting` (which alone imports matplotlib)."""

from __future__ import annotations

import re
from collections.abc import Mapping, Sequence
from pathlib import Path

from .. import plotting
from ..model.parameters import Parameters
from .scenario import Scenario

__all__ = ["scenario_figures", "system_figure", "RUNUP_PANELS", "RUNUP_LABELS", "SMOOTHING_S", "SYSTEM_SMOOTHING_S"]

SMOOTHING_S = 15e-3
"""Window (s) of the running max (forces) and means drawn for time histories: a common period (16 mesh periods)
or more, so that a force oscillating at mesh frequency is drawn as its envelope, not as a filled band."""

RUNUP_PANELS: tuple[tuple[tuple[str, ...], str], ...] = (
    (("omega_1_rad_s", "omega_rigid_rad_s"), "speed (rad/s)"),
    (("max_force1_N", "max_force2_N"), "largest mesh force (N)"),
    (("rms_dte1_um", "rms_dte2_um"), "RMS DTE (µm)"),
    (("clutch_windup_rad",), "clutch windup (mrad)"),
    (("contact_loss1", "contact_loss2", "overrun"), "time fraction (-)"),
)
RUNUP_LABELS: dict[str, str] = {
    "omega_1_rad_s": "gear 1", "omega_rigid_rad_s": "rigid-body speed at gear 1",
    "max_force1_N": "pair 12", "max_force2_N": "pair 34", "rms_dte1_um": "pair 12", "rms_dte2_um": "pair 34",
    "clutch_windup_rad": "clutch windup", "contact_loss1": "contact loss, pair 12",
    "contact_loss2": "contact loss, pair 34", "overrun": "clutch overrunning",
}
_SCALES = {"clutch_windup_rad": 1e3}
_WINDOW_MAX = ("max_force1_N", "max_force2_N")
_WINDOW_RMS = ("rms_dte1_um", "rms_dte2_um")
_WINDOW_MEAN = ("contact_loss1", "contact_loss2", "overrun")

SYSTEM_SMOOTHING_S = 0.1
"""Window (s) of the running maximum of forces in a system run (seconds long): the envelope, not the band."""
#: FMI unit -> (unit drawn, scale to it), for the units our FMUs declare.
_DRAWN_UNITS: dict[str, tuple[str, float]] = {"rad": ("mrad", 1e3), "N.m": ("N m", 1.0)}
#: Unit drawn -> the quantity named on its panel.
_QUANTITIES: dict[str, str] = {"rad/s": "speed", "N m": "torque", "N": "force", "mrad": "angle", "-": "state"}
#: Where a variable description's qualifiers start: its short form ends there.
_QUALIFIER = re.compile(r" \(|: | over the last ")


def _window_rows(table) -> int:
    dt = float(table["time_s"].diff().median()) if len(table) > 1 else 1.0
    return max(1, int(round(SMOOTHING_S / dt)))


def _smoothed(table, *, group: str | None, maxima: Sequence[str] = _WINDOW_MAX, rms: Sequence[str] = _WINDOW_RMS,
              means: Sequence[str] = _WINDOW_MEAN):
    """The table with its interval statistics combined over SMOOTHING_S windows (per group when given)."""
    rows = _window_rows(table)
    out = table.copy()
    groups = out.groupby(group, sort=False) if group else None

    def apply(col: str, fn) -> None:
        out[col] = groups[col].transform(fn) if groups is not None else fn(out[col])

    for col in (c for c in maxima if c in out):
        apply(col, lambda s: s.rolling(rows, min_periods=1).max())
    for col in (c for c in rms if c in out):
        apply(col, lambda s: (s**2).rolling(rows, min_periods=1).mean() ** 0.5)
    for col in (c for c in means if c in out):
        apply(col, lambda s: s.rolling(rows, min_periods=1).mean())
    return out


def _without_zero_columns(table, panels):
    """Panels with their all-zero columns dropped, and panels left empty removed (nothing to read there)."""
    kept = []
    for columns, label in panels:
        live = tuple(c for c in columns if c in table and (table[c] != 0).any())
        if live:
            kept.append((live, label))
    return kept


def scenario_figures(scenario: Scenario, table, out: Path, *,
                     variants: Mapping[str, Parameters] | None = None) -> list[Path]:
    """PNG figures of a sweep, run-up or study table (long format: variant, table, columns).

    ``variants``: the parameters of each variant label (default: the scenario's for every label).
    """
    if variants is None:
        variants = {str(label): scenario.params for label in table["variant"].unique()}
    paths: list[Path] = []
    if "time_s" not in table:  # a sweep table: one row per point
        frame = table.assign(direction=table["table"].str.replace("sweep_", "", regex=False))
        curves = plotting.frame_curves(frame)
        heading = f"{scenario.title}\n{plotting.parameter_set_text(variants.values())}"
        for metric in plotting.METRIC_LABELS:
            label = plotting.RELATIVE_LABELS.get(metric, plotting.METRIC_LABELS[metric])
            fig = plotting.plot_sweeps(curves, metric, variants=variants, title=f"{heading}: {label}")
            paths.append(plotting.save(fig, out / f"{metric}.png"))
        return paths
    table = _smoothed(table, group="variant")
    heading = f"{scenario.title}\n{plotting.parameter_set_text(variants.values())}; forces, DTE and fractions " \
              f"over {SMOOTHING_S * 1e3:g} ms windows"
    group = "variant" if table["variant"].nunique() > 1 else None
    fig = plotting.plot_time_history(table, _without_zero_columns(table, RUNUP_PANELS), title=heading, group=group,
                                     labels=RUNUP_LABELS, scales=_SCALES)
    paths.append(plotting.save(fig, out / "runup_time.png"))
    fig = plotting.plot_time_history(table, _without_zero_columns(table, RUNUP_PANELS[1:3]), x="omega_h",
                                     group=group, x_label=plotting.OMEGA_H_LABEL, labels=RUNUP_LABELS,
                                     title=f"{heading}: against speed")
    paths.append(plotting.save(fig, out / "runup_omega_h.png"))
    return paths


def _variable_texts(scenario: Scenario) -> dict[str, tuple[str, str]]:
    """'fmu.variable' -> (description without its unit, FMI unit or "-"), from each FMU's model description."""
    from fmpy import read_model_description

    texts: dict[str, tuple[str, str]] = {}
    for ref in scenario.fmus:
        for v in read_model_description(str(ref.path)).modelVariables:
            text = _QUALIFIER.split(re.sub(r"\s*\[[^\]]*\]\s*$", "", v.description or v.name))[0]
            texts[f"{ref.name}.{v.name}"] = (text, v.unit or "-")
    return texts


def system_figure(scenario: Scenario, table, path: Path) -> Path:
    """A system run's outputs, one panel per unit (speeds, torques, forces, angles), named by the FMUs' own
    descriptions; outputs constant over the run are stated in the title instead of drawn.

    Forces (N) are drawn as their running maximum over SYSTEM_SMOOTHING_S: the envelope of a force that
    oscillates at mesh frequency, which the recorded points would otherwise fill in as a solid band.
    """
    texts = _variable_texts(scenario)
    panels: dict[str, list[str]] = {}
    labels: dict[str, str] = {}
    scales: dict[str, float] = {}
    constant = []
    for col in (c for c in table.columns if c != "time_s"):
        text, unit = texts.get(col, (col, "-"))
        fmu = col.split(".", 1)[0]
        if table[col].nunique() == 1:
            constant.append(f"{fmu}: {text[:1].lower()}{text[1:]} = {table[col].iloc[0]:g}")
            continue
        drawn, scale = _DRAWN_UNITS.get(unit, (unit, 1.0))
        panels.setdefault(drawn, []).append(col)
        labels[col] = f"{fmu}: {text}"
        scales[col] = scale
    forces = panels.get("N", [])
    if forces:
        rows = max(1, int(round(SYSTEM_SMOOTHING_S / float(table["time_s"].diff().median()))))
        table = table.assign(**{c: table[c].rolling(rows, min_periods=1).max() for c in forces})
        for col in forces:
            labels[col] += f", largest in {SYSTEM_SMOOTHING_S * 1e3:g} ms"
    layout = [(tuple(cols), f"{_QUANTITIES.get(unit, 'value')} ({unit})") for unit, cols in panels.items()]
    title = scenario.title + (f"\nthroughout: {'; '.join(constant)}" if constant else "")
    fig = plotting.plot_time_history(table, layout, title=title, labels=labels, scales=scales)
    return plotting.save(fig, path)
