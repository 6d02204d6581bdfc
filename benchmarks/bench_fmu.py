"""Benchmark of the TwoSpeedTransmission FMU under fmpy: prints figures (and ratios) from one run, asserts nothing.

    python benchmarks/bench_fmu.py [FMU] [--before OLD.fmu]

With ``--before`` both FMUs are measured in the same run, side by side (for
example one built from an older commit). Every figure comes from processes of
their own (one slave module per process):

- start-up, each in a new process: a fresh extraction folder reaching its
  first doStep (instantiate + initialize + first doStep), on a machine that has
  never run the FMU (empty per-user cache: a new HOME) and on one that has;
  ``fmpy.simulate_fmu`` of the default 0.1 s (fmpy extracts to a new folder);
- per FMI call (preallocated ctypes arrays, as a C host calls them; best of
  several rounds): doStep of one pair-12 mesh period (64 internal RK4 steps at
  omega_h = 1) and of 1 ms, doStep overhead beyond the FMU's own kernel on the
  same step, getReal of every Real output and of one, setReal of the two inputs;
- one sweep point (400 + 50 mesh periods, one doStep and one getReal of the
  window statistics per period) against the library's sweep point;
- the FMU's kernel alone per RK4 step (each FMU's own copy, in a process of its own) against the sweep
  kernel's, and the doStep overhead beyond it.
"""

from __future__ import annotations

import argparse
import ctypes
import json
import math
import os
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_FMU = ROOT / "dist" / "TwoSpeedTransmission.fmu"
OMEGA_H = 1.0
SWEEP_POINT_PERIODS = 450  # 400 transient + 50 recorded mesh periods (docs/model.md, sweep procedure)
ROUNDS = 15  # best of: per-call figures (many short rounds: some land in a quiet moment of a shared machine)

_LOAD_SCRIPT = r"""
import json, sys, time
t0 = time.perf_counter()
from fmpy import read_model_description
from fmpy.fmi2 import FMU2Slave
fmu, unzip = sys.argv[1], sys.argv[2]
md = read_model_description(fmu)
t1 = time.perf_counter()
s = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier,
              instanceName="bench")
s.instantiate()
t2 = time.perf_counter()
s.setupExperiment(startTime=0.0)
s.enterInitializationMode()
s.exitInitializationMode()
t3 = time.perf_counter()
s.doStep(0.0, 1e-3)
t4 = time.perf_counter()
s.terminate()
s.freeInstance()
print(json.dumps({"import_fmpy": t1 - t0, "instantiate": t2 - t1, "initialize": t3 - t2, "first_step": t4 - t3,
                  "total": t4 - t1}))
"""

_SIMULATE_SCRIPT = r"""
import json, sys, time
t0 = time.perf_counter()
import fmpy
result = fmpy.simulate_fmu(sys.argv[1])
print(json.dumps({"total": time.perf_counter() - t0, "rows": len(result)}))
"""


def _extract(fmu: Path, folder: Path) -> Path:
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(folder)
    for so in (folder / "binaries").rglob("*.so"):
        so.chmod(0o755)
    return folder


