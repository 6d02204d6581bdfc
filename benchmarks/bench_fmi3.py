"""The FMI 3.0 transmission FMU against the FMI 2.0 one under fmpy: per-call times, printed, nothing asserted.

    python benchmarks/bench_fmi3.py DIST [--before OLD_DIST]  # each holds TwoSpeedTransmission(3).fmu

Each FMU is measured in a process of its own, through twospeed.cosim.fmu's preallocated ctypes
readers and writers (as a C host calls them; best of several rounds): a get
of every Real (Float64) scalar output and of one, a set of the two inputs,
a doStep of 1 ms, and fmpy.simulate_fmu of the default 0.1 s experiment
(fmpy extracts the FMU to a new folder). The last column is FMI 3.0 / FMI 2.0;
with ``--before``, a second table gives each call's time over the older build's, measured in the same run.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

FMUS = {"FMI 2.0": "TwoSpeedTransmission.fmu", "FMI 3.0": "TwoSpeedTransmission3.fmu"}
ROUNDS = 5
STEP_S = 1e-3


def _best_us(call: Callable[[], object], repeat: int) -> float:
    """Best over ROUNDS of the mean time of `repeat` calls, in microseconds."""
    best = float("inf")
    for _ in range(ROUNDS):
        start = time.perf_counter()
        for _ in range(repeat):
            call()
        best = min(best, (time.perf_counter() - start) / repeat)
    return best * 1e6


def measure(fmu: str) -> dict[str, float]:
    """Per-call times (us) of one FMU, in this process."""
    from fmpy import simulate_fmu

    from twospeed.cosim.fmu import FmuInstance, RealReader, RealWriter

    f = FmuInstance(fmu, "bench")
    f.initialize({"torque_drive_Nm": 1000.0})
    reals = [n for n, v in f.variables.items() if v.causality == "output" and v.type in ("Real", "Float64")
             and not getattr(v, "dimensions", None)]
    every, one, inputs = RealReader(f, reals), RealReader(f, reals[:1]), RealWriter(f, ["torque_drive_Nm",
                                                                                           "torque_load_Nm"])
    torques = f.get(["torque_drive_Nm", "torque_load_Nm"])
    f.step(STEP_S)  # the first doStep loads the kernels
    result = {"get every Real output": _best_us(every, 500), "get one Real output": _best_us(one, 500),
              "set the two inputs": _best_us(lambda: inputs(*torques.values()), 500),
              "doStep of 1 ms": _best_us(lambda: f.step(STEP_S), 50)}
    f.close()
    start = time.perf_counter()
    simulate_fmu(fmu)
    result["simulate_fmu, 0.1 s"] = (time.perf_counter() - start) * 1e6
    return result


def _measured(fmu: Path, dist: Path) -> dict[str, float]:
    """measure(fmu) in a process of its own."""
    proc = subprocess.run([sys.executable, __file__, str(dist), "--one", str(fmu)], capture_output=True, text=True,
                          check=True)
    return json.loads(proc.stdout.strip().splitlines()[-1])


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("dist", type=Path, help="folder with both FMUs (twospeed fmu build --fmi both)")
    parser.add_argument("--before", type=Path, default=None,
                        help="a folder with older builds of both FMUs, measured in the same run (after / before)")
    parser.add_argument("--one", help=argparse.SUPPRESS)  # internal: measure this FMU and print JSON
    args = parser.parse_args(argv)
    if args.one:
        print(json.dumps(measure(args.one)))
        return 0
    results, before = {}, {}
    for label, name in FMUS.items():  # old and new alternate, so a change of load hits both
        if args.before is not None:
            before[label] = _measured(args.before / name, args.before)
        results[label] = _measured(args.dist / name, args.dist)
    print(f"{'call':<24}{'FMI 2.0 (us)':>14}{'FMI 3.0 (us)':>14}{'3.0 / 2.0':>11}")
    for key, fmi2 in results["FMI 2.0"].items():
        fmi3 = results["FMI 3.0"][key]
        print(f"{key:<24}{fmi2:>14.1f}{fmi3:>14.1f}{fmi3 / fmi2:>11.2f}")
    if before:
        print(f"\n{'after / before':<24}{'FMI 2.0':>14}{'FMI 3.0':>14}")
        for key in results["FMI 2.0"]:
            ratios = [results[label][key] / before[label][key] for label in FMUS]
            print(f"{key:<24}{ratios[0]:>14.2f}{ratios[1]:>14.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
