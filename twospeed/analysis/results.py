"""Result objects of sweeps and studies: tables, CSV files and their JSON sidecars."""

from __future__ import annotations

import csv
import dataclasses
import functools
import json
import math
import platform
import re
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..core.metrics import METRIC_COLUMNS
from ..model.parameters import Parameters
from .protocol import SweepSettings

if TYPE_CHECKING:
    import pandas as pd

SOURCE_VERSION = "0.1.0"
"""This source tree's version (pyproject.toml's), reported where no installed metadata is found."""

__all__ = ["SweepResult", "StudyResult", "library_version", "write_table", "file_stem"]


@functools.cache
def library_version() -> str:
    """The installed twospeed version, or the source tree's (an FMU's resources copy is not installed).

    Read on first use: the installed metadata costs an FMU's start-up tens of ms.
    """
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("twospeed")
    except PackageNotFoundError:
        return SOURCE_VERSION


def file_stem(label: str) -> str:
    """A file-name stem for a variant label: its words and numbers joined by '_' ("m = 2 mm" -> "m_2_mm")."""
    words = re.findall(r"[A-Za-z0-9_.+-]+", label)
    return "_".join(w.strip("_") for w in words if w.strip("_")) or "variant"


def write_table(frame: pd.DataFrame, path: str | Path) -> Path:
    """Write a result table as CSV (10 significant digits), creating the folder; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    frame.to_csv(path, index=False, float_format="%.10g")
    return path


def _columns(rows: list[dict[str, float]]) -> list[str]:
    extra = [k for k in (rows[0] if rows else {}) if k not in METRIC_COLUMNS]
    return list(METRIC_COLUMNS) + extra


@dataclass
class SweepResult:
    """One sweep: a row of metrics per omega_h point, in the order run."""

    params: Parameters
    settings: SweepSettings
    direction: str
    fresh: bool
    rows: list[dict[str, float]]
    wall_time_s: float = math.nan
    final_state: np.ndarray | None = None

    def to_dataframe(self) -> pd.DataFrame:
        import pandas as pd

        return pd.DataFrame(self.rows, columns=_columns(self.rows))

    def column(self, name: str) -> np.ndarray:
        return np.array([r[name] for r in self.rows])

    def metadata(self) -> dict[str, Any]:
        """What the JSON sidecar holds: parameter set, derived values, procedure, versions, wall time."""
        return {
            "library": "twospeed",
            "version": library_version(),
            "python": platform.python_version(),
            "direction": self.direction,
            "fresh_start_each_point": self.fresh,
            "points_finished": len(self.rows),
            "points_planned": int(len(self.settings.grid())),
            "wall_time_s": self.wall_time_s,
            "procedure": dataclasses.asdict(self.settings),
            "parameters": self.params.to_dict(),
            "derived": dataclasses.asdict(self.params.derived),
        }

    def to_csv(self, path: str | Path) -> Path:
        """Write the table to path and the sidecar beside it (same name, .json)."""
        path = write_table(self.to_dataframe(), path)
        self.write_sidecar(path)
        return path

    def write_sidecar(self, csv_path: Path) -> Path:
        sidecar = Path(csv_path).with_suffix(".json")
        sidecar.write_text(json.dumps(self.metadata(), indent=2, default=float))
        return sidecar

    def open_incremental_csv(self, path: str | Path) -> Callable[[dict[str, float]], None]:
        """A writer appending one row per call, flushed at once, so an interrupted sweep keeps its points."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        state: dict[str, Any] = {"columns": None}
        path.write_text("")

        def write(row: dict[str, float]) -> None:
            with path.open("a", newline="") as fh:
                writer = csv.writer(fh)
                if state["columns"] is None:
                    state["columns"] = _columns([row])
                    writer.writerow(state["columns"])
                writer.writerow([f"{row[c]:.10g}" for c in state["columns"]])

        return write


@dataclass
class StudyResult:
    """Sweeps of several parameter variants: results[(label, direction)]; failures keep their partial points."""

    name: str
    variants: dict[str, Parameters]
    settings: SweepSettings
    results: dict[tuple[str, str], SweepResult] = field(default_factory=dict)
    errors: dict[tuple[str, str], str] = field(default_factory=dict)
    wall_time_s: float = math.nan
    last_label: str = ""

    def add(self, label: str, direction: str, result: SweepResult | None, error: str | None) -> None:
        if result is not None:
            self.results[(label, direction)] = result
        if error is not None:
            self.errors[(label, direction)] = error
        self.last_label = f"{label} {direction}"

    def ordered(self) -> list[tuple[str, str, SweepResult]]:
        """(label, direction, result) in variant order, up before down."""
        order = {label: i for i, label in enumerate(self.variants)}
        keys = sorted(self.results, key=lambda k: (order[k[0]], k[1] != "up"))
        return [(k[0], k[1], self.results[k]) for k in keys]

    def to_dataframe(self) -> pd.DataFrame:
        import pandas as pd

        frames = []
        for label, direction, res in self.ordered():
            df = res.to_dataframe()
            df.insert(0, "direction", direction)
            df.insert(0, "variant", label)
            frames.append(df)
        return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()

    def to_csv(self, path: str | Path) -> Path:
        """All variants in one long table, plus a JSON sidecar with every variant's parameters and errors."""
        path = write_table(self.to_dataframe(), path)
        meta = {
            "library": "twospeed",
            "version": library_version(),
            "study": self.name,
            "wall_time_s": self.wall_time_s,
            "procedure": dataclasses.asdict(self.settings),
            "variants": {label: p.to_dict() for label, p in self.variants.items()},
            "sweep_wall_time_s": {f"{k[0]} {k[1]}": r.wall_time_s for k, r in self.results.items()},
            "errors": {f"{k[0]} {k[1]}": e for k, e in self.errors.items()},
        }
        path.with_suffix(".json").write_text(json.dumps(meta, indent=2, default=float))
        return path
