"""Benchmark of the scenario runner: prints figures, asserts nothing.

    .venv/bin/python benchmarks/bench_scenarios.py          # reduced grid (omega_h step 0.05), ~3 min
    .venv/bin/python benchmarks/bench_scenarios.py --full   # the standard grid (step 0.01), ~15 min

1. Speed-up of 2 local workers over 1 on the module study through the FMU (target >= 1.8x).
2. Wall time of the seed's whole study set (module + clutch-stiffness studies, up + down) through the
   FMU with 2 workers, against the library's direct study of the same set (target: within 1.5x).
3. The FMU-driven sweep against the library's direct sweep: agreement at every point.
Needs dist/*.fmu (python build_fmu.py). Other load on the machine shows in the figures.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from twospeed import Parameters, SweepSettings, study, sweep  # noqa: E402
from twospeed.cosim.runner import run_scenario  # noqa: E402
from twospeed.sweep import clutch_stiffness_variants, module_variants  # noqa: E402

MODULES_M = [0.002, 0.0025, 0.003, 0.004, 0.005, 0.006, 0.008]
CLUTCH_NM_PER_RAD = [2.0e4, 2.0e5, 1.0e6, 2.0e6]


def _study_file(folder: Path, name: str, parameter: str, values: list[float], step: float, workers: int) -> Path:
    path = folder / f"{name}.toml"
    path.write_text(f"""
kind = "study"
title = "{name}"
description = "benchmark"
[fmu]
path = "{ROOT / 'dist' / 'TwoSpeedTransmission.fmu'}"
[study]
parameter = "{parameter}"
values = {values!r}
workers = {workers}
[sweep]
omega_h_start = 0.1
omega_h_stop = 2.5
omega_h_step = {step}
""")
    return path


def _timed(fn):
    t0 = time.perf_counter()
    result = fn()
    return time.perf_counter() - t0, result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--full", action="store_true", help="the standard omega_h step 0.01 instead of 0.05")
    args = parser.parse_args()
    step = 0.01 if args.full else 0.05
    print(f"load average at start: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; omega_h step {step}")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        # warm the FMU's numba cache (extracted once to a stable folder)
        warm = _study_file(tmp, "warm", "module_m", [0.005], 0.5, 1)
        run_scenario(warm, tmp / "warm_out", progress=False)

        t1, r1 = _timed(lambda: run_scenario(_study_file(tmp, "module_1", "module_m", MODULES_M, step, 1),
                                             tmp / "m1", progress=False))
        t2, r2 = _timed(lambda: run_scenario(_study_file(tmp, "module_2", "module_m", MODULES_M, step, 2),
                                             tmp / "m2", progress=False))
        assert not r1.failures and not r2.failures, (r1.failures, r2.failures)
        print(f"module study through the FMU (7 variants, up + down): 1 worker {t1:.1f} s, 2 workers {t2:.1f} s, "
              f"speed-up {t1 / t2:.2f}x (target >= 1.8x)")

        tc, rc = _timed(lambda: run_scenario(_study_file(tmp, "clutch_2", "clutch_stiffness_Nm_per_rad",
                                                         CLUTCH_NM_PER_RAD, step, 2), tmp / "c2", progress=False))
        fmu_set = t2 + tc
        settings = SweepSettings(omega_h_step=step)
        variants = {**module_variants(), **clutch_stiffness_variants()}
        study(variants, settings=settings, workers=2)  # warm the library's workers' cache
        tl, _ = _timed(lambda: study(variants, settings=settings, workers=2))
        print(f"seed study set (11 variants, up + down, 2 workers): FMU {fmu_set:.1f} s, library {tl:.2f} s, "
              f"ratio {fmu_set / tl:.1f}x (target <= 1.5x)")

        import pandas as pd

        table = pd.read_csv(r2.tables["sweep"])
        p = Parameters()
        for direction in ("up", "down"):
            fmu = table[(table["variant"] == "module_m = 0.005") & (table["table"] == f"sweep_{direction}")]
            lib = sweep(p, direction, settings=settings).to_dataframe()
            cols = ["rms_dte1_um", "odte1_um", "kv1", "rms_dte2_um", "odte2_um", "kv2"]
            worst = ((fmu[cols].to_numpy() - lib[cols].to_numpy()) / lib[cols].to_numpy()).__abs__().max(axis=1)
            print(f"standard set {direction}: FMU vs library, worst metric difference per point: median "
                  f"{pd.Series(worst).median():.2e}; within 2 % at {int((worst < 0.02).sum())} of {len(worst)} "
                  f"points; within 0.5 % at {int((worst < 0.005).sum())}")


if __name__ == "__main__":
    main()
