"""The project's one fmpy host: an FMI 2.0 or 3.0 co-simulation FMU instance, addressed by variable name.

The FMI version comes from the FMU's modelDescription.xml; the calls are the
same for both (FMI 3.0's Float64 and Int32 answer to the FMI 2.0 kinds "Real"
and "Integer", an array variable reads as a list), so every caller runs
either transmission FMU.

Used by the scenario runner, the system master, the benchmarks and the tests.
The FMU is extracted once to a stable folder and instantiated once; sweeps
reuse the instance through reset and FMU state instead of re-extracting.
Communication time comes from an integer step counter (t = t_base + n h, the
base moving only when the step size changes), never from accumulating h.
Every message the FMU logs is kept in :attr:`FmuInstance.log` as (status,
text); a failing call raises :class:`FmuCallError` with the last messages,
and :func:`fmi_status` returns the status instead, for callers that expect
failures. Repeated reads and writes go through :class:`RealReader` /
:class:`RealWriter`, which keep their ctypes arrays from call to call.
"""

from __future__ import annotations

import ctypes
import hashlib
import math
import shutil
import tempfile
import zipfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["FmuInstance", "FmuCallError", "FmuState", "RealReader", "RealWriter", "extract_once", "fmi_status",
           "steps_within", "steps_covering"]