def _subprocess_json(args: list[str], *, home: Path | None = None) -> dict:
    env = dict(os.environ)
    if home is not None:
        env["HOME"] = str(home)  # a machine whose per-user caches are empty
    proc = subprocess.run([sys.executable, *args], capture_output=True, text=True, timeout=600, env=env)
    if proc.returncode != 0:
        raise RuntimeError(f"{args[:2]} exited with {proc.returncode}: {proc.stderr[-2000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _start_up(fmu: Path, tmp: Path) -> dict[str, float]:
    """Fresh-folder start-up on a new machine (new HOME) and on a used one; simulate_fmu of the default."""
    home = tmp / "home"
    home.mkdir()
    first = _subprocess_json(["-c", _LOAD_SCRIPT, str(fmu), str(_extract(fmu, tmp / "fresh-1"))], home=home)
    again = _subprocess_json(["-c", _LOAD_SCRIPT, str(fmu), str(_extract(fmu, tmp / "fresh-2"))], home=home)
    simulate = _subprocess_json(["-c", _SIMULATE_SCRIPT, str(fmu)], home=home)
    return {"fresh_new_machine_s": first["total"], "fresh_used_machine_s": again["total"],
            "initialize_new_machine_s": first["initialize"], "simulate_fmu_s": simulate["total"]}


def _best_us(fn, count: int) -> float:
    best = math.inf
    for _ in range(ROUNDS):
        t0 = time.perf_counter()
        for _ in range(count):
            fn()
        best = min(best, (time.perf_counter() - t0) / count)
    return best * 1e6


def per_call(fmu: str, unzip: str, omega_1: float) -> dict[str, float]:
    """In this process (one FMU per process): the per-call figures, as a C host would call the FMU.

    Imports nothing of the library (a slave imports the FMU's own copy of it, and one copy per process).
    """
    from fmpy import read_model_description
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(fmu)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    period = 2.0 * math.pi / (md_start(md, "teeth_1") * omega_1)
    s = FMU2Slave(guid=md.guid, unzipDirectory=unzip, modelIdentifier=md.coSimulation.modelIdentifier,
                  instanceName="bench")
    s.instantiate()
    s.setupExperiment(startTime=0.0)
    s.enterInitializationMode()
    s.setReal([vr["omega_1_start_rad_s"]], [omega_1])
    s.exitInitializationMode()
    c = s.component
    reals = [v.valueReference for v in md.modelVariables if v.type == "Real" and v.causality == "output"]
    all_refs = (ctypes.c_uint * len(reals))(*reals)
    all_values = (ctypes.c_double * len(reals))()
    one_ref = (ctypes.c_uint * 1)(vr["mesh_force_12_max_N"])
    one_value = (ctypes.c_double * 1)()
    in_refs = (ctypes.c_uint * 2)(vr["torque_drive_Nm"], vr["torque_load_Nm"])
    in_values = (ctypes.c_double * 2)()
    s.fmi2GetReal(c, in_refs, 2, in_values)  # set them to what they are
    win_refs = (ctypes.c_uint * 3)(vr["mesh_force_12_max_N"], vr["dte_12_rms_m"], vr["clutch_windup_rms_rad"])
    win_values = (ctypes.c_double * 3)()
    steps_ref = (ctypes.c_uint * 1)(vr["internal_steps"])
    steps_value = (ctypes.c_int * 1)()
    result: dict[str, float] = {}
    clock = {"n": 0}  # communication point n h

    def stepper(h: float):
        def step() -> None:
            s.fmi2DoStep(c, clock["n"] * h, h, 1)
            clock["n"] += 1
        return step

    state = s.getFMUstate()
    for label, h in (("period", period), ("1ms", 1e-3)):
        s.setFMUstate(state)
        clock["n"] = 0
        result[f"doStep_{label}_us"] = _best_us(stepper(h), 50)
        s.fmi2GetInteger(c, steps_ref, 1, steps_value)
        result[f"internal_steps_{label}"] = float(steps_value[0])
    result["getReal_all_us"] = _best_us(lambda: s.fmi2GetReal(c, all_refs, len(reals), all_values), 500)
    result["getReal_one_us"] = _best_us(lambda: s.fmi2GetReal(c, one_ref, 1, one_value), 500)
    result["setReal_inputs_us"] = _best_us(lambda: s.fmi2SetReal(c, in_refs, 2, in_values), 500)
    result["n_real_outputs"] = float(len(reals))
    # one sweep point as a master runs it: one doStep and one getReal of the window statistics per period
    best = math.inf
    for _ in range(3):
        s.setFMUstate(state)
        t0 = time.perf_counter()
        for i in range(SWEEP_POINT_PERIODS):
            s.fmi2DoStep(c, i * period, period, 1)
            s.fmi2GetReal(c, win_refs, 3, win_values)
        best = min(best, time.perf_counter() - t0)
    result["sweep_point_s"] = best
    s.freeFMUstate(state)
    s.terminate()
    s.freeInstance()
    assert all(math.isfinite(x) for x in all_values)
    return result


def md_start(md, name: str) -> float:
    """The start value of a variable of the model description."""
    return float(next(v.start for v in md.modelVariables if v.name == name))


def _kernel_step_ns(package: str, n_periods: int = 100) -> tuple[float, int]:
    """The FMU's kernel alone, one call per mesh period at OMEGA_H: (best ns per RK4 step, RK4 steps per period).

    Times the package of that name: run with an FMU's resources/ first on sys.path (``--kernel``), it times that
    FMU's own copy (``twospeed_<digest>``, or ``twospeed`` in FMUs built before), whichever version of the
    kernel's call it has.
    """
    import importlib

    import numpy as np

    Parameters = importlib.import_module(package).Parameters
    D = importlib.import_module(f"{package}.core.drive")
    step_size_s = importlib.import_module(f"{package}.core.step_rule").step_size_s
    highest_frequency_rad_s = importlib.import_module(f"{package}.model.eigen").highest_frequency_rad_s
    equations = importlib.import_module(f"{package}.model.equations")
    pack, static_state = equations.pack, equations.static_state

    p = Parameters()
    v0 = pack(p)
    omega_1 = OMEGA_H * p.derived.omega_n_rad_s / p.teeth_1
    period = 2.0 * math.pi / (p.teeth_1 * omega_1)
    n = math.ceil(period / step_size_s(p.teeth_1 * omega_1, highest_frequency_rad_s(p)) * (1.0 - 1e-12))
    x0 = static_state(p)
    x0[6:] = D.rigid_speeds(v0, omega_1)
    window = np.zeros(D.C_SIZE)
    torques = (p.torque_drive_Nm, p.derived.torque_load_Nm)
    if hasattr(D, "drive_model"):  # the FMU's call: its parameters and buffers kept, as grouped arguments
        buffers, inputs = D.drive_buffers(), np.array(torques)

        def calls(v):
            model = D.drive_model(v)
            return lambda x: D.communication_step(x, inputs, window, model, buffers, period / n, n)
        return _best_per_step(calls, x0, v0, n_periods, n)
    weights = D.mean_speed_weights(v0)
    acc, out = np.zeros(D.S_SIZE), np.zeros(D.O_SIZE)
    general = D.clutch_specialization(v0)
    if hasattr(D, "BACKUP_SIZE"):  # the FMU's call: mesh constants kept, the state backed up by the kernel
        backup, mesh = np.zeros(D.BACKUP_SIZE), D.mesh_array(v0)

        def calls(v):
            return lambda x: D.communication_step(x, backup, period / n, n, np.array(torques), v, mesh, acc, out,
                                                  weights, window, general)
    else:  # an FMU built before that
        def calls(v):
            return lambda x: D.communication_step(x, period / n, n, *torques, v, acc, out, weights, window, general)
    return _best_per_step(calls, x0, v0, n_periods, n)


def _best_per_step(calls, x0, v0, n_periods: int, n: int) -> tuple[float, int]:
    """(best ns per RK4 step of n_periods calls of n steps each, n); calls(v) gives the call for a parameter copy."""
    best = math.inf
    for _ in range(ROUNDS):  # the first round loads or compiles
        x, call = x0.copy(), calls(v0.copy())
        t0 = time.perf_counter()
        for _ in range(n_periods):
            call(x)
        best = min(best, time.perf_counter() - t0)
    return best / (n_periods * n) * 1e9, n


def _library_point(steps_per_period: int) -> tuple[float, float]:
    """(best seconds of one library sweep point at OMEGA_H, ns per RK4 step of it)."""
    from twospeed import Parameters, SweepSettings, sweep

    settings = SweepSettings(omega_h_start=OMEGA_H, omega_h_stop=OMEGA_H)
    sweep(Parameters(), "up", settings=settings)  # JIT / cache load
    best = math.inf
    for _ in range(ROUNDS):
        t0 = time.perf_counter()
        sweep(Parameters(), "up", settings=settings)
        best = min(best, time.perf_counter() - t0)
    steps = (settings.first_transient_periods + settings.record_periods) * steps_per_period
    return best, best / steps * 1e9


def measure(fmu: Path, tmp: Path) -> dict[str, float]:
    from twospeed import Parameters

    p = Parameters()
    omega_1 = OMEGA_H * p.derived.omega_n_rad_s / p.teeth_1
    figures = _start_up(fmu, tmp)
    unzip = _extract(fmu, tmp / "stable")
    figures.update(_subprocess_json([__file__, "--per-call", str(fmu), str(unzip), repr(omega_1)]))
    figures.update(_subprocess_json([__file__, "--kernel", str(unzip)]))
    return figures


def main(argv: list[str]) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("fmu", nargs="?", type=Path, default=DEFAULT_FMU)
    parser.add_argument("--before", type=Path, default=None, help="an older FMU, measured in the same run")
    parser.add_argument("--per-call", nargs=3, metavar=("FMU", "UNZIP", "OMEGA_1"), help=argparse.SUPPRESS)
    parser.add_argument("--kernel", metavar="UNZIP", help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.kernel:
        resources = Path(args.kernel) / "resources"
        sys.path.insert(0, str(resources))
        package = min(p.parent.name for p in resources.glob("twospeed*/__init__.py"))
        kernel_ns, n_period = _kernel_step_ns(package)
        print(json.dumps({"kernel_ns": kernel_ns, "kernel_steps_per_period": float(n_period)}))
        return 0
    if args.per_call:
        fmu, unzip, omega_1 = args.per_call
        print(json.dumps(per_call(fmu, unzip, float(omega_1))))
        return 0
    fmus = {"after": args.fmu} if args.before is None else {"before": args.before, "after": args.fmu}
    for path in fmus.values():
        if not path.is_file():
            print(f"{path} not found: run `python build_fmu.py` first", file=sys.stderr)
            return 1
    print(f"load average at start: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores")
    results = {}
    for label, path in fmus.items():
        with tempfile.TemporaryDirectory(prefix=f"bench_fmu_{label}_") as tmp:
            results[label] = measure(path, Path(tmp))
    lib_point_s, lib_ns = _library_point(int(results["after"]["kernel_steps_per_period"]))
    for r in results.values():
        r["doStep_overhead_us"] = r["doStep_period_us"] - r["kernel_ns"] * r["kernel_steps_per_period"] * 1e-3
        r["sweep_point_ratio"] = r["sweep_point_s"] / lib_point_s
        r["kernel_ratio"] = r["kernel_ns"] / lib_ns
    rows = [
        ("fresh folder to first doStep, new machine", "fresh_new_machine_s", "s", "<= 1.5 s"),
        ("  of which initialize", "initialize_new_machine_s", "s", ""),
        ("fresh folder to first doStep, used machine", "fresh_used_machine_s", "s", ""),
        ("fmpy.simulate_fmu of 0.1 s", "simulate_fmu_s", "s", "<= 2 s"),
        ("doStep, one mesh period (64 RK4 steps)", "doStep_period_us", "us", ""),
        ("doStep, 1 ms", "doStep_1ms_us", "us", ""),
        ("FMU kernel alone, per RK4 step (one call per period)", "kernel_ns", "ns", ""),
        ("  ratio to the library's sweep step", "kernel_ratio", "x", "<= 1.3x"),
        ("doStep overhead beyond the kernel", "doStep_overhead_us", "us", "<= 5 us"),
        ("getReal of every Real output", "getReal_all_us", "us", "<= 5 us"),
        ("getReal of one output", "getReal_one_us", "us", ""),
        ("setReal of the two inputs", "setReal_inputs_us", "us", ""),
        ("sweep point through the FMU", "sweep_point_s", "s", ""),
        ("  ratio to the library's sweep point", "sweep_point_ratio", "x", ""),
    ]
    labels = list(results)
    print(f"TwoSpeedTransmission FMU (fmpy, omega_h = {OMEGA_H}, standard parameters); "
          f"{int(results['after']['n_real_outputs'])} Real outputs")
    print(f"  {'figure':46s}" + "".join(f"{lab:>12s}" for lab in labels) + "   target")
    for text, key, unit, target in rows:
        scale = 1e3 if key == "sweep_point_s" else 1.0
        shown_unit = "ms" if key == "sweep_point_s" else unit
        values = "".join(f"{results[lab][key] * scale:10.2f} {shown_unit:<1s}" for lab in labels)
        print(f"  {text:46s}{values}   {target}")
    if "before" in results:
        for key in ("fresh_new_machine_s", "simulate_fmu_s", "doStep_period_us", "kernel_ns", "doStep_overhead_us",
                    "getReal_all_us", "sweep_point_s"):
            print(f"  before / after, {key}: {results['before'][key] / results['after'][key]:.1f}x")
    print(f"  library sweep point: {lib_point_s * 1e3:.2f} ms ({lib_ns:.0f} ns per RK4 step)")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
