"""No module of the repository is over 600 lines (vendored code aside): past that a module has more than one job.

Vendored code is a folder with a PROVENANCE.md (the upstream it was taken from); everything else counts.
A module over the limit today is listed in OVER_LIMIT with why, until it is split.
"""

from __future__ import annotations

import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MAX_LINES = 600
SOURCE_SUFFIXES = (".py", ".c", ".cpp", ".h")
OVER_LIMIT: dict[str, str] = {}
"""Modules over the limit today, each with the work that splits it."""


def _tracked_sources() -> list[Path]:
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    return [ROOT / f for f in files if f.endswith(SOURCE_SUFFIXES)]


def _vendored(path: Path) -> bool:
    return any((ROOT / folder / "PROVENANCE.md").is_file() for folder in path.relative_to(ROOT).parents[:-1])


def _line_counts() -> dict[str, int]:
    return {p.relative_to(ROOT).as_posix(): len(p.read_text(errors="replace").splitlines())
            for p in _tracked_sources() if not _vendored(p)}


def test_the_vendored_export_libraries_are_recognised_by_their_provenance():
    counts = _line_counts()
    assert not [f for f in counts if f.startswith(("buildtools/pythonfmu-export/", "buildtools/pythonfmu3-export/"))]
    assert "buildtools/fmu_bootstrap.c" in counts  # our own C code counts


def test_no_module_is_over_600_lines():
    over = {f: n for f, n in _line_counts().items() if n > MAX_LINES and f not in OVER_LIMIT}
    assert not over, f"modules over {MAX_LINES} lines (split them by concern): {over}"


def test_every_listed_exception_is_still_over_the_limit():
    counts = _line_counts()
    done = [f for f in OVER_LIMIT if counts.get(f, 0) <= MAX_LINES]
    assert not done, f"{done} are within {MAX_LINES} lines now (or gone): take them off OVER_LIMIT"
