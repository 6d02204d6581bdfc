"""Figures of sweeps, studies and the linear model: the only package that imports matplotlib (lazily).

``plot_metric`` draws one metric against omega_h, one colour per variant,
up sweeps solid and down sweeps dashed (the seed's figures 3-16);
``plot_study`` writes one such figure per metric plus an overview;
``plot_campbell`` draws the mesh harmonics against the natural frequencies;
``plot_time_history`` stacks time series (run-ups, systems);
``plot_bifurcation`` / ``plot_phase_portrait`` draw the nonlinear-dynamics
results of :mod:`twospeed.analysis.nonlinear` (Poincare points coloured by kind,
Lyapunov exponents); ``plot_response`` / ``plot_multipliers`` draw
continuation branches of :mod:`twospeed.analysis.continuation` (stable solid, unstable
dashed, bifurcations marked, sweeps overlaid). The attractor atlas's figures are in :mod:`.atlas`.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..model.eigen import modes
from ..model.parameters import Parameters

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from ..analysis.continuation import Branch, ContinuationResult
    from ..analysis.nonlinear import BifurcationResult, PoincareSection, Section, TimeHistory
    from ..analysis.results import StudyResult, SweepResult

__all__ = [
    "METRIC_LABELS", "RELATIVE_LABELS", "OMEGA_H_LABEL", "plot_metric", "plot_study", "plot_sweeps", "plot_campbell",
    "plot_time_history", "frame_curves", "save", "add_sweep_legend", "parameter_set_text", "static_windup_mrad",
    "COORDINATES", "KIND_COLORS", "plot_bifurcation", "plot_phase_portrait",
    "BIFURCATION_MARKERS", "plot_response", "plot_multipliers", "plot_paper_figure", "plot_landing",
]

#: Metric column -> axis label with unit (the seed's figures 3-16).
METRIC_LABELS: dict[str, str] = {
    "rms_dte1_um": "RMS DTE, pair 12 (µm)",
    "odte1_um": "ODTE, pair 12 (µm)",
    "kv1": "dynamic load factor Kv, pair 12 (-)",
    "rms_dte2_um": "RMS DTE, pair 34 (µm)",
    "odte2_um": "ODTE, pair 34 (µm)",
    "kv2": "dynamic load factor Kv, pair 34 (-)",
    "rms_windup_mrad": "RMS clutch windup (mrad)",
    "osc_windup_mrad": "oscillating clutch windup, RMS (mrad)",
}
#: Axis label of the metrics drawn relative to the static state, when the variants' parameters are known: the
#: static windup (T_c / K_c) dominates the RMS windup, so its dynamic part is shown.
RELATIVE_LABELS: dict[str, str] = {"rms_windup_mrad": "RMS clutch windup minus static windup (mrad)"}
OMEGA_H_LABEL = r"dimensionless mesh frequency $\omega_h = \omega_{m1} / \omega_n$ (-)"
_LINESTYLE = {"up": "-", "down": "--"}
_DIRECTION_TEXT = {"up": "up sweep", "down": "down sweep"}
_LEGEND_OUTSIDE = {"loc": "upper left", "bbox_to_anchor": (1.01, 1.0), "borderaxespad": 0.0}


def parameter_set_text(variants: Iterable[Parameters], *, omit: Iterable[str] = ()) -> str:
    """What a set of variants shares, for a title: "standard parameter set" or "... with NAME = VALUE, ..."

    Fields in ``omit`` are left out (a caller that states them in its own words).
    """
    tables = [v.to_dict() for v in variants]
    changed = []
    skipped = set(omit)
    for name, value in Parameters().to_dict().items():
        if name in skipped:
            continue
        shared = {repr(t[name]) for t in tables}
        if len(shared) == 1 and shared != {repr(value)}:
            v = tables[0][name]
            changed.append(f"{name} = {v:g}" if isinstance(v, float) else f"{name} = {v}")
    return "standard parameter set" + (f" with {', '.join(changed)}" if changed else "")


def static_windup_mrad(p: Parameters) -> float:
    """Clutch windup of the static state (mrad): the value about which the RMS windup of a sweep point sits."""
    from ..model.dofs import ANGLE
    from ..model.equations import static_state

    x = static_state(p)
    return float(x[ANGLE["clutch1"]] - x[ANGLE["clutch2"]]) * 1e3


def _pyplot():
    import matplotlib

    if matplotlib.get_backend().lower() not in ("agg", "pdf", "svg") and not _has_display():
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _has_display() -> bool:
    import os

    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


Curve = tuple[str, str, "SweepResult"]


class _FrameColumns:
    """A slice of a long table that answers ``column(name)`` like a SweepResult."""

    def __init__(self, frame) -> None:
        self.frame = frame

    def column(self, name: str) -> np.ndarray:
        return self.frame[name].to_numpy()


def frame_curves(frame, *, label: str = "variant", direction: str = "direction") -> list[tuple[str, str, object]]:
    """Curves (label, direction, columns) from a long DataFrame with one row per point."""
    return [(str(lab), str(d), _FrameColumns(g)) for (lab, d), g in frame.groupby([label, direction], sort=False)]


def save(fig: Figure, path: str | Path, *, dpi: int = 120) -> Path:
    """Write fig as PNG and release it."""
    plt = _pyplot()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return path


def plot_time_history(frame, panels: Sequence[tuple[Sequence[str], str]], *, x: str = "time_s",
                      x_label: str = "time (s)", title: str = "", group: str | None = None,
                      labels: Mapping[str, str] | None = None, scales: Mapping[str, float] | None = None) -> Figure:
    """Stacked panels of time series: each panel (columns, y label with unit); legends beside the panels.

    ``labels`` names the columns in the legends (default: the column names), ``scales`` multiplies a column
    (unit conversion); with ``group``, one colour per group and one line style per column.
    """
    plt = _pyplot()
    labels = labels or {}
    scales = scales or {}
    fig, axes = plt.subplots(len(panels), 1, figsize=(10.0, 1.9 * len(panels) + 1.0), sharex=True,
                             constrained_layout=True, squeeze=False)
    groups = [(None, frame)] if group is None else list(frame.groupby(group, sort=False))
    styles = ("-", "--", ":", "-.")
    for ax, (columns, ylabel) in zip(axes[:, 0], panels):
        for gi, (name, g) in enumerate(groups):
            for ci, col in enumerate(columns):
                text = labels.get(col, col)
                if name is None:
                    color, style = f"C{ci % 10}", "-"
                else:
                    color, style = f"C{gi % 10}", styles[ci % len(styles)]
                    text = f"{name}: {text}" if len(columns) > 1 else str(name)
                ax.plot(g[x].to_numpy(), g[col].to_numpy() * scales.get(col, 1.0), style, lw=0.9, color=color,
                        label=text)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, **_LEGEND_OUTSIDE)
    fig.align_ylabels(axes[:, 0])
    axes[-1, 0].set_xlabel(x_label)
    if title:
        fig.suptitle(title)
    return fig


def plot_metric(ax: Axes, curves: Sequence[Curve], metric: str, *,
                variants: Mapping[str, Parameters] | None = None) -> None:
    """Draw metric against omega_h for each (label, direction, result): colour = variant, line style = direction.

    With the variants' parameters, a metric of :data:`RELATIVE_LABELS` is drawn relative to its static value.
    Lines are labelled once per variant; :func:`add_sweep_legend` adds the line-style key.
    """
    colors: dict[str, str] = {}
    cycle = iter(_color_cycle())
    relative = variants is not None and metric in RELATIVE_LABELS
    for label, direction, result in curves:
        first = label not in colors
        if first:
            colors[label] = next(cycle)
        order = np.argsort(result.column("omega_h"))
        y = result.column(metric)[order]
        if relative:
            y = y - static_windup_mrad(variants[label])
        ax.plot(result.column("omega_h")[order], y, _LINESTYLE.get(direction, "-"), color=colors[label], lw=1.2,
                label=label if first else "_nolegend_")
    ax.set_xlabel(OMEGA_H_LABEL)
    ax.set_ylabel(RELATIVE_LABELS[metric] if relative else METRIC_LABELS.get(metric, metric))
    ax.grid(True, alpha=0.3)


def add_sweep_legend(ax: Axes, curves: Sequence[Curve], *, fontsize: float = 7, outside: bool = True) -> None:
    """Legend of the variants (colours) and of the sweep directions (line styles), beside the axes."""
    from matplotlib.lines import Line2D

    handles, texts = ax.get_legend_handles_labels()
    if len(texts) == 1:  # one variant: the title names it, the legend keys the directions only
        handles, texts = [], []
    directions = list(dict.fromkeys(d for _, d, _ in curves))
    if len(directions) > 1 or not texts:
        for d in directions:
            handles.append(Line2D([], [], color="0.3", ls=_LINESTYLE.get(d, "-"), lw=1.2))
            texts.append(_DIRECTION_TEXT.get(d, d))
    ax.legend(handles, texts, fontsize=fontsize, **(_LEGEND_OUTSIDE if outside else {"loc": "best"}))


def _color_cycle() -> list[str]:
    return [f"C{i}" for i in range(10)] + ["black", "olive", "navy", "maroon"]


def plot_sweeps(curves: Sequence[Curve], metric: str, *, title: str = "",
                variants: Mapping[str, Parameters] | None = None) -> Figure:
    """One figure of one metric over all curves, the legend beside the axes (colour variant, style direction)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(9.0, 4.8), constrained_layout=True)
    plot_metric(ax, curves, metric, variants=variants)
    ax.set_title(title or METRIC_LABELS.get(metric, metric), fontsize=10)
    add_sweep_legend(ax, curves)
    return fig


