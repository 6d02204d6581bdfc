"""Scenarios of the FMI 3.0 transmission FMU (and, for comparison, the FMI 2.0 one), one per process.

Run as ``python fmi3_runner.py <scenario> <json-args>``; the last stdout line
is the JSON result. As in fmu_runner.py, a fresh process per scenario keeps
the FMUs' slave modules apart (both FMUs carry the module
``TwoSpeedTransmission``) and its exit code shows whether unloading was clean.
"""

from __future__ import annotations

import json
import math
import shutil
import sys
from pathlib import Path
from typing import Any

#: A folder name no URI-naive export library survives: space, '#', '%' (with hex digits after it) and a
#: non-ASCII letter.
ODD_FOLDER = "odd folder #1 %20 Zürich"


def _open(a: dict, name: str = "instance", *, unzip: str | None = None) -> Any:
    """An FmuInstance (imported here: missing_package runs without numba, which twospeed needs)."""
    from twospeed.cosim.fmu import FmuInstance

    return FmuInstance(a["fmu"], name, unzip_dir=Path(unzip or a["unzip"]), logging_on=True)


def trajectory(a: dict) -> dict:
    """Every output after every step, the driving torque changed before each step (inputs set every step)."""
    f = _open(a)
    f.initialize({"torque_drive_Nm": a["torque_drive"], "clutch_law": a.get("clutch_law", "sprag")})
    rows = [f.outputs()]
    for k in range(a["steps"]):
        f.set({"torque_drive_Nm": a["torque_drive"] * (1.0 + 0.05 * math.sin(k))})
        f.step(a["step"])
        rows.append(f.outputs())
    f.close()
    return {"fmi_version": f.fmi_version, "rows": rows}


def bad_input(a: dict) -> dict:
    """Bad values in one instance that must survive them all: status and log lines of each."""
    from twospeed.cosim.fmu import fmi_status

    f = _open(a)
    torque_vr, omega_vr, module_vr, time_vr = f.value_references(["torque_drive_Nm", "omega_1_rad_s", "module_m",
                                                                  "time"])
    result: dict[str, Any] = {}

    def attempt(key: str, call, *args) -> None:
        mark = len(f.log)
        result[key] = {"status": fmi_status(call, *args), "log": [msg for _, msg in f.log[mark:]]}

    f.initialize({"torque_drive_Nm": 1000.0})
    f.step(1e-4)
    attempt("nan_torque", f.slave.setFloat64, [torque_vr], [math.nan])
    attempt("huge_torque", f.slave.setFloat64, [torque_vr], [1e300])
    attempt("set_output", f.slave.setFloat64, [omega_vr], [1.0])
    attempt("fixed_after_init", f.slave.setFloat64, [module_vr], [0.004])
    attempt("set_time", f.slave.setFloat64, [time_vr], [1.0])
    result["torque_kept"] = f.get(["torque_drive_Nm"])["torque_drive_Nm"]
    f.step(1e-4)  # still usable
    saved = f.get_state()
    attempt("wrong_point", f.slave.doStep, f.time + 1e-3, 1e-4)
    f.set_state(saved)
    f.free_state(saved)
    f.step(1e-4)
    result["after_errors"] = f.get(["omega_1_rad_s", "time"])
    f.close()
    return result


def bounded(a: dict) -> dict:
    """In initialization mode, NaN and 1e300 (beyond any max here) into every bounded Float64: status, log, value."""
    from twospeed.cosim.fmu import fmi_status

    f = _open(a)
    f.slave.enterInitializationMode(startTime=0.0)
    result = {}
    for name, variable in f.variables.items():
        if variable.type != "Float64" or variable.max is None:
            continue
        before = f.get([name])[name]
        statuses = [fmi_status(f.slave.setFloat64, [variable.valueReference], [bad]) for bad in (math.nan, 1e300)]
        result[name] = {"statuses": statuses, "log": [msg for _, msg in f.log[-2:]],
                        "unchanged": f.get([name])[name] == before}
    f.slave.exitInitializationMode()
    f.slave.terminate()
    f.slave.freeInstance()
    return result


def odd_path(a: dict) -> dict:
    """Instantiate from a copy of the extracted FMU under ODD_FOLDER and run a few steps."""
    folder = Path(a["tmp"]) / ODD_FOLDER / "fmu"
    shutil.copytree(a["unzip"], folder)
    f = _open(a, unzip=str(folder))
    f.initialize()
    for _ in range(3):
        f.step(1e-3)
    out = f.get(["omega_1_rad_s", "time"])
    resources = json.loads(json.dumps(str(folder / "resources")))
    f.close()
    return {"outputs": out, "resources": resources}


def missing_package(a: dict) -> dict:
    """Instantiate through fmpy alone (no twospeed import: the test hides numba with a failing module)."""
    from fmpy import read_model_description
    from fmpy.fmi3 import FMU3Slave, fmi3LogMessageCallback

    messages: list[tuple[int, str]] = []
    md = read_model_description(a["fmu"])
    slave = FMU3Slave(guid=md.guid, unzipDirectory=a["unzip"], modelIdentifier=md.coSimulation.modelIdentifier)
    callback = fmi3LogMessageCallback(lambda env, status, category, message: messages.append(
        (int(status), message.decode("utf-8", "replace"))))
    try:
        slave.instantiate(logMessage=callback)
    except Exception:  # fmpy raises a plain Exception when fmi3InstantiateCoSimulation returns NULL
        return {"instantiated": False, "messages": messages}
    slave.freeInstance()
    return {"instantiated": True, "messages": messages}


def simulate(a: dict) -> dict:
    """fmpy.simulate_fmu on the FMU file (fmpy extracts it): the result's columns and last row."""
    from fmpy import simulate_fmu

    result = simulate_fmu(a["fmu"], stop_time=a["stop_time"], output_interval=a["step"],
                          output=["omega_1_rad_s", "mesh_force_12_max_N", "mesh_force_34_max_N", "mesh_force_max_N"])
    last = result[-1]
    return {"names": list(result.dtype.names), "rows": len(result),
            "last": {name: last[name].tolist() for name in result.dtype.names}}


SCENARIOS = {fn.__name__: fn for fn in (trajectory, bad_input, bounded, odd_path, missing_package, simulate)}


def main() -> int:
    result = SCENARIOS[sys.argv[1]](json.loads(sys.argv[2]))
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
