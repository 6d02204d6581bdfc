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


#: Communication step (s) of the call-state scenarios.
STATE_STEP_S = 1e-4
#: The FMI 3.0 states of the export library, and the calls of the random sequences with the states each is
#: allowed in (fmu_src/README.md, the FMI 3.0 call x state table).
GET_STATES = {"InitializationMode", "StepMode", "Terminated", "Error"}
SET_STATES = {"Instantiated", "InitializationMode", "StepMode"}
ANY_STATE = {"Instantiated", "InitializationMode", "StepMode", "Terminated", "Error"}
CALLS = {"enter_init": {"Instantiated"}, "exit_init": {"InitializationMode"}, "step": {"StepMode"},
         "step_wrong_point": set(), "terminate": {"StepMode"}, "reset": ANY_STATE, "get": GET_STATES,
         "set_input": SET_STATES, "get_state": ANY_STATE, "set_state": ANY_STATE, "enter_step_mode": set(),
         "enter_event_mode": set(), "enter_configuration_mode": set()}


class _CallStateDriver:
    """Makes each call of CALLS on a raw fmpy FMU3Slave: status, new log lines, the expected communication point."""

    def __init__(self, f: Any) -> None:
        self.f = f
        self.torque_vr, self.time_vr = f.value_references(["torque_drive_Nm", "time"])
        self.time_s = 0.0
        self.saved: Any = None  # (fmpy state, time) of the last get_state

    def call(self, name: str) -> tuple[int, list[str]]:
        from twospeed.cosim.fmu import fmi_status

        slave = self.f.slave
        mark = len(self.f.log)
        if name == "enter_init":
            status = fmi_status(slave.enterInitializationMode, None, 0.0)
        elif name == "exit_init":
            status = fmi_status(slave.exitInitializationMode)
        elif name in ("step", "step_wrong_point"):
            point = self.time_s + (0.0 if name == "step" else 1e-3)
            status = fmi_status(slave.doStep, point, STATE_STEP_S)
            if status == 0:
                self.time_s += STATE_STEP_S
        elif name == "terminate":
            status = fmi_status(slave.terminate)
        elif name == "reset":
            status = fmi_status(slave.reset)
            if status == 0:
                self.time_s = 0.0
        elif name == "get":
            status = fmi_status(slave.getFloat64, [self.time_vr])
        elif name == "set_input":
            status = fmi_status(slave.setFloat64, [self.torque_vr], [1000.0])
        elif name == "get_state":
            holder: list[Any] = []
            status = fmi_status(lambda: holder.append(slave.getFMUState()))
            if status == 0:
                if self.saved is not None:
                    slave.freeFMUState(self.saved[0])
                self.saved = (holder[0], self.time_s)
        elif name == "set_state":
            status = fmi_status(slave.setFMUState, self.saved[0])
            if status == 0:
                self.time_s = self.saved[1]
        else:
            method = {"enter_step_mode": slave.enterStepMode, "enter_event_mode": slave.enterEventMode,
                      "enter_configuration_mode": slave.enterConfigurationMode}[name]
            status = fmi_status(method)
        return status, [msg for _, msg in self.f.log[mark:]]

    def fmu_time(self) -> float:
        return self.f.slave.getFloat64([self.time_vr])[0]

    def close(self) -> None:
        if self.saved is not None:
            self.f.slave.freeFMUState(self.saved[0])
        self.f.slave.freeInstance()


def wrong_states(a: dict) -> dict:
    """A fixed walk through the states with the calls each state refuses: (state, call, status, log) per call,
    and the outputs of a run after it all (the instance must survive)."""
    d = _CallStateDriver(_open(a))
    calls = []

    def attempt(state: str, name: str) -> None:
        status, log = d.call(name)
        calls.append({"state": state, "call": name, "status": status, "log": log})

    for name in ("step", "get", "exit_init", "terminate", "enter_step_mode", "enter_event_mode",
                 "enter_configuration_mode"):
        attempt("Instantiated", name)
    attempt("Instantiated", "enter_init")
    for name in ("enter_init", "step", "terminate"):
        attempt("InitializationMode", name)
    attempt("InitializationMode", "exit_init")
    for name in ("enter_init", "exit_init", "enter_step_mode"):
        attempt("StepMode", name)
    attempt("StepMode", "step")
    attempt("StepMode", "get_state")
    attempt("StepMode", "step_wrong_point")  # the slave refuses the point: Error
    for name in ("step", "terminate", "set_input", "exit_init"):
        attempt("Error", name)
    attempt("Error", "get")
    attempt("Error", "set_state")  # back to Step Mode, at the saved point
    attempt("StepMode", "step")
    attempt("StepMode", "terminate")
    for name in ("step", "set_input", "terminate", "enter_init"):
        attempt("Terminated", name)
    attempt("Terminated", "get")
    attempt("Terminated", "reset")
    for name in ("enter_init", "set_input", "exit_init", "step", "step"):
        attempt("run", name)
    result = {"calls": calls, "time": d.fmu_time(), "expected_time": d.time_s,
              "omega_1_rad_s": d.f.get(["omega_1_rad_s"])["omega_1_rad_s"]}
    d.close()
    return result


