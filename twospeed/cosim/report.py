"""What a scenario run produced: tables, failures, figures and wall time (written by the runner and the system run)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from .scenario import Scenario

__all__ = ["RunReport"]


@dataclass
class RunReport:
    """What a run produced: per-variant tables and failures, wall time."""

    scenario: Scenario
    out: Path
    tables: dict[str, Path] = field(default_factory=dict)
    failures: dict[str, str] = field(default_factory=dict)
    figures: list[Path] = field(default_factory=list)
    wall_time_s: float = 0.0
