"""Result objects of the nonlinear tools: time histories, Poincare sections, classifications, bifurcation diagrams.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np

from ...model.parameters import Parameters
from ..protocol import SweepSettings
from ..results import library_version, write_table
from .elastic import ELASTIC_NAMES
from .maps import KINDS, Kind, LyapunovEstimate
from .settings import SectionSettings

if TYPE_CHECKING:
    import pandas as pd

__all__ = ["Section", "TimeHistory", "PoincareSection", "Classification", "BifurcationResult"]

Section = Literal["mesh", "common"]


class _ElasticColumns:
    """Named views (um, mrad) of the ``elastic`` array (:data:`ELASTIC_NAMES` columns) of a result."""

    elastic: np.ndarray

    @property
    def dte1_um(self) -> np.ndarray:
        return self.elastic[:, 0] * 1e6

    @property
    def dte2_um(self) -> np.ndarray:
        return self.elastic[:, 4] * 1e6

    @property
    def windup_mrad(self) -> np.ndarray:
        return self.elastic[:, 2] * 1e3


@dataclass(frozen=True)
class TimeHistory(_ElasticColumns):
    """States after every RK4 step of whole mesh periods at one omega_h."""

    omega_h: float
    time_s: np.ndarray
    """From the start of the recorded periods."""
    states: np.ndarray = field(repr=False)
    """(steps, 12) absolute states in :mod:`twospeed.model.dofs` order."""
    elastic: np.ndarray = field(repr=False)
    """(steps, 10) elastic coordinates, :data:`ELASTIC_NAMES`."""
    steps_per_period: int
    period_index_start: int
    """Period index (modulo the common period) at the start."""

    def to_dataframe(self) -> pd.DataFrame:
        import pandas as pd

        return pd.DataFrame({"time_s": self.time_s, **{n: self.elastic[:, i] for i, n in enumerate(ELASTIC_NAMES)}})

    def to_csv(self, path: str | Path) -> Path:
        return write_table(self.to_dataframe(), path)


@dataclass(frozen=True)
class PoincareSection(_ElasticColumns):
    """Section points of the response at one omega_h (see the module doc for the two sections)."""

    omega_h: float
    per: Section
    states: np.ndarray = field(repr=False)
    """(points, 12) absolute states at the section."""
    elastic: np.ndarray = field(repr=False)
    """(points, 10) elastic coordinates, :data:`ELASTIC_NAMES`."""
    period_s: float
    """Time between points: a mesh period or a common period (s)."""
    common_periods: int
    """Pair-12 mesh periods in a common period."""
    first_period_index: int = 0
    """Period index (pair-12 periods since both mesh phases were 0, modulo the common period) at the first point."""

    def common(self) -> PoincareSection:
        """The common section of a mesh section (every q-th point, where both mesh phases are 0)."""
        if self.per == "common":
            return self
        q = self.common_periods
        first = (-self.first_period_index) % q
        return PoincareSection(self.omega_h, "common", self.states[first::q], self.elastic[first::q],
                               self.period_s * q, q, 0)

    def to_dataframe(self) -> pd.DataFrame:
        import pandas as pd

        df = pd.DataFrame({n: self.elastic[:, i] for i, n in enumerate(ELASTIC_NAMES)})
        df.insert(0, "point", np.arange(len(df)))
        df.insert(0, "omega_h", self.omega_h)
        return df

    def to_csv(self, path: str | Path) -> Path:
        return write_table(self.to_dataframe(), path)


@dataclass(frozen=True)
class Classification:
    """Period, kind and largest Lyapunov exponent of the response at one omega_h."""

    omega_h: float
    kind: Kind
    period_mesh: int | None
    """Smallest period of the mesh section (pair-12 mesh periods), None if none up to q max_subharmonic."""
    period_common: int | None
    """Smallest period of the common section (common periods); decides the kind."""
    residual_mesh: float
    """Cluster radius at period_mesh (or the smallest over all periods tested), over the amplitude."""
    residual_common: float
    separation_common: float
    """Smallest distance between the cluster means at period_common, over the amplitude (inf for period 1)."""
    lyapunov: LyapunovEstimate
    lyapunov_tol_per_s: float
    amplitude_m: float
    """RMS oscillation of the response in the energy norm (m), the scale of the tolerances."""
    settle_time_s: float
    """Simulated time after the transient until the decision."""
    steps_per_period: int
    common_periods: int
    section: PoincareSection = field(repr=False)
    """Mesh section of the last test window."""
    mesh_period_s: float
    """Pair-12 mesh period (s)."""
    final_state: np.ndarray = field(repr=False)
    final_period_index: int = 0

    @property
    def lyapunov_per_s(self) -> float:
        return self.lyapunov.exponent_per_s

    @property
    def lyapunov_per_mesh_period(self) -> float:
        """Exponent times the pair-12 mesh period (dimensionless)."""
        return self.lyapunov.exponent_per_s * self.mesh_period_s

    def row(self) -> dict[str, Any]:
        """A flat table row."""
        return {
            "omega_h": self.omega_h,
            "kind": self.kind,
            "period_mesh": self.period_mesh if self.period_mesh is not None else 0,
            "period_common": self.period_common if self.period_common is not None else 0,
            "residual_mesh": self.residual_mesh,
            "residual_common": self.residual_common,
            "separation_common": self.separation_common,
            "lyapunov_per_s": self.lyapunov_per_s,
            "lyapunov_per_mesh_period": self.lyapunov_per_mesh_period,
            "lyapunov_tol_per_s": self.lyapunov_tol_per_s,
            "lyapunov_max_log_growth": self.lyapunov.max_log_growth,
            "lyapunov_time_s": self.lyapunov.duration_s,
            "amplitude_um": self.amplitude_m * 1e6,
            "settle_time_s": self.settle_time_s,
            "steps_per_period": self.steps_per_period,
            "mesh_section_spread_um": float(np.ptp(self.section.dte1_um)),
            "common_section_spread_um": float(np.ptp(self.section.common().dte1_um)),
        }


@dataclass
class BifurcationResult:
    """A sweep classified point by point: the classification, the sweep metrics and the mesh sections."""

    params: Parameters
    settings: SweepSettings
    section_settings: SectionSettings
    direction: str
    points: list[Classification]
    metrics: list[dict[str, float]]
    """The sweep metrics of docs/model.md section 8 over ``settings.record_periods`` after the decision, per point."""
    wall_time_s: float = math.nan

    @property
    def omega_h(self) -> np.ndarray:
        return np.array([c.omega_h for c in self.points])

    def kinds(self) -> list[str]:
        return [c.kind for c in self.points]

    def counts(self) -> dict[str, int]:
        """How many points of each kind (every kind listed)."""
        kinds = self.kinds()
        return {k: kinds.count(k) for k in KINDS}

    def ranges(self) -> list[tuple[str, float, float, int]]:
        """Runs of consecutive points (in omega_h order) of the same kind and period: (label, from, to, count)."""
        order = np.argsort(self.omega_h)
        runs: list[tuple[str, float, float, int]] = []
        for i in order:
            c = self.points[i]
            label = c.kind if c.kind != "subharmonic" else f"subharmonic-{c.period_common}"
            if runs and runs[-1][0] == label:
                runs[-1] = (label, runs[-1][1], c.omega_h, runs[-1][3] + 1)
            else:
                runs.append((label, c.omega_h, c.omega_h, 1))
        return runs

    def to_dataframe(self) -> pd.DataFrame:
        """One row per point: classification columns then the sweep metrics."""
        import pandas as pd

        rows = []
        for c, m in zip(self.points, self.metrics):
            row = c.row()
            row.update({k: v for k, v in m.items() if k not in row})
            rows.append(row)
        return pd.DataFrame(rows)

    def sections_dataframe(self, per: Section = "mesh") -> pd.DataFrame:
        """Long table of the section points of the last window of every point."""
        import pandas as pd

        frames = [(c.section if per == "mesh" else c.section.common()).to_dataframe() for c in self.points]
        return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()

    def to_csv(self, path: str | Path, *, sections: Section | None = "common") -> Path:
        """Write the point table to path, a JSON sidecar beside it (.json) and, unless sections is None,
        the section points of the last window of every point (``*_sections.csv``; "mesh" is q times larger)."""
        import json

        path = write_table(self.to_dataframe(), path)
        if sections is not None:
            self.sections_dataframe(sections).to_csv(path.with_name(path.stem + "_sections.csv"), index=False,
                                                     float_format="%.8g")
        meta = {
            "library": "twospeed",
            "version": library_version(),
            "direction": self.direction,
            "wall_time_s": self.wall_time_s,
            "counts": self.counts(),
            "procedure": asdict(self.settings),
            "section_procedure": asdict(self.section_settings),
            "parameters": self.params.to_dict(),
        }
        path.with_suffix(".json").write_text(json.dumps(meta, indent=2, default=float))
        return path