def random_sequences(a: dict) -> dict:
    """Hypothesis: random call sequences (each from a reset) against the call x state table; a mismatch
    raises (the process exits non-zero). Returns how many sequences and calls ran, and which states they saw."""
    from hypothesis import given, settings
    from hypothesis import strategies as st

    d = _CallStateDriver(_open(a))
    seen: dict[str, int] = {}
    counts = {"sequences": 0, "calls": 0}
    next_state = {"enter_init": "InitializationMode", "exit_init": "StepMode", "terminate": "Terminated",
                  "reset": "Instantiated", "step_wrong_point": "Error"}

    @settings(max_examples=a["examples"], deadline=None, derandomize=True, database=None)
    # the calls that lead on (to Step Mode and beyond) drawn more often, so that the later states are reached
    @given(st.lists(st.sampled_from(sorted(CALLS) + ["enter_init", "exit_init", "step", "get_state"] * 3),
                    max_size=a["length"]))
    def check(sequence: list[str]) -> None:
        status, _ = d.call("reset")
        assert status == 0, "reset refused"
        state, saved_state = "Instantiated", None
        for name in sequence:
            if name == "set_state" and saved_state is None:
                continue
            status, log = d.call(name)
            expected_ok = state in CALLS[name]
            assert (status == 0) == expected_ok, (sequence, name, state, status, log)
            seen[state] = seen.get(state, 0) + 1
            counts["calls"] += 1
            if not expected_ok:
                if name == "step_wrong_point" and state == "StepMode":  # refused by the slave: a failed step
                    assert any("communication point" in line for line in log), (sequence, log)
                    state = "Error"
                    continue
                assert len(log) == 1, (sequence, name, state, log)  # one message, naming the call and the state
                assert f"not allowed in state {state}" in log[0], (name, state, log)
                continue
            if name == "get_state":
                saved_state = state
            elif name == "set_state":
                state = saved_state
            else:
                state = next_state.get(name, state)
            if state in GET_STATES:
                assert d.fmu_time() == d.time_s, (sequence, name, state)
        counts["sequences"] += 1

    check()
    d.close()
    return {**counts, "states": seen}


def fast_path(a: dict) -> dict:
    """Float64 scalars read and written through the export library's published arrays (FastReals.hpp) against
    the same read through Python (a request with ``time``, which is not published, goes to Python whole)."""
    f = _open(a)
    f.initialize({"torque_drive_Nm": 1100.0})
    for _ in range(5):
        f.step(1e-3)
    scalars = [name for name, v in f.variables.items()
               if v.type == "Float64" and v.causality == "output" and not v.dimensions]
    refs = f.value_references(scalars)
    time_vr, torque_vr = f.value_references(["time", "torque_drive_Nm"])
    fast = list(f.slave.getFloat64(refs))
    through_python = list(f.slave.getFloat64([*refs, time_vr]))[:-1]
    f.slave.setFloat64([torque_vr], [1234.5])  # a published input within its range: written in C++
    torque_read = list(f.slave.getFloat64([torque_vr, time_vr]))[0]  # read back through Python
    f.step(1e-3)  # the slave steps with the value written in C++
    result = {"names": scalars, "fast": fast, "through_python": through_python, "torque_read": torque_read,
              "torque_after_step": f.get(["torque_drive_Nm"])["torque_drive_Nm"]}
    f.close()
    return result


SCENARIOS = {fn.__name__: fn for fn in (trajectory, bad_input, bounded, odd_path, missing_package, simulate,
                                          wrong_states, random_sequences, fast_path)}


def main() -> int:
    result = SCENARIOS[sys.argv[1]](json.loads(sys.argv[2]))
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main())
