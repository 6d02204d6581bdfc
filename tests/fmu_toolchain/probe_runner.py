"""Run one scenario against the probe FMU with the real fmpy, in its own process.

usage: python probe_runner.py FMU SCENARIO [--numba] [--log]

scenarios:
  simulate   fmpy.simulate_fmu for 1 s (use_numba=1 with --numba: a numba kernel runs in do_step)
  exit_init  the slave raises in exit_initialization_mode
  do_step    the slave raises in do_step at t = 0.05
  setter     a variable setter raises (setReal u = -1)
  discard    do_step returns False
For the error scenarios the process then calls fmi2Reset, runs 10 good steps,
fmi2Terminate and fmi2FreeInstance. --log instantiates with loggingOn=True
(default False: error messages must reach the logger anyway).

Prints a JSON line after the failing call and a final one at the end, then
exits normally (no os._exit): the exit code shows whether process exit is safe.
"""

import json
import shutil
import sys
from pathlib import Path

import fmpy
from fmpy import extract

from twospeed.cosim.fmu import FmuInstance, fmi_status

STEP_S = 0.01
STEPS = 100  # 1 s


def _run_ok(fmu: FmuInstance, steps: int = 10) -> float:
    fmu.set({"mode": 0})
    fmu.initialize()
    for _ in range(steps):
        fmu.step(STEP_S)
    return fmu.get(["x"])["x"]


def main():
    fmu_path, scenario = sys.argv[1], sys.argv[2]
    numba = "--numba" in sys.argv
    logging_on = "--log" in sys.argv
    out = {"scenario": scenario}
    if scenario == "simulate":
        res = fmpy.simulate_fmu(fmu_path, stop_time=1.0, output_interval=0.01, start_values={"use_numba": int(numba)})
        out["x_end"] = float(res["x"][-1])
        print(json.dumps(out), flush=True)
        return

    unzipdir = extract(fmu_path)
    fmu = FmuInstance(fmu_path, "probe", unzip_dir=Path(unzipdir), logging_on=logging_on)
    fmu.set({"use_numba": int(numba)})
    if scenario == "exit_init":
        fmu.set({"mode": 1})
        fmu.slave.setupExperiment(startTime=0.0, stopTime=1.0)
        fmu.slave.enterInitializationMode()
        out["status"] = fmi_status(fmu.slave.exitInitializationMode)
    elif scenario in ("do_step", "discard"):
        fmu.set({"mode": 2 if scenario == "do_step" else 3})
        fmu.initialize()
        out["status"], out["t_fail"] = 0, None
        for k in range(STEPS):
            out["status"] = fmi_status(fmu.slave.doStep, k * STEP_S, STEP_S)
            if out["status"] != 0:
                out["t_fail"] = round(k * STEP_S, 6)
                break
    elif scenario == "setter":
        out["status"] = fmi_status(fmu.slave.setReal, fmu.value_references(["u"]), [-1.0])
    else:
        raise SystemExit(f"unknown scenario {scenario}")
    out["messages_after_error"] = [list(m) for m in fmu.log]
    print(json.dumps(out), flush=True)  # printed before the risky calls, for diagnosis
    out["reset_status"] = fmi_status(fmu.slave.reset)
    out["x_after_reset"] = _run_ok(fmu)
    out["terminate_status"] = fmi_status(fmu.slave.terminate)
    fmu.slave.freeInstance()
    shutil.rmtree(unzipdir, ignore_errors=True)
    out["messages"] = [list(m) for m in fmu.log]
    print(json.dumps(out), flush=True)


if __name__ == "__main__":
    main()
