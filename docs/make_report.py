"""Regenerate the validation report's data and figures (docs/data/*.csv, docs/figures/*.png).

    .venv/bin/python docs/make_report.py            # everything, 45 min on a shared 2-core machine
    .venv/bin/python docs/make_report.py --no-bench # skip the benchmark scripts
    .venv/bin/python docs/make_report.py --only continuation,fmu   # some sections (others untouched)

Every study and analysis runs through the library APIs (twospeed.analysis.sweep, .nonlinear,
.continuation, .eigen) or the scenario runner (twospeed.cosim.runner, the FMUs in
dist/, built by build_fmu.py when missing). Each section (a module of docs/report/) prints
the numbers the text of docs/validation.md cites; all of them are also written to
docs/data/numbers.json. Nothing in the library or the scenarios is modified:
scenario variants (the other clutch law) are copies in a temporary folder.
"""

from __future__ import annotations

import argparse
import json
import os
import time

for _threads in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    # one BLAS thread: the report runs two worker processes on a shared 2-core machine, and threaded BLAS
    # turns the shooting's 100-600-unknown solves from 0.5 ms into 0.2 s there
    os.environ.setdefault(_threads, "1")

from report import (  # noqa: E402 - after the thread limits, which numpy reads when it loads
    attractors,
    bench,
    checks,
    claims,
    clutch_line,
    continuation,
    figures,
    fmu,
    nonlinear,
    record_window,
    standard,
    step,
    studies,
    system,
    transient,
    velocity,
)
from report.common import DATA, FIG, NUMBERS, START_S, log  # noqa: E402

#: The sections in the order a full run takes them (later ones read what earlier ones wrote to docs/data).
SECTIONS = {
    "checks": checks.run,
    "standard": standard.run,
    "studies": studies.run,
    "clutch_line": clutch_line.run,
    "velocity": velocity.run,
    "transient": transient.run,
    "record_window": record_window.run,
    "step": step.run,
    "nonlinear": nonlinear.run,
    "attractors": attractors.run,
    "continuation": continuation.run,
    "claims": claims.run,
    "figures": figures.run,
    "fmu": fmu.run,
    "system": system.run,
    "bench": bench.run,
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--only", default="", help=f"comma-separated sections out of {', '.join(SECTIONS)}")
    ap.add_argument("--no-bench", action="store_true", help="skip the benchmark scripts")
    args = ap.parse_args()
    chosen = [s for s in args.only.split(",") if s] or [s for s in SECTIONS if not (s == "bench" and args.no_bench)]
    bad = [s for s in chosen if s not in SECTIONS]
    if bad:
        ap.error(f"unknown section(s) {bad}; allowed: {list(SECTIONS)}")
    DATA.mkdir(parents=True, exist_ok=True)
    FIG.mkdir(parents=True, exist_ok=True)
    numbers_path = DATA / "numbers.json"
    if args.only and numbers_path.exists():
        NUMBERS.update(json.loads(numbers_path.read_text()))
    log(f"sections: {', '.join(chosen)}; load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    for name in chosen:
        t = time.perf_counter()
        SECTIONS[name]()
        NUMBERS[f"section_wall_s[{name}]"] = round(time.perf_counter() - t, 1)
        numbers_path.write_text(json.dumps(NUMBERS, indent=1, default=str))
    NUMBERS["total_wall_s"] = round(time.perf_counter() - START_S, 1)
    numbers_path.write_text(json.dumps(NUMBERS, indent=1, default=str))
    log(
        f"done: docs/data/numbers.json, {len(list(FIG.glob('*.png')))} figures, "
        f"{sum(f.stat().st_size for f in FIG.glob('*.png')) / 1e6:.2f} MB"
    )


if __name__ == "__main__":
    main()
