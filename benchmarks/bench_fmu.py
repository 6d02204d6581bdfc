"""Benchmark of the TwoSpeedTransmission FMU under fmpy (prints figures, asserts nothing).

    python benchmarks/bench_fmu.py [path/to/TwoSpeedTransmission.fmu]

Figures: microseconds per doStep at communication steps of one pair-12 mesh
period and of 1 ms; the FMU-driven cost of one sweep point (400 + 50 mesh
periods at constant speed, one doStep per period) against the library's direct
kernel, and the same 450 periods through the FMU's kernel alone
(``twospeed._drive.communication_step`` called from Python, no FMI layer: the
floor of the FMU's figure, since the torque-driven kernel evaluates the mesh
excitation from the angles at every RK4 stage where the sweep kernel reads a
table); load-to-first-step time (instantiate + initialize + first doStep) in a
fresh process, cold (FMU extracted to a new folder: numba's cache misses) and
warm (extracted once to a stable folder, cache filled by an earlier process).
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_FMU = ROOT / "dist" / "TwoSpeedTransmission.fmu"

_LOAD_SCRIPT = r"""
import json, sys, time
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave
fmu, unzip = sys.argv[1], sys.argv[2]
md = read_model_description(fmu)
t0 = time.perf_counter()
s = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier,
              instanceName="bench")
s.instantiate()
t1 = time.perf_counter()
s.setupExperiment(startTime=0.0)
s.enterInitializationMode()
s.exitInitializationMode()
t2 = time.perf_counter()
s.doStep(0.0, 1e-3)
t3 = time.perf_counter()
s.terminate()
s.freeInstance()
print(json.dumps({"instantiate": t1 - t0, "initialize": t2 - t1, "first_step": t3 - t2, "total": t3 - t0}))
"""


def _extract(fmu: Path, folder: Path) -> Path:
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(folder)
    for so in (folder / "binaries").rglob("*.so"):
        so.chmod(0o755)
    return folder


def _load_time(fmu: Path, unzip: Path) -> dict[str, float]:
    proc = subprocess.run([sys.executable, "-c", _LOAD_SCRIPT, str(fmu), str(unzip)], capture_output=True,
                          text=True, timeout=300)
    if proc.returncode != 0:
        raise RuntimeError(f"load process exited with {proc.returncode}: {proc.stderr[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _fmu_steps(fmu: Path, unzip: Path, omega_h: float) -> dict[str, float]:
    """In this process: per-doStep cost at one mesh period and 1 ms, and one sweep point driven by doSteps."""
    from fmpy import read_model_description
    from fmpy.fmi2 import FMU2Slave

    from twospeed import Parameters

    p = Parameters()
    omega_1 = omega_h * p.derived.omega_n_rad_s / p.teeth_1
    period = 2.0 * math.pi / (p.teeth_1 * omega_1)
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    s = FMU2Slave(guid=md.guid, unzipDirectory=str(unzip), modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="bench")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.setReal([vr["omega_1_start_rad_s"]], [omega_1])
    s.exitInitializationMode()
    outputs = [vr[n] for n in ("mesh_force_12_max_N", "dte_12_rms_m", "clutch_windup_rms_rad")]
    state = s.getFMUstate()
    result: dict[str, float] = {}
    for label, h, count in (("period", period, 450), ("1ms", 1e-3, 200)):
        s.setFMUstate(state)
        t = 0.0
        t0 = time.perf_counter()
        for i in range(count):
            s.doStep(t, h)
            t = (i + 1) * h
        elapsed = time.perf_counter() - t0
        result[f"us_per_step_{label}"] = elapsed / count * 1e6
        result[f"internal_steps_{label}"] = s.getInteger([vr["internal_steps"]])[0]
    # one sweep point as a master would run it: 400 + 50 periods, reading the window outputs every period
    s.setFMUstate(state)
    t0 = time.perf_counter()
    for i in range(450):
        s.doStep(i * period, period)
        s.getReal(outputs)
    result["sweep_point_s"] = time.perf_counter() - t0
    s.freeFMUstate(state)
    s.terminate()
    s.freeInstance()
    return result


def _kernel_point(omega_h: float) -> tuple[float, int]:
    """The FMU's kernel alone over 450 periods, one call per period: (best time s, RK4 steps per period)."""
    import numpy as np

    from twospeed import Parameters
    from twospeed import _drive as D
    from twospeed.eigen import highest_frequency_rad_s
    from twospeed.equations import pack, static_state

    p = Parameters()
    v0 = pack(p)
    omega_1 = omega_h * p.derived.omega_n_rad_s / p.teeth_1
    period = 2.0 * math.pi / (p.teeth_1 * omega_1)
    n = max(1, math.ceil(period / D.step_size_s(p.teeth_1 * omega_1, highest_frequency_rad_s(p)) * (1.0 - 1e-12)))
    x0 = static_state(p)
    x0[6:] = D.rigid_speeds(v0, omega_1)
    weights = D.mean_speed_weights(v0)
    acc, out, window = np.zeros(D.S_SIZE), np.zeros(D.O_SIZE), np.zeros(D.C_SIZE)
    general = D.clutch_specialization(v0)
    best = math.inf
    for _ in range(4):  # the first run loads or compiles
        x, v = x0.copy(), v0.copy()
        t0 = time.perf_counter()
        for _ in range(450):
            D.communication_step(x, period / n, n, p.torque_drive_Nm, p.derived.torque_load_Nm, v, acc, out, weights,
                                 window, general)
        best = min(best, time.perf_counter() - t0)
    return best, n


