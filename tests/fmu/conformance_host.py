"""Drive one FMU through a list of FMI 2.0 calls with the real fmpy; one JSON line per call.

    python conformance_host.py UNZIPPED_FMU_DIR CALLS_JSON

and, for the tests, ``run_calls(unzip, calls)`` runs that in a fresh process.

CALLS_JSON is a list of calls, each ``[function, *arguments]`` (see ``CALLS``);
variables are named, value references are looked up in the model description.
Every call prints ``{"call", "status", "value", "log"}`` at once
(flushed), so a crash or hang shows where it happened: status is the fmi2Status
(0 OK ... 4 Fatal), or -1 when fmi2Instantiate returned NULL; log holds the
(status, category, message) triples the FMU logged during the call. The
process frees the instance and exits normally (exit code 0 = clean unload).
Used by test_conformance.py and test_conformance_properties.py; each run is
its own process so that a crash or a slave-module cache never leaks into the
next run.
"""

from __future__ import annotations

import ctypes
import json
import math
import pathlib
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path
from typing import Any

from fmpy import read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Slave,
    defaultCallbacks,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2CoSimulation,
    fmi2LastSuccessfulTime,
    fmi2Terminated,
)

#: fmi2Status values and the pseudo status of a NULL instance.
OK, DISCARD, ERROR, NULL = 0, 2, 3, -1
#: Not called: the call names an FMU state that was never saved (random call sequences).
SKIPPED = "skipped"
INT_MAX = 2**31 - 1
FMUS = ("TwoSpeedTransmission", "TurboshaftEngine", "MainRotor")
CATEGORY_OF_STATUS = {1: "logStatusWarning", 2: "logStatusDiscard", 3: "logStatusError", 4: "logStatusFatal"}
HOST = Path(__file__).resolve()


class Host:
    """One FMU, one instance at a time, the log of the current call, the saved FMU states."""

    def __init__(self, unzipdir: str) -> None:
        self.unzipdir = unzipdir
        self.md = read_model_description(unzipdir)
        self.vars = {v.name: v for v in self.md.modelVariables}
        self.log: list[tuple[int, str, str]] = []
        self.states: list[Any] = []
        self.blobs: list[bytes] = []
        self.time = 0.0  # the next communication point, as the calls so far have set it (for doStepNext)
        self.state_times: list[float] = []
        self.blob_times: list[float] = []
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(self._logger)
        self.callbacks.allocateMemory = defaultCallbacks.allocateMemory
        self.callbacks.freeMemory = defaultCallbacks.freeMemory
        self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=unzipdir,
                             modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName="conformance")
        self.fmu.component = None

    def _logger(self, env: Any, name: bytes, status: int, category: bytes | None, message: bytes) -> None:
        text = message.decode("utf-8", "replace").replace("%%", "%")
        self.log.append((int(status), (category or b"").decode("utf-8", "replace"), text))

    # ---- calls ----

    def instantiate(self, uri: str | None = None, guid: str | None = None, kind: int = fmi2CoSimulation,
                    logging: bool = False) -> None:
        if self.fmu.component is not None:
            self.fmu.fmi2FreeInstance(self.fmu.component)
        location = pathlib.Path(self.unzipdir, "resources").as_uri() if uri is None else uri
        self.fmu.component = self.fmu.fmi2Instantiate(b"conformance", kind, (guid or self.md.guid).encode(),
                                                      location.encode(), ctypes.byref(self.callbacks), 0,
                                                      1 if logging else 0)
        if self.fmu.component is None:
            raise _Null()

    def vr(self, name: str) -> int:
        return self.vars[name].valueReference if isinstance(name, str) else int(name)

    def set(self, kind: str, name: str, value: Any) -> None:
        getattr(self.fmu, f"set{kind}")([self.vr(name)], [value])

    def get(self, kind: str, name: str) -> Any:
        return getattr(self.fmu, f"get{kind}")([self.vr(name)])[0]

    def outputs(self) -> dict[str, Any]:
        values = {}
        for kind in ("Real", "Integer", "Boolean"):
            names = [v.name for v in self.md.modelVariables if v.causality == "output" and v.type == kind]
            if names:
                got = getattr(self.fmu, f"get{kind}")([self.vars[n].valueReference for n in names])
                values.update(zip(names, got))
        return values

    def setup(self, start: float, stop: float | None) -> None:
        self.fmu.setupExperiment(startTime=start, stopTime=stop)
        self.time = start

    def step(self, t: float, dt: float) -> None:
        self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=dt)
        self.time = t + dt

    def reset(self) -> None:
        self.fmu.reset()
        self.time = 0.0

    def get_state(self) -> int:
        self.states.append(self.fmu.getFMUstate())
        self.state_times.append(self.time)
        return len(self.states) - 1

    def set_state(self, k: int) -> None:
        self.fmu.setFMUstate(self.states[k])
        self.time = self.state_times[k]

    def serialize(self, k: int) -> int:
        self.blobs.append(bytes(self.fmu.serializeFMUstate(self.states[k])))
        self.blob_times.append(self.state_times[k])
        return len(self.blobs) - 1

    def deserialize(self, k: int) -> int:
        self.states.append(self.fmu.deSerializeFMUstate(self.blobs[k]))
        self.state_times.append(self.blob_times[k])
        return len(self.states) - 1

    def deserialize_bytes(self, hexdata: str) -> int:
        self.states.append(self.fmu.deSerializeFMUstate(bytes.fromhex(hexdata)))
        self.state_times.append(0.0)
        return len(self.states) - 1

    def free_state(self, k: int) -> None:
        self.fmu.freeFMUstate(self.states[k])
        self.states[k] = None


