"""Section 8: the benchmark scripts' output, kept in docs/data/bench_*.txt."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from .common import DATA, ROOT, log


def run() -> None:
    """Run the core and FMU benchmark scripts; their output goes to docs/data/bench_*.txt."""
    for script, args in (("bench_core.py", ["--no-ivp"]), ("bench_fmu.py", [])):
        log(f"benchmark {script}")
        proc = subprocess.run(
            [sys.executable, str(ROOT / "benchmarks" / script), *args],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=1800,
        )
        text = proc.stdout + (f"\n[stderr]\n{proc.stderr[-2000:]}" if proc.returncode else "")
        (DATA / f"bench_{Path(script).stem}.txt").write_text(text)
        print(text)