def _library_point(omega_h: float) -> float:
    from twospeed import Parameters, SweepSettings, sweep

    settings = SweepSettings(omega_h_start=omega_h, omega_h_stop=omega_h)
    sweep(Parameters(), "up", settings=settings)  # JIT / cache load
    best = math.inf
    for _ in range(5):
        t0 = time.perf_counter()
        sweep(Parameters(), "up", settings=settings)
        best = min(best, time.perf_counter() - t0)
    return best


def main(argv: list[str]) -> int:
    fmu = Path(argv[0]) if argv else DEFAULT_FMU
    if not fmu.is_file():
        print(f"{fmu} not found: run `python build_fmu.py` first", file=sys.stderr)
        return 1
    omega_h = 1.0
    with tempfile.TemporaryDirectory(prefix="bench_fmu_") as tmp:
        stable = _extract(fmu, Path(tmp) / "stable")
        cold = _load_time(fmu, stable)  # first process on this folder: numba compiles and fills the cache
        warm = min((_load_time(fmu, stable) for _ in range(3)), key=lambda r: r["total"])
        fresh = _load_time(fmu, _extract(fmu, Path(tmp) / "fresh"))
        steps = _fmu_steps(fmu, stable, omega_h)
    lib = _library_point(omega_h)
    kernel, n_per_period = _kernel_point(omega_h)
    print(f"TwoSpeedTransmission FMU benchmark (fmpy, omega_h = {omega_h}, standard parameters)")
    print(f"  doStep, one mesh period : {steps['us_per_step_period']:9.1f} us "
          f"({steps['internal_steps_period']} internal RK4 steps)")
    print(f"  doStep, 1 ms            : {steps['us_per_step_1ms']:9.1f} us "
          f"({steps['internal_steps_1ms']} internal RK4 steps)")
    print(f"  sweep point via FMU     : {steps['sweep_point_s'] * 1e3:9.2f} ms (450 doSteps of one period)")
    print(f"  sweep point, library    : {lib * 1e3:9.2f} ms (twospeed.sweep, one point)")
    print(f"  ratio FMU / library     : {steps['sweep_point_s'] / lib:9.2f} x   (target <= 1.3 x)")
    print(f"  sweep point, FMU kernel : {kernel * 1e3:9.2f} ms (450 calls of communication_step, no FMI; "
          f"{kernel / (450 * n_per_period) * 1e9:.0f} ns per RK4 step; {kernel / lib:.2f} x the library)")
    for label, r in (("cold (fresh folder)", fresh), ("cold (first on stable)", cold), ("warm (stable folder)", warm)):
        print(f"  load-to-first-step {label:24s}: {r['total']:6.3f} s  (instantiate {r['instantiate']:.3f}, "
              f"initialize {r['initialize']:.3f}, first doStep {r['first_step']:.3f})")
    print("  target: warm <= 0.5 s")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
