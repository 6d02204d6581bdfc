"""One FMI 2.0 co-simulation FMU instance driven through fmpy, addressed by variable name.

The FMU is extracted once to a stable folder (so numba's on-disk cache inside
the FMU's resources hits on later runs) and instantiated once; sweeps reuse
the instance through reset and FMU state instead of re-extracting. Log
messages are collected in :attr:`FmuInstance.log`.
"""

from __future__ import annotations

import hashlib
import shutil
import tempfile
import zipfile
from ctypes import byref
from pathlib import Path
from typing import Any

__all__ = ["FmuInstance", "FmuCallError", "extract_once"]

EXTRACT_ROOT = Path.home() / ".cache" / "twospeed" / "fmus"


class FmuCallError(RuntimeError):
    """An FMI call returned an error status; the message carries the FMU's log."""


def extract_once(fmu_path: str | Path, root: Path | None = None) -> Path:
    """Unzip an FMU into ``root/<name>-<sha256 prefix>`` unless that folder exists; returns the folder."""
    fmu_path = Path(fmu_path)
    if not fmu_path.is_file():
        raise FileNotFoundError(f"FMU not found: {fmu_path} (build it with: .venv/bin/python build_fmu.py)")
    digest = hashlib.sha256(fmu_path.read_bytes()).hexdigest()[:16]
    target = (root or EXTRACT_ROOT) / f"{fmu_path.stem}-{digest}"
    if not (target / "modelDescription.xml").exists():
        # each process unpacks into a folder of its own and renames it into place: the first one wins
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=target.name + ".partial-", dir=target.parent))
        with zipfile.ZipFile(fmu_path) as z:
            z.extractall(tmp)
        try:
            tmp.rename(target)
        except OSError:  # another process was first
            shutil.rmtree(tmp, ignore_errors=True)
    return target


class FmuInstance:
    """A co-simulation FMU instance with name-based get/set and error-checked calls."""

    def __init__(self, fmu_path: str | Path, instance_name: str = "instance", *, unzip_dir: Path | None = None,
                 logging_on: bool = False):
        from fmpy import read_model_description
        from fmpy.fmi2 import FMU2Slave

        self.path = Path(fmu_path)
        self.unzip_dir = unzip_dir or extract_once(self.path)
        self.model_description = read_model_description(str(self.unzip_dir / "modelDescription.xml"))
        self.variables = {v.name: v for v in self.model_description.modelVariables}
        self.log: list[str] = []
        self._slave = FMU2Slave(
            guid=self.model_description.guid,
            unzipDirectory=str(self.unzip_dir),
            modelIdentifier=self.model_description.coSimulation.modelIdentifier,
            instanceName=instance_name,
        )
        self._callbacks = self._make_callbacks()
        self._slave.instantiate(callbacks=self._callbacks, loggingOn=logging_on)
        self.time = 0.0
        self._freed = False
        # fmi2Terminate is allowed only after initialization and before any error status (FMI 2.0 state machine)
        self._initialized = False
        self._failed = False

    def _make_callbacks(self):
        from fmpy.fmi2 import (
            calloc,
            fmi2CallbackAllocateMemoryTYPE,
            fmi2CallbackFreeMemoryTYPE,
            fmi2CallbackFunctions,
            fmi2CallbackLoggerTYPE,
            free,
        )
        from fmpy.logging import addLoggerProxy

        def logger(env, instance, status, category, message):
            text = message.decode("utf-8", "replace") if isinstance(message, bytes) else str(message)
            self.log.append(text)

        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(byref(callbacks))
        return callbacks

    # ---- calls ----
    def _call(self, what: str, fn, *args):
        try:
            return fn(*args)
        except Exception as exc:  # fmpy raises FMICallException with the status
            self._failed = True
            tail = " | ".join(self.log[-3:])
            raise FmuCallError(f"{self.path.name}: {what} failed ({exc}); log: {tail or '(empty)'}") from None

    def initialize(self, start_values: dict[str, Any] | None = None, start_time: float = 0.0) -> None:
        """setupExperiment, start values, enter/exit initialization mode."""
        self._call("fmi2SetupExperiment", self._slave.setupExperiment, None, start_time)
        self._call("fmi2EnterInitializationMode", self._slave.enterInitializationMode)
        self.set(start_values or {})
        self._call("fmi2ExitInitializationMode", self._slave.exitInitializationMode)
        self._initialized = True
        self.time = start_time

    def reset(self) -> None:
        self._call("fmi2Reset", self._slave.reset)
        self._initialized = self._failed = False  # back to the instantiated state
        self.time = 0.0

    def step(self, h: float) -> None:
        """One communication step from the current time; raises FmuCallError on Error/Discard."""
        self._call(f"fmi2DoStep(t={self.time:.9g}, h={h:.6g})", self._slave.doStep, self.time, h)
        self.time += h

    def _refs(self, names) -> dict[str, list]:
        groups: dict[str, list] = {"Real": [], "Integer": [], "Boolean": [], "String": []}
        for name in names:
            if name not in self.variables:
                raise KeyError(f"{self.path.name} has no variable {name!r}")
            v = self.variables[name]
            groups[v.type if v.type != "Enumeration" else "Integer"].append(name)
        return groups

    def set(self, values: dict[str, Any]) -> None:
        for kind, names in self._refs(values).items():
            if not names:
                continue
            refs = [self.variables[n].valueReference for n in names]
            vals = [values[n] for n in names]
            setter = {"Real": self._slave.setReal, "Integer": self._slave.setInteger,
                      "Boolean": self._slave.setBoolean, "String": self._slave.setString}[kind]
            if kind == "String":
                vals = [str(x) for x in vals]
            self._call(f"fmi2Set{kind}({', '.join(names)})", setter, refs, vals)

    def get(self, names) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for kind, group in self._refs(names).items():
            if not group:
                continue
            refs = [self.variables[n].valueReference for n in group]
            getter = {"Real": self._slave.getReal, "Integer": self._slave.getInteger,
                      "Boolean": self._slave.getBoolean, "String": self._slave.getString}[kind]
            out.update(zip(group, self._call(f"fmi2Get{kind}", getter, refs)))
        return out

    def get_state(self):
        return self._call("fmi2GetFMUstate", self._slave.getFMUstate)

    def set_state(self, state) -> None:
        self._call("fmi2SetFMUstate", self._slave.setFMUstate, state)

    def serialize(self) -> bytes:
        state = self.get_state()
        data = self._call("fmi2SerializeFMUstate", self._slave.serializeFMUstate, state)
        self._slave.freeFMUstate(state)
        return bytes(data)

    def deserialize(self, data: bytes) -> None:
        state = self._call("fmi2DeSerializeFMUstate", self._slave.deSerializeFMUstate, bytes(data))
        self.set_state(state)
        self._slave.freeFMUstate(state)

    def close(self) -> None:
        if self._freed:
            return
        self._freed = True
        try:
            if self._initialized and not self._failed:
                self._slave.terminate()
        finally:
            self._slave.freeInstance()

    def __enter__(self) -> FmuInstance:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
