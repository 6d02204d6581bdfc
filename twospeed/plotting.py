"""Figures of sweeps, studies and the linear model: the only module that imports matplotlib (lazily).

``plot_metric`` draws one metric against omega_h, one colour per variant,
up sweeps solid and down sweeps dashed (the seed's figures 3-16);
``plot_study`` writes one such figure per metric plus an overview;
``plot_campbell`` draws the mesh harmonics against the natural frequencies;
``plot_time_history`` stacks time series (run-ups, systems);
``plot_bifurcation`` / ``plot_phase_portrait`` draw the nonlinear-dynamics
results of :mod:`twospeed.nonlinear` (Poincare points coloured by kind,
Lyapunov exponents); ``plot_response`` / ``plot_multipliers`` draw
continuation branches of :mod:`twospeed.continuation` (stable solid, unstable
dashed, bifurcations marked, sweeps overlaid).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .eigen import modes
from .parameters import Parameters

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from .continuation import ContinuationResult
    from .nonlinear import BifurcationResult, PoincareSection, Section, TimeHistory
    from .results import StudyResult, SweepResult

__all__ = [
    "METRIC_LABELS", "plot_metric", "plot_study", "plot_sweeps", "plot_campbell", "plot_time_history",
    "frame_curves", "save",
    "COORDINATES", "KIND_COLORS", "plot_bifurcation", "plot_phase_portrait",
    "BIFURCATION_MARKERS", "plot_response", "plot_multipliers",
]

#: Metric column -> axis label with unit (the seed's figures 3-16).
METRIC_LABELS: dict[str, str] = {
    "rms_dte1_um": "RMS DTE, pair 12 (um)",
    "odte1_um": "ODTE, pair 12 (um)",
    "kv1": "dynamic load factor Kv, pair 12 (-)",
    "rms_dte2_um": "RMS DTE, pair 34 (um)",
    "odte2_um": "ODTE, pair 34 (um)",
    "kv2": "dynamic load factor Kv, pair 34 (-)",
    "rms_windup_mrad": "RMS clutch windup (mrad)",
    "osc_windup_mrad": "oscillating clutch windup (mrad)",
}
_LINESTYLE = {"up": "-", "down": "--"}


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
                      x_label: str = "time (s)", title: str = "", group: str | None = None) -> Figure:
    """Stacked panels of time series: each panel (columns, y label with unit); one line style per group."""
    plt = _pyplot()
    fig, axes = plt.subplots(len(panels), 1, figsize=(9.0, 2.3 * len(panels) + 0.8), sharex=True,
                             constrained_layout=True, squeeze=False)
    groups = [(None, frame)] if group is None else list(frame.groupby(group, sort=False))
    for ax, (columns, ylabel) in zip(axes[:, 0], panels):
        for gi, (name, g) in enumerate(groups):
            for ci, col in enumerate(columns):
                tag = col if name is None else f"{name}: {col}"
                ax.plot(g[x].to_numpy(), g[col].to_numpy(), lw=0.9, color=f"C{(ci + gi * len(columns)) % 10}",
                        label=tag)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    axes[-1, 0].set_xlabel(x_label)
    if title:
        fig.suptitle(title)
    return fig


def plot_metric(ax: Axes, curves: Sequence[Curve], metric: str) -> None:
    """Draw metric against omega_h for each (label, direction, result) on ax."""
    colors: dict[str, str] = {}
    cycle = iter(_color_cycle())
    for label, direction, result in curves:
        if label not in colors:
            colors[label] = next(cycle)
        order = np.argsort(result.column("omega_h"))
        ax.plot(result.column("omega_h")[order], result.column(metric)[order],
                _LINESTYLE.get(direction, "-"), color=colors[label], lw=1.2, label=f"{label} ({direction})")
    ax.set_xlabel("dimensionless mesh frequency omega_h = omega_m1 / omega_n (-)")
    ax.set_ylabel(METRIC_LABELS.get(metric, metric))
    ax.grid(True, alpha=0.3)


def _color_cycle() -> list[str]:
    return [f"C{i}" for i in range(10)] + ["black", "olive", "navy", "maroon"]


def plot_sweeps(curves: Sequence[Curve], metric: str, *, title: str = "") -> Figure:
    """One figure of one metric over all curves, with a legend (up solid, down dashed)."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(8.0, 4.8), constrained_layout=True)
    plot_metric(ax, curves, metric)
    ax.set_title(title or METRIC_LABELS.get(metric, metric))
    ax.legend(fontsize=7, ncol=2 if len(curves) > 6 else 1, title="solid: up, dashed: down", title_fontsize=7)
    return fig


def plot_study(study: StudyResult, out_dir: str | Path, *, metrics: Sequence[str] = tuple(METRIC_LABELS)) -> list[Path]:
    """Write one PNG per metric and an overview grid for a study; returns the paths."""
    plt = _pyplot()
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    curves = study.ordered()
    paths = []
    for metric in metrics:
        fig = plot_sweeps(curves, metric, title=f"{study.name}: {METRIC_LABELS.get(metric, metric)}")
        path = out / f"{study.name}_{metric}.png"
        fig.savefig(path, dpi=120)
        plt.close(fig)
        paths.append(path)
    fig, axes = plt.subplots(4, 2, figsize=(13, 14), constrained_layout=True)
    for ax, metric in zip(axes.ravel(), METRIC_LABELS):
        plot_metric(ax, curves, metric)
    axes[0, 0].legend(fontsize=6, ncol=2, title="solid: up, dashed: down", title_fontsize=6)
    fig.suptitle(f"{study.name}: sweeps of omega_h (MODEL.md procedure)")
    path = out / f"{study.name}_overview.png"
    fig.savefig(path, dpi=100)
    plt.close(fig)
    paths.append(path)
    return paths


