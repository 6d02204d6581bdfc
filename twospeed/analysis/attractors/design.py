"""The design chart and the danger band: the worst response a gearbox can settle in, per omega_h.

*Attainable* attractors at an omega_h are those with a basin fraction of at least ``threshold`` of the box
(default 1 %; phase copies of one response count together: ``response_basin_fraction`` when the table has
it) and those a sweep or the start from rest reaches, whatever their share of the box: the
operating history leads there. Unresolved starts are not attractors; their share is given beside.
The *main branch* is the attractor the up sweep from rest reaches (the start from rest where no sweep
state was given). The *danger band* is the set of omega_h where an attainable attractor carries a
clearly higher dynamic load than the main branch: Kv1 or Kv2 at least ``margin`` (default 15 %) above
the main branch's. Its edges are grid points: the true edge lies within one grid step outside.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

__all__ = ["DESIGN_METRICS", "design_chart", "danger_bands", "DangerBand", "DANGER_MARGIN"]

DESIGN_METRICS: tuple[str, ...] = ("kv1", "kv2", "odte1_um", "odte2_um", "osc_windup_mrad")
"""The worst values of the design chart: both dynamic load factors, both ODTEs, the oscillating windup."""
DANGER_MARGIN = 0.15
MAIN_ORIGINS = ("sweep_up", "rest")
"""Where the main branch is read, first found first."""


def _main_row(rows):
    for origin in MAIN_ORIGINS:
        hit = rows[rows["reached_from"].fillna("").str.split(";").apply(lambda o, origin=origin: origin in o)]
        if not hit.empty:
            return hit.iloc[0]
    return None


def design_chart(table, *, threshold: float = 0.01, margin: float = DANGER_MARGIN, parameter: str = "omega_h"):
    """One row per omega_h: the main branch's and the worst attainable metrics, and whether it is in the band.

    ``table``: the atlas table (pandas DataFrame). Returns a DataFrame.
    """
    import pandas as pd

    out = []
    for lam, rows in table.groupby(parameter, sort=True):
        resolved = rows[rows["kind"] != "unresolved"]
        reached = resolved["reached_from"].fillna("").astype(str) != ""
        basin = resolved["response_basin_fraction" if "response_basin_fraction" in resolved else "basin_fraction"]
        attainable = resolved[(basin >= threshold) | reached]
        main = _main_row(resolved)
        row: dict[str, object] = {parameter: float(lam), "attractors": len(resolved),
                                  "responses": int(resolved["copy_of"].nunique()) if "copy_of" in resolved
                                  else len(resolved),
                                  "attainable": len(attainable),
                                  "unresolved_fraction": float(rows.loc[rows["kind"] == "unresolved",
                                                                        "basin_fraction"].sum())}
        for m in DESIGN_METRICS:
            row[f"main_{m}"] = float(main[m]) if main is not None else math.nan
            row[f"worst_{m}"] = float(attainable[m].max()) if len(attainable) else math.nan
        if len(attainable):
            worst = attainable.loc[attainable["kv1"].idxmax()]
            row.update(worst_kv1_attractor=int(worst["attractor"]), worst_kv1_kind=str(worst["kind"]),
                       worst_kv1_basin_fraction=float(basin[worst.name]))
        else:
            row.update(worst_kv1_attractor=-1, worst_kv1_kind="", worst_kv1_basin_fraction=math.nan)
        higher = [(row[f"worst_{m}"] >= (1.0 + margin) * row[f"main_{m}"]) for m in ("kv1", "kv2")
                  if np.isfinite(row[f"main_{m}"])]
        row["danger"] = bool(any(higher))
        out.append(row)
    return pd.DataFrame(out)


@dataclass
class DangerBand:
    """One contiguous omega_h range of the danger band, with its worst values."""

    omega_h_low: float
    omega_h_high: float
    """First and last grid point in the band (the edges lie within a grid step outside)."""
    grid_step: float
    points: int
    worst_kv1: float
    worst_kv1_at: float
    main_kv1_there: float
    worst_kv2: float
    worst_kv2_at: float
    worst_odte1_um: float
    worst_odte2_um: float
    worst_osc_windup_mrad: float

    def row(self) -> dict[str, float]:
        return asdict(self)

    def describe(self) -> str:
        """One line: the edges and the worst values (what ``twospeed attractors`` and ``continue`` print)."""
        return (f"danger band omega_h {self.omega_h_low:.3g}-{self.omega_h_high:.3g} ({self.points} grid points, "
                f"edges within {self.grid_step:.2g} outside): worst Kv1 {self.worst_kv1:.3f} at "
                f"{self.worst_kv1_at:.3g} (main branch {self.main_kv1_there:.3f}), worst Kv2 {self.worst_kv2:.3f} at "
                f"{self.worst_kv2_at:.3g}, ODTE1 {self.worst_odte1_um:.3g} um, ODTE2 {self.worst_odte2_um:.3g} um, "
                f"oscillating windup {self.worst_osc_windup_mrad:.3g} mrad")


def danger_bands(chart, *, parameter: str = "omega_h") -> list[DangerBand]:
    """The contiguous ranges of the chart's danger points (grid neighbours join)."""
    values = chart[parameter].to_numpy(float)
    step = float(np.min(np.diff(values))) if len(values) > 1 else math.nan
    bands: list[DangerBand] = []
    run: list[int] = []
    for i, flag in enumerate(list(chart["danger"]) + [False]):
        if flag:
            run.append(i)
            continue
        if run:
            part = chart.iloc[run]
            k1 = part["worst_kv1"].idxmax()
            k2 = part["worst_kv2"].idxmax()
            bands.append(DangerBand(
                omega_h_low=float(part[parameter].iloc[0]), omega_h_high=float(part[parameter].iloc[-1]),
                grid_step=step, points=len(run), worst_kv1=float(part["worst_kv1"].max()),
                worst_kv1_at=float(chart.loc[k1, parameter]), main_kv1_there=float(chart.loc[k1, "main_kv1"]),
                worst_kv2=float(part["worst_kv2"].max()), worst_kv2_at=float(chart.loc[k2, parameter]),
                worst_odte1_um=float(part["worst_odte1_um"].max()), worst_odte2_um=float(part["worst_odte2_um"].max()),
                worst_osc_windup_mrad=float(part["worst_osc_windup_mrad"].max())))
            run = []
    return bands