def plot_study(study: StudyResult, out_dir: str | Path, *, metrics: Sequence[str] = tuple(METRIC_LABELS),
               title: str = "") -> list[Path]:
    """Write one PNG per metric and an overview grid for a study; returns the paths.

    ``title`` names the study (default: its name in words); the parameter set the variants share is added.
    """
    plt = _pyplot()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    curves = study.ordered()
    heading = f"{title or study.name.replace('_', ' ')}, {parameter_set_text(study.variants.values())}"
    paths = []
    for metric in metrics:
        fig = plot_sweeps(curves, metric, variants=study.variants,
                          title=f"{heading}\n{RELATIVE_LABELS.get(metric, METRIC_LABELS.get(metric, metric))}")
        paths.append(save(fig, out / f"{study.name}_{metric}.png"))
    fig, axes = plt.subplots(4, 2, figsize=(13, 13), sharex=True, constrained_layout=True)
    for ax, metric in zip(axes.ravel(), METRIC_LABELS):
        plot_metric(ax, curves, metric, variants=study.variants)
        ax.set_title(RELATIVE_LABELS.get(metric, METRIC_LABELS[metric]), fontsize=9)
        ax.set_xlabel("")
        ax.set_ylabel("")  # the panel title says it
    for ax in axes[-1]:
        ax.set_xlabel(OMEGA_H_LABEL)
    add_sweep_legend(axes[0, 1], curves, fontsize=7)
    fig.suptitle(f"{heading}: sweeps of omega_h (procedure of docs/model.md)")
    paths.append(save(fig, out / f"{study.name}_overview.png", dpi=100))
    return paths