EXTRACT_ROOT = Path.home() / ".cache" / "twospeed" / "fmus"
#: FMI 2.0 status codes (fmi2Status)
OK, WARNING, DISCARD, ERROR, FATAL = range(5)
_LAST_MESSAGES = 3  # messages quoted in an FmuCallError
#: FMI 3.0 variable types under the FMI 2.0 kind callers name them by
_FMI3_KINDS = {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean", "String": "String"}


class FmuCallError(RuntimeError):
    """An FMI call returned an error status; the message carries the FMU's last log messages."""


def fmi_status(call: Callable[..., Any], *args: Any) -> int:
    """Status of an FMI call through fmpy: 0 (ok) or the failing status (fmpy raises above fmi2Warning)."""
    from fmpy.fmi1 import FMICallException

    try:
        call(*args)
    except FMICallException as exc:
        return int(exc.status)
    return OK


def _decimal(value_s: float) -> Fraction:
    """The decimal a time was written as (its shortest repr): 0.1 is 1/10, not the binary float nearest it."""
    return Fraction(repr(float(value_s)))


def steps_within(duration_s: float, step_s: float) -> int:
    """Number of whole communication steps of step_s (s) within duration_s (s), exact on the decimal values."""
    return math.floor(_decimal(duration_s) / _decimal(step_s))


def steps_covering(duration_s: float, step_s: float) -> int:
    """Fewest communication steps of step_s (s) that reach duration_s (s), exact on the decimal values."""
    return math.ceil(_decimal(duration_s) / _decimal(step_s))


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
        for so in (tmp / "binaries").rglob("*.so"):
            so.chmod(0o755)
        try:
            tmp.rename(target)
        except OSError:  # another process was first
            shutil.rmtree(tmp, ignore_errors=True)
    return target


@dataclass(frozen=True)
class _Clock:
    """Communication time t = base_s + steps * step_s (s): an integer count since the last change of step size."""

    base_s: float = 0.0
    steps: int = 0
    step_s: float = 0.0

    @property
    def time_s(self) -> float:
        return self.base_s + self.steps * self.step_s

    def advanced(self, step_s: float) -> _Clock:
        if step_s == self.step_s:
            return _Clock(self.base_s, self.steps + 1, step_s)
        return _Clock(self.time_s, 1, step_s)


@dataclass(frozen=True)
class FmuState:
    """An FMU state (fmi2GetFMUstate) together with the master's communication time at that point."""

    pointer: Any
    clock: _Clock


class RealReader:
    """fmi2GetReal of a fixed list of variables into a preallocated array (returned, reused by the next call)."""

    def __init__(self, fmu: FmuInstance, names: Sequence[str]) -> None:
        self.names = tuple(names)
        self._fmu = fmu
        self._refs = (ctypes.c_uint * len(self.names))(*fmu.value_references(self.names, "Real"))
        self.values = np.zeros(len(self.names))
        self._buffer = self.values.ctypes.data_as(ctypes.POINTER(ctypes.c_double))

    def __call__(self) -> np.ndarray:
        slave, n = self._fmu.slave, len(self.names)
        if self._fmu.fmi_version == 3:
            self._fmu._checked("fmi3GetFloat64", slave.fmi3GetFloat64, slave.component, self._refs, n, self._buffer, n)
        else:
            self._fmu._checked("fmi2GetReal", slave.fmi2GetReal, slave.component, self._refs, n, self._buffer)
        return self.values

    def as_dict(self) -> dict[str, float]:
        """One call; the values by name."""
        return dict(zip(self.names, self().tolist()))


class RealWriter:
    """fmi2SetReal of a fixed list of variables from a preallocated array."""

    def __init__(self, fmu: FmuInstance, names: Sequence[str]) -> None:
        self.names = tuple(names)
        self._fmu = fmu
        self._refs = (ctypes.c_uint * len(self.names))(*fmu.value_references(self.names, "Real"))
        self._values = (ctypes.c_double * len(self.names))()

    def __call__(self, *values: float) -> None:
        self._values[:] = values
        slave, n = self._fmu.slave, len(self.names)
        if self._fmu.fmi_version == 3:
            self._fmu._checked(f"fmi3SetFloat64({', '.join(self.names)})", slave.fmi3SetFloat64, slave.component,
                               self._refs, n, self._values, n)
        else:
            self._fmu._checked(f"fmi2SetReal({', '.join(self.names)})", slave.fmi2SetReal, slave.component,
                               self._refs, n, self._values)


class FmuInstance:
    """A co-simulation FMU instance with name-based get/set, an integer-count clock and error-checked calls.

    ``slave`` is fmpy's FMU2Slave or FMU3Slave (``fmi_version`` 2 or 3), for calls this class does not wrap.
    """

    def __init__(self, fmu_path: str | Path, instance_name: str = "instance", *, unzip_dir: Path | None = None,
                 logging_on: bool = False) -> None:
        from fmpy import read_model_description
        from fmpy.fmi2 import FMU2Slave
        from fmpy.fmi3 import FMU3Slave

        self.path = Path(fmu_path)
        self.unzip_dir = Path(unzip_dir) if unzip_dir is not None else extract_once(self.path)
        self.model_description = read_model_description(str(self.unzip_dir / "modelDescription.xml"))
        self.fmi_version = 3 if self.model_description.fmiVersion.startswith("3") else 2
        self.variables = {v.name: v for v in self.model_description.modelVariables}
        self.log: list[tuple[int, str]] = []
        slave_class = FMU3Slave if self.fmi_version == 3 else FMU2Slave
        self.slave = slave_class(guid=self.model_description.guid, unzipDirectory=str(self.unzip_dir),
                                 modelIdentifier=self.model_description.coSimulation.modelIdentifier,
                                 instanceName=instance_name)
        self._clock = _Clock()
        self._freed = False
        self._stepping = False  # initialized and no failed step: the FMI 2.0 states fmi2Terminate is allowed in
        if self.fmi_version == 3:
            self._log_message = self._make_fmi3_logger()
            self._checked("fmi3InstantiateCoSimulation", self.slave.instantiate, False, logging_on, False, False,
                          self._log_message)
        else:
            self._callbacks = self._make_callbacks()
            self._checked("fmi2Instantiate", self.slave.instantiate, False, self._callbacks, logging_on)

    def _record(self, status: int, message: Any) -> None:
        text = message.decode("utf-8", "replace") if isinstance(message, bytes) else str(message)
        self.log.append((int(status), text))

    def _make_fmi3_logger(self):
        from fmpy.fmi3 import fmi3LogMessageCallback

        return fmi3LogMessageCallback(lambda env, status, category, message: self._record(status, message))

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
            self._record(status, message)

        callbacks = fmi2CallbackFunctions()
        callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(calloc)
        callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(free)
        addLoggerProxy(ctypes.byref(callbacks))
        return callbacks

    # ---- calls ----

    def _checked(self, what: str, fn, *args):
        try:
            return fn(*args)
        except Exception as exc:  # fmpy raises FMICallException with the status; instantiate raises Exception
            tail = " | ".join(text for _, text in self.log[-_LAST_MESSAGES:])
            raise FmuCallError(f"{self.path.name}: {what} failed ({exc}); log: {tail or '(empty)'}") from None

    @property
    def time(self) -> float:
        """The current communication point (s)."""
        return self._clock.time_s

    def initialize(self, start_values: dict[str, Any] | None = None, start_time: float = 0.0) -> None:
        """setupExperiment, start values, enter/exit initialization mode; the clock starts at start_time (s)."""
        if self.fmi_version == 3:
            self._checked("fmi3EnterInitializationMode", self.slave.enterInitializationMode, None, start_time)
        else:
            self._checked("fmi2SetupExperiment", self.slave.setupExperiment, None, start_time)
            self._checked("fmi2EnterInitializationMode", self.slave.enterInitializationMode)
        self.set(start_values or {})
        self._checked(f"fmi{self.fmi_version}ExitInitializationMode", self.slave.exitInitializationMode)
        self._clock = _Clock(base_s=float(start_time))
        self._stepping = True

    def reset(self) -> None:
        self._checked(f"fmi{self.fmi_version}Reset", self.slave.reset)
        self._clock = _Clock()
        self._stepping = False

    def step(self, h: float) -> None:
        """One communication step of h (s) from the current point; raises FmuCallError on Error/Discard."""
        t = self.time
        try:
            self._checked(f"fmi{self.fmi_version}DoStep(t={t:.9g}, h={h:.6g})", self.slave.doStep, t, h)
        except FmuCallError:
            self._stepping = False  # Discard or Error: close() frees without fmi2Terminate
            raise
        self._clock = self._clock.advanced(h)

    def value_references(self, names: Sequence[str], kind: str | None = None) -> list[int]:
        """Value references of names; KeyError for an unknown name, TypeError for another type than kind."""
        refs = []
        for name in names:
            if name not in self.variables:
                raise KeyError(f"{self.path.name} has no variable {name!r}")
            variable = self.variables[name]
            if kind is not None and self._kind(variable) != kind:
                raise TypeError(f"{self.path.name}: {name} is {variable.type}, not {kind}")
            refs.append(variable.valueReference)
        return refs

    def _kind(self, variable: Any) -> str:
        """The FMI 2.0 kind of a variable (Real, Integer, Boolean, String; an FMI 3.0 type by its FMI 2.0 kind)."""
        kind = _FMI3_KINDS.get(variable.type, variable.type) if self.fmi_version == 3 else variable.type
        return "Integer" if kind == "Enumeration" else kind

    def _groups(self, names) -> dict[str, list[str]]:
        groups: dict[str, list[str]] = {"Real": [], "Integer": [], "Boolean": [], "String": []}
        self.value_references(names)
        for name in names:
            groups[self._kind(self.variables[name])].append(name)
        return groups

    def _accessor(self, kind: str, direction: str) -> tuple[str, Callable[..., Any]]:
        """(FMI function name, fmpy method) that gets or sets variables of an FMI 2.0 kind."""
        fmi3_type = {"Real": "Float64", "Integer": "Int32"}.get(kind, kind) if self.fmi_version == 3 else kind
        return f"fmi{self.fmi_version}{direction}{fmi3_type}", getattr(self.slave, f"{direction.lower()}{fmi3_type}")

    def set(self, values: dict[str, Any]) -> None:
        """Set variables of any type by name."""
        for kind, names in self._groups(values).items():
            if not names:
                continue
            refs = [self.variables[n].valueReference for n in names]
            vals = [str(values[n]) if kind == "String" else values[n] for n in names]
            what, setter = self._accessor(kind, "Set")
            self._checked(f"{what}({', '.join(names)})", setter, refs, vals)

    def get(self, names: Sequence[str]) -> dict[str, Any]:
        """Get variables of any type by name."""
        out: dict[str, Any] = {}
        for kind, group in self._groups(names).items():
            if not group:
                continue
            what, getter = self._accessor(kind, "Get")
            scalars = [n for n in group if not self._size(n)]
            refs = [self.variables[n].valueReference for n in scalars]
            out.update(zip(scalars, self._checked(what, getter, refs) if refs else ()))
            for name in (n for n in group if self._size(n)):  # an FMI 3.0 array: its elements as a list
                out[name] = list(self._checked(what, getter, [self.variables[name].valueReference], self._size(name)))
        return out

    def _size(self, name: str) -> int:
        """Number of elements of an FMI 3.0 array variable (fixed dimensions); 0 for a scalar."""
        dimensions = getattr(self.variables[name], "dimensions", None) or []
        return math.prod(int(d.start) for d in dimensions) if dimensions else 0

    def outputs(self) -> dict[str, Any]:
        """Every output variable by name."""
        return self.get([name for name, v in self.variables.items() if v.causality == "output"])

    # ---- FMU state ----

    def _state_call(self, fmi2_name: str) -> tuple[str, Callable[..., Any]]:
        """(FMI function name, fmpy method) of an FMU-state call given by its FMI 2.0 method name."""
        if self.fmi_version == 2:
            return f"fmi2{fmi2_name[0].upper()}{fmi2_name[1:]}", getattr(self.slave, fmi2_name)
        fmi3_name = fmi2_name.replace("FMUstate", "FMUState").replace("deSerialize", "deserialize")
        return f"fmi3{fmi3_name[0].upper()}{fmi3_name[1:]}", getattr(self.slave, fmi3_name)

    def get_state(self) -> FmuState:
        return FmuState(self._checked(*self._state_call("getFMUstate")), self._clock)

    def set_state(self, state: FmuState) -> None:
        self._checked(*self._state_call("setFMUstate"), state.pointer)
        self._clock = state.clock

    def free_state(self, state: FmuState) -> None:
        self._checked(*self._state_call("freeFMUstate"), state.pointer)

    def serialize(self) -> bytes:
        """The serialized current FMU state (its communication point is :attr:`time`)."""
        state = self.get_state()
        data = self._checked(*self._state_call("serializeFMUstate"), state.pointer)
        self.free_state(state)
        return bytes(data)

    def deserialize(self, data: bytes, time_s: float) -> None:
        """Restore a serialized state, taken at communication point time_s (s)."""
        pointer = self._checked(*self._state_call("deSerializeFMUstate"), bytes(data))
        self.set_state(FmuState(pointer, _Clock(base_s=float(time_s))))
        self.free_state(FmuState(pointer, self._clock))

    def close(self) -> None:
        if self._freed:
            return
        self._freed = True
        try:
            if self._stepping:
                self.slave.terminate()
        finally:
            self.slave.freeInstance()

    def __enter__(self) -> FmuInstance:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