class _Null(Exception):
    """fmi2Instantiate returned NULL."""


CALLS = {
    "instantiate": lambda h, **kw: h.instantiate(**kw),
    "setupExperiment": lambda h, start=0.0, stop=None: h.setup(start, stop),
    "enterInitializationMode": lambda h: h.fmu.enterInitializationMode(),
    "exitInitializationMode": lambda h: h.fmu.exitInitializationMode(),
    "doStep": lambda h, t, dt: h.step(t, dt),
    "doStepNext": lambda h, dt: h.step(h.time, dt),
    "terminate": lambda h: h.fmu.terminate(),
    "reset": lambda h: h.reset(),
    "setReal": lambda h, name, value: h.set("Real", name, value),
    "setInteger": lambda h, name, value: h.set("Integer", name, value),
    "setBoolean": lambda h, name, value: h.set("Boolean", name, value),
    "setString": lambda h, name, value: h.set("String", name, value),
    "getReal": lambda h, name: h.get("Real", name),
    "getInteger": lambda h, name: h.get("Integer", name),
    "getBoolean": lambda h, name: h.get("Boolean", name),
    "outputs": lambda h: h.outputs(),
    "getFMUstate": lambda h: h.get_state(),
    "setFMUstate": lambda h, k: h.set_state(k),
    "freeFMUstate": lambda h, k: h.free_state(k),
    "serializeFMUstate": lambda h, k: h.serialize(k),
    "deSerializeFMUstate": lambda h, k: h.deserialize(k),
    "deSerializeBytes": lambda h, hexdata: h.deserialize_bytes(hexdata),
    "lastSuccessfulTime": lambda h: h.fmu.getRealStatus(fmi2LastSuccessfulTime),
    "terminated": lambda h: bool(h.fmu.getBooleanStatus(fmi2Terminated)),
    "cancelStep": lambda h: h.fmu.fmi2CancelStep(h.fmu.component),
}


def _jsonable(value: Any) -> Any:
    if isinstance(value, float) and not math.isfinite(value):
        return repr(value)
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    return value


def run(unzipdir: str, calls: list[list[Any]]) -> None:
    host = Host(unzipdir)
    for call in calls:
        name, args = call[0], call[1:]
        kwargs = args.pop() if args and isinstance(args[-1], dict) else {}
        host.log = []
        status, value = OK, None
        try:
            value = CALLS[name](host, *args, **kwargs)
        except FMICallException as exc:
            status = int(exc.status)
        except _Null:
            status = NULL
        except LookupError:
            status = SKIPPED
        record = {"call": call, "status": status, "value": _jsonable(value), "log": host.log}
        print(json.dumps(record), flush=True)
    if host.fmu.component is not None:
        host.fmu.fmi2FreeInstance(host.fmu.component)
    host.fmu.freeLibrary()


# ---- the test side ----

def model_description(fmu: Path) -> ET.Element:
    with zipfile.ZipFile(fmu) as zf:
        return ET.fromstring(zf.read("modelDescription.xml"))


def run_calls(unzip: Path | str, calls: list[list[Any]], *, timeout: float = 120) -> list[dict[str, Any]]:
    """Run calls in a fresh host process; check exit code 0 and the logging invariants; return the records."""
    proc = subprocess.run([sys.executable, str(HOST), str(unzip), json.dumps(calls)], capture_output=True, text=True,
                          timeout=timeout)
    assert proc.returncode == 0, f"host exited with {proc.returncode}\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    records = [json.loads(line) for line in proc.stdout.splitlines() if line.startswith("{")]
    assert len(records) == len(calls), proc.stdout[-3000:]
    declared = {c.get("name") for c in model_description_of_unzip(unzip).iter("Category")}
    for r in records:
        for status, category, message in r["log"]:
            assert category in declared, r
            if status in CATEGORY_OF_STATUS:
                assert category == CATEGORY_OF_STATUS[status], r
            assert message.strip() and "(" != message[0], r  # readable text, not a bare tuple like (1066,)
        if r["status"] not in (OK, SKIPPED):
            assert r["log"], f"refused without a message: {r}"
    return records


def model_description_of_unzip(unzip: Path | str) -> ET.Element:
    return ET.parse(Path(unzip) / "modelDescription.xml").getroot()


def messages(record: dict[str, Any]) -> str:
    return " | ".join(m for _, _, m in record["log"])


if __name__ == "__main__":
    run(sys.argv[1], json.loads(sys.argv[2]))