def plot_campbell(p: Parameters, *, omega_h_max: float = 2.5, harmonics: int = 3, title: str = "") -> Figure:
    """Mesh-frequency harmonics of both pairs against omega_h, with the linear natural frequencies.

    A dot marks each crossing (a possible resonance). The omega_h axis ends where the lowest harmonic leaves
    the frequency axis (no crossing beyond), at most at ``omega_h_max``; the title names the parameter set.
    """
    plt = _pyplot()
    m = modes(p)
    wn = m.omega_n_rad_s
    pairs = ((1.0, "C0", "-", "pair 12"), (p.teeth_3 / p.teeth_2, "C1", "--", "pair 34"))
    label_height = {"pair 12": 0.95, "pair 34": 0.88}  # fractions of the axis: staggered, so labels do not overlap
    y_top = 1.2 * max(md.omega_rad_s for md in m.modes) / wn
    x_max = min(omega_h_max, y_top / min(slope for slope, *_ in pairs))
    x = np.linspace(0.0, x_max, 200)
    fig, ax = plt.subplots(figsize=(9.0, 5.5), constrained_layout=True)
    for slope, color, style, name in pairs:
        height = label_height[name]
        for i in range(1, harmonics + 1):
            ax.plot(x, i * slope * x, style, color=color, lw=1.0,
                    label=f"{name}: mesh frequency x 1 to {harmonics}" if i == 1 else None)
            x_label = min(x_max, height * y_top / (i * slope))
            ax.annotate(f"{i}x {name}", (x_label, i * slope * x_label), fontsize=7, color=color, ha="right",
                        va="center", bbox={"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.8})
    box = {"boxstyle": "round,pad=0.15", "fc": "white", "ec": "none", "alpha": 0.8}
    for k, mode in enumerate(m.modes, start=1):
        y = mode.omega_rad_s / wn
        ax.axhline(y, color="grey", lw=0.8)
        ax.annotate(f"mode {k}: {mode.frequency_hz:.0f} Hz ({mode.dominant_element})", (0.99 * x_max, y),
                    fontsize=7, ha="right", va="bottom", bbox=box)
        for slope, color, *_ in pairs:
            for i in range(1, harmonics + 1):
                xc = y / (i * slope)
                if 0.0 < xc <= x_max:
                    ax.plot([xc], [y], "o", color=color, ms=4)
    ax.set_xlim(0.0, x_max)
    ax.set_ylim(0.0, y_top)
    ax.set_xlabel(OMEGA_H_LABEL)
    ax.set_ylabel(rf"frequency / $\omega_n$ (-), $\omega_n$ = {wn:.0f} rad/s")
    ax.set_title(title or f"Campbell diagram: mesh harmonics against linear natural frequencies\n"
                          f"{parameter_set_text([p], omit=['module_m'])}, module {p.module_m * 1e3:g} mm", fontsize=10)
    ax.legend(fontsize=8, loc="lower right", bbox_to_anchor=(1.0, 0.08))  # below the lowest harmonic
    ax.grid(True, alpha=0.3)
    return fig


# ---- nonlinear dynamics: bifurcation diagrams, phase portraits ----

#: Plot coordinate -> (elastic column, scale to the plotted unit, axis label).
COORDINATES: dict[str, tuple[int, float, str]] = {
    "dte1_um": (0, 1e6, "DTE pair 12 (um)"),
    "dte2_um": (4, 1e6, "DTE pair 34 (um)"),
    "windup_mrad": (2, 1e3, "clutch windup (mrad)"),
    "dte1_rate_mm_s": (5, 1e3, "DTE rate pair 12 (mm/s)"),
    "dte2_rate_mm_s": (9, 1e3, "DTE rate pair 34 (mm/s)"),
    "windup_rate_rad_s": (7, 1.0, "clutch windup rate (rad/s)"),
    "shaft1_mrad": (1, 1e3, "shaft 1 twist (mrad)"),
    "shaft2_mrad": (3, 1e3, "shaft 2 twist (mrad)"),
}
KIND_COLORS: dict[str, str] = {
    "periodic": "C0", "subharmonic": "C2", "quasi-periodic": "C1", "chaotic": "C3", "unresolved": "0.5",
}


def _coordinate(name: str) -> tuple[int, float, str]:
    from ..analysis.nonlinear import ELASTIC_NAMES

    if name in COORDINATES:
        return COORDINATES[name]
    if name in ELASTIC_NAMES:
        return ELASTIC_NAMES.index(name), 1.0, name
    raise ValueError(f"coordinate = {name!r} is not allowed; allowed: {', '.join([*COORDINATES, *ELASTIC_NAMES])}")


def plot_bifurcation(
    results: BifurcationResult | Sequence[BifurcationResult],
    *,
    coordinate: str = "dte1_um",
    per: Section = "common",
    lyapunov: bool = True,
    title: str = "",
) -> Figure:
    """Section points of ``coordinate`` against omega_h, coloured by kind, one column per result.

    per = "common": one point per common period (a synchronous response is one
    point per omega_h, a period-k subharmonic k points); "mesh": one per pair-12
    mesh period (a synchronous response shows up to q points). With lyapunov,
    a second row shows the largest exponent (1/s, symmetric-log) and its tolerance band.
    """
    from ..analysis.nonlinear import KINDS, BifurcationResult

    plt = _pyplot()
    runs = [results] if isinstance(results, BifurcationResult) else list(results)
    col, scale, label = _coordinate(coordinate)
    nrows = 2 if lyapunov else 1
    fig, axes = plt.subplots(nrows, len(runs), figsize=(6.5 * len(runs), 4.2 * nrows), squeeze=False,
                             sharex=True, sharey="row", constrained_layout=True,
                             gridspec_kw={"height_ratios": [3, 1.4][:nrows]})
    for j, res in enumerate(runs):
        ax = axes[0, j]
        for kind in KINDS:
            xs, ys = [], []
            for c in res.points:
                if c.kind != kind:
                    continue
                sec = c.section if per == "mesh" else c.section.common()
                ys.append(sec.elastic[:, col] * scale)
                xs.append(np.full(len(sec.elastic), c.omega_h))
            if xs:
                n_pts = sum(1 for c in res.points if c.kind == kind)
                ax.plot(np.concatenate(xs), np.concatenate(ys), marker="o", ms=1.0, ls="none",
                        color=KIND_COLORS[kind], label=f"{kind} ({n_pts})")
        ax.set_title(f"{res.direction} sweep, {per} section")
        ax.set_ylabel(f"{label} at the {per} section")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, markerscale=4, loc="best")
        if lyapunov:
            ax2 = axes[1, j]
            lam = np.array([c.lyapunov_per_s for c in res.points])
            colors = [KIND_COLORS[c.kind] for c in res.points]
            ax2.scatter(res.omega_h, lam, s=6, c=colors)
            tol = res.points[0].lyapunov_tol_per_s if res.points else 0.0
            ax2.axhspan(-tol, tol, color="0.85", zorder=0, label=f"|lambda| <= {tol:.2g} 1/s (zero)")
            ax2.set_yscale("symlog", linthresh=1.0)
            ax2.set_ylabel("largest Lyapunov exponent (1/s)")
            ax2.grid(True, alpha=0.3)
            ax2.legend(fontsize=7, loc="upper left")
        axes[-1, j].set_xlabel(OMEGA_H_LABEL)
    if title:
        fig.suptitle(title)
    return fig


def plot_phase_portrait(
    history: TimeHistory,
    section: PoincareSection | None = None,
    *,
    x: str = "dte1_um",
    y: str = "dte1_rate_mm_s",
    title: str = "",
) -> Figure:
    """Trajectory in the (x, y) plane with the Poincare points of ``section`` (mesh and common) on it."""
    plt = _pyplot()
    cx, sx, lx = _coordinate(x)
    cy, sy, ly = _coordinate(y)
    fig, ax = plt.subplots(figsize=(6.5, 5.2), constrained_layout=True)
    ax.plot(history.elastic[:, cx] * sx, history.elastic[:, cy] * sy, "-", color="0.6", lw=0.5,
            label="trajectory")
    if section is not None:
        mesh = section if section.per == "mesh" else None
        if mesh is not None:
            ax.plot(mesh.elastic[:, cx] * sx, mesh.elastic[:, cy] * sy, "o", ms=2.5, color="C0",
                    label="mesh section (every pair-12 mesh period)")
        common = section.common()
        ax.plot(common.elastic[:, cx] * sx, common.elastic[:, cy] * sy, "x", ms=6, color="C3",
                label="common section (both mesh phases 0)")
    ax.set_xlabel(lx)
    ax.set_ylabel(ly)
    ax.set_title(title or f"phase portrait at omega_h = {history.omega_h:g}")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7)
    return fig


