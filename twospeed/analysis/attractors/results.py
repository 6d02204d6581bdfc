"""The atlas as tables: attractors (one row per omega_h and attractor, phase copies marked), families, design
chart, danger band.

Files written by :meth:`AtlasResult.write` into one folder: ``attractors.csv`` with its sidecar
``attractors.json`` (settings, seed, versions, wall time, families, danger band), ``families.csv``,
``design_chart.csv``, ``danger_band.csv`` and ``danger_band.json`` (what ``continue`` and the report read).
"""

from __future__ import annotations

import json
import platform
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..results import library_version, write_table
from .copies import PhaseStates, phase_copies
from .design import DangerBand, danger_bands, design_chart
from .families import Family, Signature, match_families

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["AtlasResult", "LEADING_COLUMNS", "read_danger_band", "danger_band_lines", "DANGER_BAND_FILE"]

LEADING_COLUMNS: tuple[str, ...] = ("omega_h", "attractor", "family", "kind", "period_multiple", "basin_fraction",
                                    "basin_fraction_low", "basin_fraction_high", "copy_of", "copies",
                                    "response_basin_fraction")
"""copy_of: the attractor number of the row's phase-copy leader at its omega_h (itself when no copy);
copies: the group's size; response_basin_fraction: the group's basin fractions summed."""
DANGER_BAND_FILE = "danger_band.json"


@dataclass
class AtlasResult:
    """The atlas over omega_h: its table and what is derived from it."""

    table: pd.DataFrame
    """One row per omega_h and attractor, sorted; columns LEADING_COLUMNS, then the metrics and the rest."""
    metadata: dict[str, Any] = field(default_factory=dict)
    bifurcations: list[dict] | None = None
    """The continuation's bifurcations (kind, omega_h, metrics) that name the families' transitions."""
    threshold: float = 0.01
    signature: Signature | None = field(default=None, repr=False)
    """The event signature of a row's periodic orbit, for the families' non-smooth transitions."""
    phase_states: PhaseStates | None = field(default=None, repr=False)
    """A periodic row's orbit at every mesh-period boundary, to find its phase copies (:mod:`.copies`); without
    it, the table's own copy_of column (a table read back), else no copies."""
    families: list[Family] = field(init=False)
    chart: pd.DataFrame = field(init=False)
    bands: list[DangerBand] = field(init=False)

    def __post_init__(self) -> None:
        table = self.table.sort_values(["omega_h", "attractor"], kind="stable").reset_index(drop=True)
        leaders = phase_copies(table, self.phase_states) if self.phase_states is not None else _read_leaders(table)
        labels, self.families = match_families(table, bifurcations=self.bifurcations, signature=self.signature,
                                               leaders=leaders)
        table["family"] = labels
        table["copy_of"] = table["attractor"].to_numpy()[leaders]
        groups = table.groupby(leaders)
        table["copies"] = groups["attractor"].transform("size")
        table["response_basin_fraction"] = groups["basin_fraction"].transform("sum")
        lead = [c for c in LEADING_COLUMNS if c in table.columns]
        self.table = table[lead + [c for c in table.columns if c not in lead]]
        self.chart = design_chart(self.table, threshold=self.threshold)
        self.bands = danger_bands(self.chart)

    def families_frame(self) -> pd.DataFrame:
        import pandas as pd

        return pd.DataFrame([f.row() for f in self.families])

    def bands_frame(self) -> pd.DataFrame:
        import pandas as pd

        columns = list(DangerBand.__dataclass_fields__)
        return pd.DataFrame([b.row() for b in self.bands], columns=columns)

    def sidecar(self) -> dict[str, Any]:
        return {"library": "twospeed", "version": library_version(), "python": platform.python_version(),
                **self.metadata, "threshold": self.threshold,
                "families": [f.row() for f in self.families], "danger_band": [b.row() for b in self.bands]}

    def write(self, out: str | Path) -> dict[str, Path]:
        """Write every table and the sidecars into ``out``; returns {name: path}."""
        out = Path(out)
        paths = {"attractors": write_table(self.table, out / "attractors.csv"),
                 "families": write_table(self.families_frame(), out / "families.csv"),
                 "design_chart": write_table(self.chart, out / "design_chart.csv"),
                 "danger_band": write_table(self.bands_frame(), out / "danger_band.csv")}
        paths["sidecar"] = out / "attractors.json"
        paths["sidecar"].write_text(json.dumps(self.sidecar(), indent=2, default=float))
        paths["danger_band_json"] = out / DANGER_BAND_FILE
        paths["danger_band_json"].write_text(json.dumps(
            {"threshold": self.threshold, "bands": [b.row() for b in self.bands],
             "parameters": self.metadata.get("parameters")}, indent=2, default=float))
        return paths


def _read_leaders(table: pd.DataFrame) -> list[int]:
    """The copy leaders a table read back from attractors.csv names (copy_of), else every row its own."""
    if "copy_of" not in table:
        return list(table.index)
    where = {(w, a): i for i, w, a in zip(table.index, table["omega_h"], table["attractor"])}
    return [where[(w, c)] for w, c in zip(table["omega_h"], table["copy_of"])]


def read_danger_band(path: str | Path) -> list[DangerBand]:
    """The bands of a ``danger_band.json`` written by :meth:`AtlasResult.write`."""
    data = json.loads(Path(path).read_text())
    return [DangerBand(**b) for b in data["bands"]]


def danger_band_lines(folder: str | Path, parameters: dict[str, Any], start: float, stop: float, *,
                      required: bool = False) -> list[str]:
    """What ``twospeed continue`` prints of the atlas in ``folder`` (its danger_band.json) for omega_h
    start-stop: one line per band, or why there is none. The atlas must be of ``parameters``
    (``Parameters.to_dict()``). ``required``: a missing file or another parameter set raises ValueError
    (the folder was named) instead of giving a line."""
    path = Path(folder) / DANGER_BAND_FILE
    if not path.exists():
        if required:
            raise ValueError(f"{path} does not exist; allowed: a folder written by 'twospeed attractors --out DIR'")
        return [f"no danger band: run 'twospeed attractors' (writes {path}) or give --atlas DIR"]
    if json.loads(path.read_text()).get("parameters") != parameters:
        if required:
            raise ValueError("its atlas is of another parameter set; allowed: an atlas of the parameters "
                             "continued here")
        return [f"no danger band: the atlas in {folder} is of another parameter set"]
    bands = [b for b in read_danger_band(path) if b.omega_h_high >= start and b.omega_h_low <= stop]
    if not bands:
        return [f"atlas {folder}: no danger band within omega_h {start:g}-{stop:g}"]
    return [f"atlas {folder}: {b.describe()}" for b in bands]
