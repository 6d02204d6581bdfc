"""What every section of the report shares: the output folders, the cited numbers, the log, figures, the standard set.

The numbers a section cites are collected in :data:`NUMBERS` (written to docs/data/numbers.json by the driver).
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from twospeed import Parameters, plotting

ROOT = Path(__file__).resolve().parents[2]
DOCS = ROOT / "docs"
DATA = DOCS / "data"
FIG = DOCS / "figures"
DPI = 110
"""Resolution of the report's figures (dots per inch)."""

NUMBERS: dict[str, object] = {}
"""Every number the text of docs/validation.md cites, keyed by name."""
START_S = time.perf_counter()
"""When the run started (s, performance counter): the log's clock."""


def log(msg: str) -> None:
    """Print msg with the seconds since the run started."""
    print(f"[{time.perf_counter() - START_S:7.1f} s] {msg}", flush=True)


def note(key: str, value: object) -> None:
    """Record a number the text cites and print it."""
    if isinstance(value, (np.floating, np.integer)):
        value = value.item()
    NUMBERS[key] = value
    print(f"    {key} = {value}", flush=True)


def plt():
    """matplotlib.pyplot, on a non-interactive backend where there is no display (the library's choice)."""
    return plotting._pyplot()


def savefig(fig, name: str) -> None:
    """Write fig to docs/figures/name and release it."""
    plotting.save(fig, FIG / name, dpi=DPI)
    log(f"figure docs/figures/{name}")


def max_and_median(values: np.ndarray, where: np.ndarray, name: str) -> dict[str, float]:
    """The largest and the median of values[where], as columns max_name and median_name of a table row."""
    return {f"max_{name}": values[where].max(), f"median_{name}": np.median(values[where])}


def significant(x: float, digits: int = 3) -> float:
    """x rounded to digits significant digits, as the text quotes it."""
    return float(f"{x:.{digits}g}")


def note_rows(table: pd.DataFrame, key: str, *, rounded: Sequence[str], counts: Sequence[str] = ()) -> None:
    """Note every row of table under key (a format string over its columns): the rounded columns to three
    significant digits, then the counts as integers."""
    for row in table.to_dict("records"):
        note(key.format(**row), (*(significant(row[c]) for c in rounded), *(int(row[c]) for c in counts)))


def write_table(frame: pd.DataFrame, name: str, *, digits: int, shown_digits: int | None = None) -> None:
    """Write frame to docs/data/name (digits significant digits) and print it (shown_digits, else pandas' own)."""
    frame.to_csv(DATA / name, index=False, float_format=f"%.{digits}g")
    shown = None if shown_digits is None else (lambda x: f"{x:.{shown_digits}g}")
    print(frame.to_string(index=False, float_format=shown))


def rel(a, b) -> np.ndarray:
    """|a - b| / |b| elementwise (b = 0 counts as the smallest positive float)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    return np.abs(a - b) / np.maximum(np.abs(b), 1e-300)


P = Parameters()
"""The standard parameter set (5 mm module), the one most sections study."""
OMEGA_N = P.derived.omega_n_rad_s
"""The standard set's reference frequency omega_n (rad/s): omega_h = omega_m1 / omega_n."""
XLABEL = "omega_h = omega_m1 / omega_n (-)"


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