# ---- continuation: branches, stability, bifurcations ----

BIFURCATION_MARKERS: dict[str, str] = {"fold": "o", "period_doubling": "s", "neimark_sacker": "^", "branch_point": "x",
                                       "subharmonic_doubling": "P", "grazing": "D", "back_flank_grazing": "v",
                                       "clutch_switching": "<"}


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) of runs of equal values, stops inclusive of the next point so that lines join."""
    out, start = [], 0
    for i in range(1, len(mask) + 1):
        if i == len(mask) or mask[i] != mask[start]:
            out.append((start, min(i + 1, len(mask))))
            start = i
    return out


def _branch_styles(result: ContinuationResult) -> dict[int, tuple[str, str]]:
    """(colour, legend label) per branch index: a branch switched at a +1 crossing (its parent's period) shares
    one colour and label with every branch switched from the same root branch (label them once)."""
    by_index = {b.index: b for b in result.branches}

    def root(b: Branch) -> Branch:
        while b.parent in by_index and by_index[b.parent].multiple == b.multiple:
            b = by_index[b.parent]
        return b

    groups: dict[tuple[int, bool], list[int]] = {}
    for b in result.branches:
        r = root(b)
        groups.setdefault((r.index, r is not b), []).append(b.index)
    cycle = _color_cycle()
    out: dict[int, tuple[str, str]] = {}
    for k, ((r, switched), members) in enumerate(groups.items()):
        label = (f"{len(members)} branches switched from branch {r} at +1 crossings" if switched
                 else f"branch {r} (period x{by_index[r].multiple})")
        out.update({index: (cycle[k % len(cycle)], label) for index in members})
    return out


def _first_time(label: str, shown: set[str]) -> str | None:
    """label the first time it is asked for (one legend entry per label), else None."""
    if label in shown:
        return None
    shown.add(label)
    return label


def plot_response(result: ContinuationResult, metric: str = "odte1_um", *,
                  sweeps: Sequence[SweepResult] = (), title: str = "", all_bifurcations: bool = False) -> Figure:
    """Frequency response of one metric: stable solid, unstable dashed, bifurcations marked, sweeps as dots.

    Marked are the bifurcations where an orbit gains or loses stability (what a sweep can meet); with
    ``all_bifurcations`` also those between two unstable orbits (grey markers).
    """
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(9.0, 5.2), constrained_layout=True)
    par = result.parameter
    styles, shown = _branch_styles(result), set()
    for b in result.branches:
        if not b.points:
            continue
        x = b.lam
        y = b.column(metric)
        stable = b.stable
        color, label = styles[b.index][0], _first_time(styles[b.index][1], shown)
        for start, stop in _runs(stable):
            ax.plot(x[start:stop], y[start:stop], "-" if stable[start] else "--", color=color, lw=1.4 if stable[start]
                    else 0.9, label=label)
            label = None
    seen = set()
    for bif in result.bifurcations:
        if not (bif.changes_stability or all_bifurcations):
            continue
        value = bif.point.metrics.get(metric, np.nan)
        kind = bif.kind
        ax.plot([bif.lam], [value], BIFURCATION_MARKERS.get(kind, "*"), mfc="none",
                mec="black" if bif.changes_stability else "grey", ms=7 if bif.changes_stability else 5,
                label=kind.replace("_", " ") if kind not in seen else None)
        seen.add(kind)
    for sw in sweeps:  # light markers drawn under the branches, so the branches stay readable
        ax.plot(sw.column("omega_h"), sw.column(metric), "." if sw.direction == "up" else "+",
                color="0.55" if sw.direction == "up" else "0.35", ms=2.5, zorder=1, label=f"{sw.direction} sweep")
    ax.set_xlabel(OMEGA_H_LABEL if par == "omega_h" else par)
    ax.set_ylabel(METRIC_LABELS.get(metric, metric))
    ax.set_title(title or f"Periodic orbits: {METRIC_LABELS.get(metric, metric)}\nsolid stable, dashed unstable",
                 fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, **_LEGEND_OUTSIDE)
    return fig


def plot_multipliers(result: ContinuationResult, *, title: str = "") -> Figure:
    """Largest Floquet-multiplier modulus along every branch (log scale), with the stability limit 1."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(9.0, 4.5), constrained_layout=True)
    styles, shown = _branch_styles(result), set()
    for b in result.branches:
        if b.points:
            color, label = styles[b.index]
            ax.semilogy(b.lam, [pt.max_multiplier for pt in b.points], ".-", ms=2, lw=0.8, color=color,
                        label=_first_time(label, shown))
    ax.axhline(1.0, color="black", lw=0.8, label="|multiplier| = 1: stability limit")
    ax.set_xlabel(OMEGA_H_LABEL if result.parameter == "omega_h" else result.parameter)
    ax.set_ylabel("largest |Floquet multiplier| (-)")
    ax.set_title(title or "Stability of the periodic orbits: an orbit is stable while its largest multiplier "
                          "is below 1", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, **_LEGEND_OUTSIDE)
    return fig


def plot_paper_figure(curves: Sequence[Curve], metric: str, *, zoom: tuple[float, float] | None = None,
                      title: str = "", ylabel: str = "") -> Figure:
    """A figure laid out like the paper's Figs. 3-16: (a) the full omega_h range and, with ``zoom``, (b) the
    zoomed band, y limits taken from the curves inside it. Colour = variant, line style = direction."""
    plt = _pyplot()
    panels = 2 if zoom is not None else 1
    fig, axes = plt.subplots(1, panels, figsize=(6.2 * panels + 1.8, 4.6), constrained_layout=True, squeeze=False)
    for i, ax in enumerate(axes[0]):
        plot_metric(ax, curves, metric)
        if ylabel:
            ax.set_ylabel(ylabel)
        ax.set_title(f"({'ab'[i]}) " + ("full range" if i == 0 else f"zoom, omega_h {zoom[0]:g}-{zoom[1]:g}"),
                     fontsize=9, loc="left")
    if zoom is not None:
        ax = axes[0, 1]
        ax.set_xlim(*zoom)
        inside = [result.column(metric)[(result.column("omega_h") >= zoom[0]) & (result.column("omega_h") <= zoom[1])]
                  for _, _, result in curves]
        values = np.concatenate([v[np.isfinite(v)] for v in inside]) if inside else np.array([])
        if values.size:
            lo, hi = float(values.min()), float(values.max())
            pad = 0.05 * (hi - lo) if hi > lo else 0.05 * max(abs(hi), 1e-12)
            ax.set_ylim(lo - pad, hi + pad)
        axes[0, 0].axvspan(*zoom, color="0.85", alpha=0.5, lw=0)
    add_sweep_legend(axes[0, -1], curves)
    if title:
        fig.suptitle(title, fontsize=10)
    return fig


def plot_landing(result: ContinuationResult, fresh: SweepResult, landed: Sequence[int | None], metric: str, *,
                 title: str = "") -> Figure:
    """Which continued branch a start from rest lands on: the stable parts of every branch (lines) and the
    fresh-start sweep's points coloured by the branch they were matched to (grey crosses: none)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(10.0, 5.0), constrained_layout=True)
    styles, shown = _branch_styles(result), set()
    for b in result.branches:
        if not b.points:
            continue
        x, y, stable = b.lam, b.column(metric), b.stable
        color, label = styles[b.index][0], _first_time(f"{styles[b.index][1]}, stable", shown)
        for start, stop in _runs(stable):
            if stable[start]:
                ax.plot(x[start:stop], y[start:stop], "-", color=color, lw=1.3, label=label)
                label = None
            else:
                ax.plot(x[start:stop], y[start:stop], ":", color=color, lw=0.6)
    w, v = fresh.column("omega_h"), fresh.column(metric)
    for color, label in dict.fromkeys(styles[i] for i in sorted({i for i in landed if i is not None})):
        mask = np.array([i is not None and styles[i] == (color, label) for i in landed])
        ax.plot(w[mask], v[mask], "o", ms=3.5, mfc="none", color=color, label=f"start from rest lands on {label}")
    none = np.array([i is None for i in landed])
    if none.any():
        ax.plot(w[none], v[none], "x", ms=3.5, color="0.4", label="start from rest: on no stable branch")
    ax.set_xlabel(OMEGA_H_LABEL)
    ax.set_ylabel(METRIC_LABELS.get(metric, metric))
    ax.grid(True, alpha=0.3)
    ax.set_title(title or "Where a start from rest lands (dotted: unstable parts)", fontsize=10)
    ax.legend(fontsize=7, **_LEGEND_OUTSIDE)
    return fig