def plot_campbell(p: Parameters, *, omega_h_max: float = 2.5, harmonics: int = 3) -> Figure:
    """Mesh-frequency harmonics of both pairs against omega_h, with the linear natural frequencies."""
    plt = _pyplot()
    m = modes(p)
    wn = m.omega_n_rad_s
    ratio = p.teeth_3 / p.teeth_2
    x = np.linspace(0.0, omega_h_max, 200)
    fig, ax = plt.subplots(figsize=(8.0, 5.5), constrained_layout=True)
    top = 0.0
    for i in range(1, harmonics + 1):
        ax.plot(x, i * x, "-", color="C0", lw=1.0, label="pair 12 harmonics i omega_m1" if i == 1 else None)
        ax.plot(x, i * ratio * x, "--", color="C1", lw=1.0, label="pair 34 harmonics i omega_m2" if i == 1 else None)
        top = max(top, i * ratio * omega_h_max)
    for k, mode in enumerate(m.modes, start=1):
        y = mode.omega_rad_s / wn
        ax.axhline(y, color="grey", lw=0.8)
        ax.annotate(f"mode {k}: {mode.frequency_hz:.0f} Hz ({mode.dominant_element})", (0.02, y),
                    fontsize=7, va="bottom")
        for i in range(1, harmonics + 1):
            for slope, color in ((1.0, "C0"), (ratio, "C1")):
                xc = y / (i * slope)
                if 0.0 < xc <= omega_h_max:
                    ax.plot([xc], [y], "o", color=color, ms=4)
    y_top = min(top, 1.25 * max(md.omega_rad_s for md in m.modes) / wn)
    for i in range(1, harmonics + 1):
        for slope, color, name in ((1.0, "C0", "12"), (ratio, "C1", "34")):
            x_end = min(omega_h_max, 0.96 * y_top / (i * slope))
            ax.annotate(f" {i}x ({name})", (x_end, i * slope * x_end), fontsize=7, color=color,
                        ha="left", va="top", rotation=60)
    ax.set_xlim(0.0, omega_h_max)
    ax.set_ylim(0.0, y_top)
    ax.set_xlabel("dimensionless mesh frequency omega_h = omega_m1 / omega_n (-)")
    ax.set_ylabel(f"frequency / omega_n (-), omega_n = {wn:.4g} rad/s")
    ax.set_title("Campbell diagram: mesh harmonics against linear natural frequencies")
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(0.0, 0.93))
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
    from .nonlinear import ELASTIC_NAMES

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
    from .nonlinear import KINDS, BifurcationResult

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
        axes[-1, j].set_xlabel("dimensionless mesh frequency omega_h = omega_m1 / omega_n (-)")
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

BIFURCATION_MARKERS: dict[str, str] = {"fold": "o", "period_doubling": "s", "neimark_sacker": "^", "branch_point": "x"}


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """(start, stop) of runs of equal values, stops inclusive of the next point so that lines join."""
    out, start = [], 0
    for i in range(1, len(mask) + 1):
        if i == len(mask) or mask[i] != mask[start]:
            out.append((start, min(i + 1, len(mask))))
            start = i
    return out


def plot_response(result: ContinuationResult, metric: str = "odte1_um", *,
                  sweeps: Sequence[SweepResult] = (), title: str = "", all_bifurcations: bool = False) -> Figure:
    """Frequency response of one metric: stable solid, unstable dashed, bifurcations marked, sweeps as dots.

    Marked are the bifurcations where an orbit gains or loses stability (what a sweep can meet); with
    ``all_bifurcations`` also those between two unstable orbits (grey markers).
    """
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(9.0, 5.2), constrained_layout=True)
    par = result.parameter
    for b in result.branches:
        if not b.points:
            continue
        x = b.lam
        y = b.column(metric)
        stable = b.stable
        color = f"C{b.index % 10}"
        label = f"branch {b.index} (period x{b.multiple})"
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
    for sw in sweeps:
        ax.plot(sw.column("omega_h"), sw.column(metric), "." if sw.direction == "up" else "+",
                color="grey" if sw.direction == "up" else "black", ms=3, label=f"sweep {sw.direction}")
    ax.set_xlabel("dimensionless mesh frequency omega_h = omega_m1 / omega_n (-)" if par == "omega_h" else par)
    ax.set_ylabel(METRIC_LABELS.get(metric, metric))
    ax.set_title(title or f"continuation: {METRIC_LABELS.get(metric, metric)} (solid stable, dashed unstable)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    return fig


def plot_multipliers(result: ContinuationResult) -> Figure:
    """Largest Floquet-multiplier modulus along every branch (log scale), with the unit circle's 1."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(9.0, 4.5), constrained_layout=True)
    for b in result.branches:
        if b.points:
            ax.semilogy(b.lam, [pt.max_multiplier for pt in b.points], ".-", ms=2, lw=0.8, color=f"C{b.index % 10}",
                        label=f"branch {b.index} (x{b.multiple})")
    ax.axhline(1.0, color="black", lw=0.8)
    ax.set_xlabel(result.parameter)
    ax.set_ylabel("max |Floquet multiplier| (-)")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    return fig
