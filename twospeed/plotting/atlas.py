"""Figures of the attractor atlas (:mod:`twospeed.analysis.attractors`): every attractor per omega_h, the design
chart with the danger band, and the parameter plane's map of the worst Kv1."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from . import KIND_COLORS, METRIC_LABELS, OMEGA_H_LABEL

if TYPE_CHECKING:
    from matplotlib.axes import Axes
    from matplotlib.figure import Figure

    from ..analysis.atlas import PlaneResult
    from ..analysis.attractors import AtlasResult

__all__ = ["plot_atlas", "plot_design_chart", "plot_plane", "BASIN_AREA"]

BASIN_AREA = (8.0, 220.0)
"""Marker area (pt^2) of an attractor: the first plus the second times its basin fraction."""
_LEGEND = {"fontsize": 7, "loc": "upper left", "bbox_to_anchor": (1.01, 1.0), "borderaxespad": 0.0}


def _figure(**kwargs) -> Figure:
    """A figure without pyplot (library code: no global state, any backend saves it)."""
    from matplotlib.figure import Figure

    return Figure(layout="constrained", **kwargs)


def _kind_color(kind: str) -> str:
    return KIND_COLORS.get(kind.replace("_", "-"), "k")


def _finish(ax: Axes, result: AtlasResult, ylabel: str) -> None:
    """The danger band shaded (its true edges lie within a grid step outside its points), grid, legend."""
    for i, band in enumerate(result.bands):
        ax.axvspan(band.omega_h_low - band.grid_step / 2, band.omega_h_high + band.grid_step / 2, color="C3",
                   alpha=0.12, lw=0, label=None if i else "danger band")
    ax.set_ylabel(ylabel)
    ax.grid(True, alpha=0.3)
    ax.legend(**_LEGEND)


def _responses(table):
    """One row per response: the phase-copy leaders, their copies' basins summed (tables without the copy
    columns: every row)."""
    if "copy_of" not in table:
        return table.assign(response_basin_fraction=table["basin_fraction"], copies=1)
    return table[table["copy_of"] == table["attractor"]]


def plot_atlas(result: AtlasResult, metric: str = "kv1", *, title: str = "") -> Figure:
    """Every response against omega_h: colour by kind, marker area by basin fraction (phase copies drawn once
    with their basins summed and ringed; open markers: reached only by a sweep, the start from rest or a
    continued orbit), families joined by thin lines, the main branch (the up sweep's attractor) and the
    danger band."""
    fig = _figure(figsize=(9.5, 5.2))
    ax = fig.subplots()
    table = _responses(result.table[result.table["family"] >= 0])  # unresolved starts belong to no family
    for _, fam in table.sort_values("omega_h").groupby("family"):
        ax.plot(fam["omega_h"], fam[metric], "-", color="0.75", lw=0.6, zorder=1)
    low, high = BASIN_AREA
    for kind, rows in table.groupby("kind"):
        name, color = kind.replace("_", "-"), _kind_color(kind)
        basin = rows["response_basin_fraction"]
        boxed, others = rows[basin > 0], rows[basin <= 0]
        ax.scatter(boxed["omega_h"], boxed[metric], s=low + high * boxed["response_basin_fraction"], color=color,
                   alpha=0.7, edgecolors="none", label=name, zorder=3)
        if len(others):
            ax.scatter(others["omega_h"], others[metric], s=14, facecolors="none", edgecolors=color, zorder=3,
                       label=f"{name}, not reached from the box")
    copied = table[table["copies"] > 1]
    if len(copied):
        ax.scatter(copied["omega_h"], copied[metric], s=low + high * copied["response_basin_fraction"],
                   facecolors="none", edgecolors="k", linewidths=0.6, zorder=4,
                   label="ringed: 2 or more phase copies (basins summed)")
    ax.plot(result.chart["omega_h"], result.chart[f"main_{metric}"], "k-", lw=0.9, label="main branch (up sweep)")
    for fraction in (0.05, 0.25, 1.0):
        ax.scatter([], [], s=low + high * fraction, color="0.6", alpha=0.7, edgecolors="none",
                   label=f"basin {fraction:.0%}")
    _finish(ax, result, METRIC_LABELS.get(metric, metric))
    ax.set_xlabel(OMEGA_H_LABEL)
    ax.set_title(title or f"Attractor atlas: {METRIC_LABELS.get(metric, metric)}", fontsize=10)
    return fig


def plot_design_chart(result: AtlasResult, *, title: str = "") -> Figure:
    """The worst attainable Kv, ODTE and oscillating windup per omega_h (solid) against the main branch's
    (dashed), the danger band shaded."""
    fig = _figure(figsize=(9.0, 8.5))
    axes = fig.subplots(3, 1, sharex=True)
    chart = result.chart
    for ax, metrics in zip(axes, (("kv1", "kv2"), ("odte1_um", "odte2_um"), ("osc_windup_mrad",))):
        for i, m in enumerate(metrics):
            ax.plot(chart.omega_h, chart[f"worst_{m}"], "-", color=f"C{i}", lw=1.4,
                    label=f"worst attainable {METRIC_LABELS[m]}")
            ax.plot(chart.omega_h, chart[f"main_{m}"], "--", color=f"C{i}", lw=0.9, label="main branch")
        _finish(ax, result, METRIC_LABELS[metrics[0]].replace(", pair 12", ""))
    axes[-1].set_xlabel(OMEGA_H_LABEL)
    fig.suptitle(title or f"Design chart: the attractors with a basin of at least {result.threshold:.0%} of the box "
                          f"or reached by a sweep", fontsize=10)
    return fig


def plot_plane(result: PlaneResult, metric: str = "kv1", *, title: str = "") -> Figure:
    """The worst attainable metric over omega_h x the parameter (colour), the danger region hatched and
    outlined (where a clearly higher load than the main branch coexists)."""
    fig = _figure(figsize=(9.0, 5.5))
    ax = fig.subplots()
    chart = result.chart
    grid = chart.pivot_table(index=result.parameter, columns="omega_h", values=f"worst_{metric}")
    danger = chart.pivot_table(index=result.parameter, columns="omega_h", values="danger").astype(float)
    x, y = grid.columns.to_numpy(float), grid.index.to_numpy(float)
    mesh = ax.pcolormesh(x, y, grid.to_numpy(float), shading="nearest", cmap="viridis")
    fig.colorbar(mesh, ax=ax, label=f"worst attainable {METRIC_LABELS.get(metric, metric)}")
    flags = danger.to_numpy()
    if np.nanmax(flags) > 0:  # every cell of the region hatched, drawn over the colours
        ax.pcolor(x, y, np.ma.masked_less(flags, 0.5), shading="nearest", facecolor="none", edgecolor="red",
                  hatch="//", linewidth=0.0, label="danger region: a clearly higher load than the main branch "
                                                    "coexists")
        ax.legend(fontsize=7, loc="upper right")
    ax.set_xlabel(OMEGA_H_LABEL)
    ax.set_ylabel(result.parameter)
    ax.set_title(title or f"Parameter plane: worst attainable {METRIC_LABELS.get(metric, metric)}", fontsize=10)
    return fig
