"""Benchmark of the scenario runner through the FMU against the library: prints figures, asserts nothing.

    .venv/bin/python benchmarks/bench_scenarios.py [--fmu dist/TwoSpeedTransmission.fmu] [--before OLD.fmu]
                                                   [--full] [--speed-up]

Per FMU (with ``--before``, an older FMU is measured in the same run, by the same runner):

1. the standard stepped sweep (up and down) through the FMU against the library's ``sweep`` over the same
   points (target: within 1.5x), and the agreement of the two per point; runs without figures (the library's
   sweep draws none), whose time is printed apart;
2. the seed's study set (module and clutch-stiffness studies, 11 variants, up + down = 22 jobs, 2 workers)
   through the FMU against the library's direct ``study`` of the same set (target: within 2x).

``--speed-up`` adds the speed-up of 2 local workers over 1 on the module study. The default grid has an
omega_h step of 0.05 (``--full``: docs/model.md's 0.01). Other load on the machine shows in the figures: the
load average at the start is printed.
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
from twospeed.analysis.sweep import clutch_stiffness_variants, module_variants  # noqa: E402
from twospeed.cosim.runner import run_scenario  # noqa: E402

MODULES_M = [0.002, 0.0025, 0.003, 0.004, 0.005, 0.006, 0.008]
CLUTCH_NM_PER_RAD = [2.0e4, 2.0e5, 1.0e6, 2.0e6]
METRICS = ["rms_dte1_um", "odte1_um", "kv1", "rms_dte2_um", "odte2_um", "kv2"]
AGREEMENT = 0.02  # relative, the agreement of FMU and library sweeps at periodic points (docs/model.md)


def _scenario_file(folder: Path, name: str, fmu: Path, step: float, *, study_of: tuple[str, list] | None = None,
                   workers: int = 2) -> Path:
    path = folder / f"{name}.toml"
    head = f'kind = "{"study" if study_of else "sweep"}"\ntitle = "{name}"\ndescription = "benchmark"\n'
    body = f'[fmu]\npath = "{fmu}"\n'
    if study_of:
        body += f'[study]\nparameter = "{study_of[0]}"\nvalues = {study_of[1]!r}\nworkers = {workers}\n'
    body += f"[sweep]\nomega_h_start = 0.1\nomega_h_stop = 2.5\nomega_h_step = {step}\n"
    path.write_text(head + body)
    return path


def _timed(fn):
    t0 = time.perf_counter()
    result = fn()
    return time.perf_counter() - t0, result


def _agreement(table_csv: Path, settings: SweepSettings) -> str:
    import pandas as pd

    table = pd.read_csv(table_csv)
    parts = []
    for direction in ("up", "down"):
        fmu = table[table["table"] == f"sweep_{direction}"]
        lib = sweep(Parameters(), direction, settings=settings).to_dataframe()
        worst = (abs(fmu[METRICS].to_numpy() - lib[METRICS].to_numpy()) / abs(lib[METRICS].to_numpy())).max(axis=1)
        parts.append(f"{direction}: within {AGREEMENT:.0%} at {int((worst < AGREEMENT).sum())} of {len(worst)} "
                     f"points (median worst metric {pd.Series(worst).median():.1e})")
    return "; ".join(parts)


def measure(fmu: Path, tmp: Path, step: float, settings: SweepSettings, library: dict[str, float]) -> dict:
    tmp.mkdir()
    # warm: extraction, per-user kernel cache
    run_scenario(_scenario_file(tmp, "warm", fmu, 0.5), tmp / "warm_out", progress=False, figures=False)
    t_sweep, r_sweep = _timed(lambda: run_scenario(_scenario_file(tmp, "standard", fmu, step), tmp / "standard",
                                                   progress=False, figures=False))
    t_mod, r_mod = _timed(lambda: run_scenario(_scenario_file(tmp, "module", fmu, step,
                                                              study_of=("module_m", MODULES_M)),
                                               tmp / "module", progress=False, figures=False))
    t_clu, r_clu = _timed(lambda: run_scenario(_scenario_file(tmp, "clutch", fmu, step,
                                                              study_of=("clutch_stiffness_Nm_per_rad",
                                                                        CLUTCH_NM_PER_RAD)),
                                               tmp / "clutch", progress=False, figures=False))
    t_figures, _ = _timed(lambda: run_scenario(_scenario_file(tmp, "standard", fmu, step), tmp / "standard",
                                               progress=False))  # resumes from the finished checkpoints: figures
    failures = {**r_sweep.failures, **r_mod.failures, **r_clu.failures}
    if failures:
        raise RuntimeError(f"{fmu}: {failures}")
    return {"sweep_s": t_sweep, "sweep_ratio": t_sweep / library["sweep_s"], "study_s": t_mod + t_clu,
            "study_ratio": (t_mod + t_clu) / library["study_s"],
            "agreement": _agreement(r_sweep.tables["sweep"], settings), "figures_s": t_figures}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--fmu", type=Path, default=ROOT / "dist" / "TwoSpeedTransmission.fmu")
    parser.add_argument("--before", type=Path, default=None, help="an older FMU, measured in the same run")
    parser.add_argument("--full", action="store_true", help="docs/model.md's omega_h step 0.01 instead of 0.05")
    parser.add_argument("--speed-up", action="store_true", help="also: 2 workers against 1 on the module study")
    args = parser.parse_args()
    step = 0.01 if args.full else 0.05
    settings = SweepSettings(omega_h_step=step)
    print(f"load average at start: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; omega_h step {step}")
    variants = {**module_variants(), **clutch_stiffness_variants()}
    study(variants, settings=settings, workers=2)  # warm the library's workers' cache
    library = {"sweep_s": _timed(lambda: [sweep(Parameters(), d, settings=settings) for d in ("up", "down")])[0],
               "study_s": _timed(lambda: study(variants, settings=settings, workers=2))[0]}
    fmus = {"after": args.fmu} if args.before is None else {"before": args.before, "after": args.fmu}
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for label, fmu in fmus.items():
            results[label] = measure(fmu, Path(tmp) / label, step, settings, library)
        if args.speed_up:
            one, _ = _timed(lambda: run_scenario(_scenario_file(Path(tmp), "module_1", args.fmu, step, workers=1,
                                                                study_of=("module_m", MODULES_M)),
                                                 Path(tmp) / "m1", progress=False, figures=False))
            two, _ = _timed(lambda: run_scenario(_scenario_file(Path(tmp), "module_2", args.fmu, step, workers=2,
                                                                study_of=("module_m", MODULES_M)),
                                                 Path(tmp) / "m2", progress=False, figures=False))
            print(f"module study through the FMU, 1 worker {one:.1f} s, 2 workers {two:.1f} s: speed-up "
                  f"{one / two:.2f}x")
    print(f"library: standard sweep up + down {library['sweep_s']:.2f} s; seed study set (2 workers) "
          f"{library['study_s']:.2f} s")
    for label, r in results.items():
        print(f"{label:6s}: standard sweep through the FMU {r['sweep_s']:.2f} s = {r['sweep_ratio']:.1f}x the "
              f"library (target <= 1.5x); seed study set {r['study_s']:.1f} s = {r['study_ratio']:.1f}x "
              f"(target <= 2x); the standard sweep's figures (not in these times) {r['figures_s']:.1f} s")
        print(f"        FMU against library: {r['agreement']}")


if __name__ == "__main__":
    main()
