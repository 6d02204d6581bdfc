"""A [system] scenario as an SSP 1.0 file (written with pyssp-standard), and its run under libcosim's master.

:func:`export_ssp` writes ``SystemStructure.ssd`` - one component per FMU
instance, named as in the scenario, with the scenario's start values as an
inline SSV parameter binding, the connections, and the default experiment
(stop time; the step size in libcosim's ``com.opensimulationplatform``
annotation) - and the FMU files under ``resources/``. Every variable the
scenario names is checked against the FMU's model description first: an
unknown name raises :class:`SspError` naming the scenario file, the key and
the FMU's variables. The written SSD is checked with pyssp-standard's schema
and connection checks (:func:`validate_ssd`).

:func:`run_ssp_libcosim` runs such a file with libcosim's fixed-step
algorithm, which steps every FMU from the same communication point with the
outputs of the previous one: Jacobi, the algorithm of ``simulate_system`` with
``master = "jacobi"``. Scenario events are not part of SSP; they are applied
through libcosim's override manipulator before the step that starts at the
first communication point k h >= time, as ``simulate_system`` does. Time
comes from an integer step counter (libcosim counts integer nanoseconds).

Differences from ``simulate_system`` that come from libcosim itself:

- Initialization: libcosim transfers connected values into the inputs while
  the FMUs are in initialization mode; our master sets the scenario's start
  values and exchanges after fmi2ExitInitializationMode. An FMU output read
  in initialization mode is its declared start value (our FMUs declare
  ``initial = exact`` and compute the real value at exit), so a connected
  input that an FMU uses to initialize - the transmission's static
  deflection from ``torque_drive_Nm`` - gets the source's declared start
  (the engine's 1000 N.m), not the scenario's start value. Row 0 of the run
  shows the values the connected inputs received.
- Step size: libcosim passes each FMU the difference of the two communication
  points converted to seconds, which varies by an ulp from step to step
  unless the step is a dyadic number of seconds (for example 1/512 s).
- An override persists until reset, while our master's event value on a
  connected input would be overwritten at the next exchange: events may
  therefore set only unconnected inputs (checked).
- libcosim cannot be observed between initialization and the first step: the
  row at t = 0 comes from a time-series observer, which handles Real and
  Integer variables only; a Boolean output's t = 0 value is missing
  (``pandas.NA``).
"""

from __future__ import annotations

import math
import shutil
import tempfile
import zipfile
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import pandas as pd

    from .scenario import Scenario

__all__ = ["SspError", "SsdComponent", "SsdSystem", "SSD_NAME", "export_ssp", "validate_ssd", "read_ssd",
           "run_ssp_libcosim", "simulate_ssp"]

SSD_NAME = "SystemStructure.ssd"
OSP_NAMESPACE = "http://opensimulationplatform.com/SSP/OSPAnnotations"
OSP_ANNOTATION = "com.opensimulationplatform"
FMU_MIME_TYPE = "application/x-fmu-sharedlibrary"
CONNECTOR_CAUSALITIES = ("input", "output", "parameter", "calculatedParameter")
VALUE_TYPES = ("Real", "Integer", "Boolean", "String")


class SspError(ValueError):
    """An SSP export or run is impossible as asked; the message names the file, the key and what is allowed."""


@dataclass(frozen=True)
class SsdComponent:
    """A component of an SSD as read back: instance name, FMU source inside the SSP, and start values."""

    name: str
    source: str
    parameters: dict[str, float | int | bool | str]


@dataclass(frozen=True)
class SsdSystem:
    """The parts of an SSD that :func:`export_ssp` writes, read back with pyssp-standard."""

    name: str
    components: tuple[SsdComponent, ...]
    connections: tuple[tuple[str, str, str, str], ...]  # (start element, start connector, end element, end connector)
    stop_s: float | None


# ---- model descriptions ---------------------------------------------------------------------------

#: FMI 3.0 variable types -> the SSP 1.0 (and FMI 2.0) type of the same values.
FMI3_TYPES = {"Float64": "Real", "Int32": "Integer", "Boolean": "Boolean", "String": "String"}


@dataclass(frozen=True)
class _Variable:
    """What the SSP export needs of an FMU variable: name, causality and its SSP 1.0 type."""

    name: str
    causality: str
    type: str


def _variables(fmu: Path) -> dict[str, _Variable]:
    """The FMU's scalar variables in SSP 1.0 types (an FMI 3.0 FMU's Float64 is Real; arrays are left out: SSP 1.0
    has no array connectors)."""
    from fmpy import read_model_description

    md = read_model_description(str(fmu))
    fmi3 = md.fmiVersion.startswith("3")
    return {v.name: _Variable(v.name, v.causality, FMI3_TYPES.get(v.type, v.type) if fmi3 else v.type)
            for v in md.modelVariables if not getattr(v, "dimensions", None)}


def _split(ref: str) -> tuple[str, str]:
    fmu, var = ref.split(".", 1)
    return fmu, var


def _check_names(scenario: Scenario, variables: dict[str, dict[str, Any]]) -> None:
    """Raise SspError for any 'fmu.var' of the scenario the FMU does not have, or a connection SSP forbids."""
    spec = scenario.section("system")
    where = f"{scenario.path}: [system]"

    def lookup(ref: str, key: str) -> Any:
        fmu, var = _split(ref)
        if var not in variables[fmu]:
            raise SspError(f"{where}.{key} = {ref!r}: FMU instance {fmu!r} has no variable {var!r}; "
                           f"allowed: {', '.join(sorted(variables[fmu]))}")
        return variables[fmu][var]

    for ref in scenario.fmus:
        for name in ref.parameters:
            v = lookup(f"{ref.name}.{name}", f"fmus[{ref.name}].parameters")
            if v.type not in VALUE_TYPES:
                raise SspError(f"{where}.fmus[{ref.name}].parameters.{name}: type {v.type} is not supported; "
                               f"allowed: {', '.join(VALUE_TYPES)}")
    for i, c in enumerate(spec["connections"]):
        src = lookup(c["from"], f"connections[{i}].from")
        dst = lookup(c["to"], f"connections[{i}].to")
        if src.causality not in ("output", "calculatedParameter") or dst.causality != "input":
            raise SspError(f"{where}.connections[{i}]: {c['from']} ({src.causality}) -> {c['to']} "
                           f"({dst.causality}); allowed: output or calculatedParameter -> input")
        if src.type != dst.type:
            raise SspError(f"{where}.connections[{i}]: {c['from']} is {src.type}, {c['to']} is {dst.type}; "
                           "allowed: the same type at both ends")
    for i, e in enumerate(spec["events"]):
        for ref in e["set"]:
            lookup(ref, f"events[{i}].set")
    for i, ref in enumerate(spec["outputs"]):
        lookup(ref, f"outputs[{i}]")


# ---- export ---------------------------------------------------------------------------------------

def _connector(variable: Any):
    from pyssp_standard.common_content_ssc import TypeBoolean, TypeInteger, TypeReal, TypeString
    from pyssp_standard.ssd import Connector

    type_ = {"Real": lambda: TypeReal(None), "Integer": TypeInteger, "Boolean": TypeBoolean,
             "String": TypeString}[variable.type]()
    return Connector(name=variable.name, kind=variable.causality, type_=type_)


def _ssv_text(where: str, variable: Any, value: Any) -> str:
    """The SSV text of a start value, checked against the variable's type."""
    kind = variable.type
    ok = {"Real": isinstance(value, (int, float)) and not isinstance(value, bool),
          "Integer": isinstance(value, (int, float)) and not isinstance(value, bool) and float(value).is_integer(),
          "Boolean": isinstance(value, bool), "String": isinstance(value, str)}[kind]
    if not ok:
        raise SspError(f"{where} = {value!r} has the wrong type; allowed: {kind}")
    if kind == "Real":
        return repr(float(value))  # the shortest text that reads back to the same double
    if kind == "Integer":
        return str(int(value))
    if kind == "Boolean":
        return "true" if value else "false"
    return value


def _parameter_binding(scenario: Scenario, name: str, variables: dict[str, Any], values: Mapping[str, Any]):
    from pyssp_standard.parameter_types import ParameterType
    from pyssp_standard.ssd import ParameterBinding
    from pyssp_standard.ssv import Parameter, SSVElem

    parameters = []
    for var, value in values.items():
        v = variables[var]
        text = _ssv_text(f"{scenario.path}: [system].fmus[{name}].parameters.{var}", v, value)
        value_type = ParameterType(v.type, {"value": text})
        # pyssp-standard 0.9.1 writes every key of the value type, None included: a Real without unit fails
        value_type.parameter = {k: x for k, x in value_type.parameter.items() if x is not None}
        parameters.append(Parameter(name=var, type_name=v.type, type_value=value_type))
    return ParameterBinding(ssv=SSVElem(name=f"{name}_start_values", parameters=parameters))


def _osp_step_annotation(step_s: float):
    """libcosim's fixed-step annotation, the osp prefix declared on ssc:Annotation.

    libcosim takes every child of osp:Algorithm, attributes included, for an
    algorithm name: a namespace declaration there fails with "Unknown
    algorithm: <xmlattr>".
    """
    from lxml import etree as ET
    from pyssp_standard.common_content_ssc import Annotation
    from pyssp_standard.standard import ModelicaStandard

    root = ET.Element(ET.QName(ModelicaStandard.namespaces["ssc"], "Annotation"), type=OSP_ANNOTATION,
                      nsmap={"osp": OSP_NAMESPACE})
    algorithm = ET.SubElement(root, ET.QName(OSP_NAMESPACE, "Algorithm"))
    ET.SubElement(algorithm, ET.QName(OSP_NAMESPACE, "FixedStepAlgorithm"), baseStepSize=repr(float(step_s)))
    return Annotation(root)


def export_ssp(scenario: Scenario, path: str | Path) -> Path:
    """Write the scenario's [system] as an SSP 1.0 file at ``path`` (``*.ssp``); returns the resolved path.

    Components are the scenario's FMU instances (their names) with the
    scenario's start values as parameter bindings; the FMU files go to
    ``resources/``; connectors are every input, output and parameter of each
    FMU. Events, outputs and output_every are not part of SSP: pass them to
    :func:`run_ssp_libcosim`, or use :func:`simulate_ssp`. Raises
    :class:`SspError` for an unknown variable name, a connection SSP does
    not allow, or an SSD that fails validation.
    """
    from pyssp_standard.ssd import Component, Connection, DefaultExperiment, System
    from pyssp_standard.ssp import SSP

    if scenario.kind != "system":
        raise SspError(f"{scenario.path}: kind = {scenario.kind!r}; allowed: 'system'")
    spec = scenario.section("system")
    path = Path(path).resolve()
    if path.suffix != ".ssp":
        raise SspError(f"{path}: the file name must end in .ssp")
    for ref in scenario.fmus:
        if not ref.path.is_file():
            raise SspError(f"{scenario.path}: [system].fmus[{ref.name}].path = {ref.path} does not exist "
                           "(build the FMUs with: .venv/bin/python build_fmu.py)")
    variables = {ref.name: _variables(ref.path) for ref in scenario.fmus}
    _check_names(scenario, variables)
    # one resource per distinct FMU file; a different file of an already used name gets the instance name in front
    sources: dict[Path, str] = {}
    for ref in scenario.fmus:
        if ref.path not in sources:
            name = ref.path.name if ref.path.name not in sources.values() else f"{ref.name}_{ref.path.name}"
            sources[ref.path] = name

    staging = Path(tempfile.mkdtemp(prefix="twospeed_ssp_"))
    try:
        for fmu, name in sources.items():
            shutil.copyfile(fmu, staging / name)
        path.unlink(missing_ok=True)
        with SSP(path, mode="w") as ssp:
            for name in sources.values():
                ssp.add_resource(staging / name)
            with ssp.system_structure as ssd:
                ssd.name = scenario.path.stem
                ssd.version = "1.0"
                ssd.system = System(name=scenario.path.stem)
                for ref in scenario.fmus:
                    component = Component()
                    component.name = ref.name
                    component.component_type = FMU_MIME_TYPE
                    component.source = f"resources/{sources[ref.path]}"
                    component.connectors = [_connector(v) for v in variables[ref.name].values()
                                            if v.causality in CONNECTOR_CAUSALITIES and v.type in VALUE_TYPES]
                    if ref.parameters:
                        component.parameter_bindings = [
                            _parameter_binding(scenario, ref.name, variables[ref.name], ref.parameters)]
                    ssd.system.elements.append(component)
                for c in spec["connections"]:
                    (a, b), (d, e) = _split(c["from"]), _split(c["to"])
                    ssd.add_connection(Connection(start_element=a, start_connector=b, end_element=d,
                                                  end_connector=e))
                experiment = DefaultExperiment()
                experiment.start_time = 0.0
                experiment.stop_time = float(spec["stop_s"])
                experiment.annotations.add_annotation(_osp_step_annotation(spec["step_s"]))
                ssd.default_experiment = experiment
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    problems = validate_ssd(path)
    if problems:
        raise SspError(f"{path}: the written SSD does not validate: {'; '.join(problems)}")
    return path


# ---- validation and reading back ------------------------------------------------------------------

def validate_ssd(path: str | Path) -> list[str]:
    """Problems of the SSD in an .ssp file (or of an .ssd file); an empty list means valid.

    pyssp-standard's checks: the SSP 1.0 XML schema, and the connection
    semantics (allowed connector kinds, an input with more than one source, a
    connection to a connector the system does not declare). For an .ssp,
    also that every component's source is in the archive.
    """
    import xmlschema
    from lxml import etree as ET
    from pyssp_standard.ssd import SSD

    path = Path(path)
    with tempfile.TemporaryDirectory(prefix="twospeed_ssd_") as tmp:
        names: set[str] | None = None
        ssd_path = path
        if path.suffix == ".ssp":
            try:
                with zipfile.ZipFile(path) as z:
                    names = set(z.namelist())
                    if SSD_NAME not in names:
                        return [f"{path}: no {SSD_NAME} in the archive"]
                    ssd_path = Path(z.extract(SSD_NAME, tmp))
            except (OSError, zipfile.BadZipFile) as exc:
                return [f"{path}: not a readable SSP archive: {exc}"]
        try:
            ssd = SSD(ssd_path, mode="r")
            ssd.__check_compliance__()
        except (xmlschema.XMLSchemaException, ET.XMLSyntaxError, OSError) as exc:
            return [f"{path}: schema: {str(exc).splitlines()[0]}"]
        problems: list[str] = []
        try:
            problems += ssd.check_connections(connector_not_in_system=True)
        except KeyError as exc:  # pyssp-standard looks the connector up before it reports it missing
            problems.append(f"{path}: a connection names a connector the system does not declare: {exc}")
        for element in ssd.system.elements:
            if names is not None and element.source not in names:
                problems.append(f"{path}: component {element.name}: source {element.source} is not in the archive")
        return problems


def _read_value(kind: str, text: str) -> float | int | bool | str:
    return {"Real": float, "Integer": int, "Boolean": lambda s: s == "true"}.get(kind, str)(text)


def read_ssd(path: str | Path) -> SsdSystem:
    """Components, start values, connections and stop time of the SSD in an .ssp file (pyssp-standard)."""
    from pyssp_standard.ssp import SSP

    with SSP(Path(path), mode="r") as ssp:
        ssd = ssp.system_structure
        components = []
        for element in ssd.system.elements:
            values: dict[str, Any] = {}
            for binding in element.parameter_bindings or []:
                for p in binding.ssv.parameters if binding.ssv is not None else []:
                    values[p["name"]] = _read_value(p["type_name"], p["type_value"].parameter["value"])
            components.append(SsdComponent(element.name, element.source, values))
        connections = tuple((c.start_element, c.start_connector, c.end_element, c.end_connector)
                            for c in ssd.system.connections)
        stop = ssd.default_experiment.stop_time if ssd.default_experiment is not None else None
        return SsdSystem(ssd.system.name, tuple(components), connections, stop)


# ---- running under libcosim -----------------------------------------------------------------------

def _libcosim_error(what: str) -> RuntimeError:
    from libcosimpy._internal import get_last_error_message

    return RuntimeError(f"libcosim: {what} failed: {get_last_error_message()}")


def _event_step(t: float, h: float) -> int:
    """The first step k with t <= k h + 1e-12: the rule of simulate_system."""
    k = max(0, math.floor(t / h) - 1)
    while k * h + 1e-12 < t:
        k += 1
    return k


def run_ssp_libcosim(path: str | Path, *, step_s: float, stop_s: float, events: Sequence[Mapping[str, Any]] = (),
                     outputs: Iterable[str] = (), output_every: int = 1) -> pd.DataFrame:
    """Run an SSP with libcosim's fixed-step master; returns columns ``time_s`` and ``'fmu.var'``.

    ``events`` are scenario events ({'time': s, 'set': {'fmu.var': value}})
    on unconnected inputs, applied with libcosim's override manipulator
    before the step that starts at the first communication point k h >= time.
    Rows at t = 0, every ``output_every`` steps and at the end, as
    ``simulate_system``; any variable may be an output (an input shows the
    value it received). ``step_s`` must be a whole number of nanoseconds.
    """
    import pandas as pd
    from libcosimpy.CosimEnums import CosimVariableCausality, CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimManipulator import CosimManipulator
    from libcosimpy.CosimObserver import CosimObserver

    path = Path(path).resolve()
    if not path.is_file():
        raise FileNotFoundError(f"SSP not found: {path}")
    for key, value in (("step_s", step_s), ("stop_s", stop_s)):
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value) and value > 0):
            raise SspError(f"{key} = {value!r} is out of range; allowed: finite and > 0")
    step_ns = round(step_s * 1e9)
    if step_ns < 1 or abs(step_ns - step_s * 1e9) > 1e-6 * step_ns:
        raise SspError(f"step_s = {step_s!r} is out of range; allowed: a whole number of nanoseconds")
    if isinstance(output_every, bool) or not isinstance(output_every, int) or output_every < 1:
        raise SspError(f"output_every = {output_every!r} is out of range; allowed: an integer >= 1")
    n_steps = int(math.floor(stop_s / step_s + 1e-9))
    if n_steps < 1:
        raise SspError(f"stop_s = {stop_s!r} is out of range; allowed: >= step_s = {step_s!r}")
    connected_inputs = {(c[2], c[3]) for c in read_ssd(path).connections}

    log_output_level(CosimLogLevel.WARNING)  # libcosim logs at debug level to stderr by default
    try:
        execution = CosimExecution.from_ssp_file(str(path), step_size=step_ns)
    except AssertionError:
        raise _libcosim_error(f"loading {path}") from None
    index = {info.name.decode(): info.index for info in execution.slave_infos()}
    variables = {name: {v.name.decode(): v for v in execution.slave_variables(i)} for name, i in index.items()}

    def lookup(ref: Any, where: str) -> tuple[str, str, Any]:
        if not isinstance(ref, str) or "." not in ref:
            raise SspError(f"{path}: {where} = {ref!r} must be 'fmu.variable'")
        fmu, var = _split(ref)
        if fmu not in variables:
            raise SspError(f"{path}: {where} = {ref!r} names an unknown FMU {fmu!r}; "
                           f"allowed: {', '.join(sorted(variables))}")
        if var not in variables[fmu]:
            raise SspError(f"{path}: {where} = {ref!r}: {fmu} has no variable {var!r}; "
                           f"allowed: {', '.join(sorted(variables[fmu]))}")
        return fmu, var, variables[fmu][var]

    output_refs = [lookup(ref, f"outputs[{i}]") for i, ref in enumerate(outputs)]
    planned: list[tuple[int, list[tuple[str, str, Any, Any]]]] = []
    for i, event in enumerate(sorted(events, key=lambda e: e["time"])):
        t = event["time"]
        if isinstance(t, bool) or not isinstance(t, (int, float)) or not 0 <= t <= stop_s:
            raise SspError(f"{path}: events[{i}].time = {t!r} is out of range; allowed: 0 <= time <= stop_s")
        sets = []
        for ref, value in event["set"].items():
            fmu, var, v = lookup(ref, f"events[{i}].set")
            if CosimVariableCausality(v.causality) != CosimVariableCausality.INPUT or (fmu, var) in connected_inputs:
                raise SspError(f"{path}: events[{i}].set: {ref!r} is not an unconnected input; allowed: unconnected "
                               "inputs (an override persists, so a connection would no longer drive the input)")
            if CosimVariableType(v.type) == CosimVariableType.STRING:
                raise SspError(f"{path}: events[{i}].set: {ref!r} is a String; allowed: Real, Integer, Boolean")
            sets.append((fmu, var, v, value))
        planned.append((_event_step(float(t), step_s), sets))

    last = CosimObserver.create_last_value()
    series = CosimObserver.create_time_series(buffer_size=4)
    override = CosimManipulator.create_override()
    if not (execution.add_observer(last) and execution.add_observer(series) and execution.add_manipulator(override)):
        raise _libcosim_error("adding the observers and the override manipulator")
    series_types = (CosimVariableType.REAL, CosimVariableType.INTEGER)
    for fmu, _, v in output_refs:
        if CosimVariableType(v.type) in series_types:
            series.start_time_series(index[fmu], v.reference, CosimVariableType(v.type))
    getters = {CosimVariableType.REAL: last.last_real_values, CosimVariableType.INTEGER: last.last_integer_values,
               CosimVariableType.BOOLEAN: last.last_boolean_values, CosimVariableType.STRING: last.last_string_values}
    setters = {CosimVariableType.REAL: override.slave_real_values,
               CosimVariableType.INTEGER: override.slave_integer_values,
               CosimVariableType.BOOLEAN: override.slave_boolean_values}

    def observe() -> dict[str, Any]:
        return {f"{fmu}.{var}": getters[CosimVariableType(v.type)](index[fmu], [v.reference])[0]
                for fmu, var, v in output_refs}

    def initial() -> dict[str, Any]:
        row: dict[str, Any] = {}
        for fmu, var, v in output_refs:
            kind = CosimVariableType(v.type)
            row[f"{fmu}.{var}"] = pd.NA
            if kind not in series_types:
                continue
            read = series.time_series_real_samples if kind == CosimVariableType.REAL else \
                series.time_series_integer_samples
            # libcosimpy 0.0.6 trims the samples by counting step numbers equal to 0, which drops the step-0
            # sample when it is the only one asked for: ask for steps 0 and 1 and keep step 0
            times, steps, values = read(index[fmu], v.reference, from_step=0, sample_count=2)
            if len(steps) and steps[0] == 0 and times[0] == 0:
                row[f"{fmu}.{var}"] = values[0]
            series.stop_time_series(index[fmu], v.reference, kind)
        return row

    rows: list[dict[str, Any]] = []
    k = 0
    pending = list(planned)
    for target in sorted({*range(output_every, n_steps + 1, output_every), n_steps}):
        while k < target:
            while pending and pending[0][0] <= k:
                for fmu, var, v, value in pending.pop(0)[1]:
                    if not setters[CosimVariableType(v.type)](index[fmu], [v.reference], [value]):
                        raise _libcosim_error(f"override of {fmu}.{var}")
            # the first step alone, so that the step-0 sample (after initialization) is still in the series buffer
            stop_at = 1 if k == 0 else min(target, pending[0][0]) if pending else target
            if not execution.step(stop_at - k):
                raise _libcosim_error(f"stepping from t = {k * step_s:.9g} s")
            if k == 0:
                rows.append({"time_s": 0.0, **initial()})
            k = stop_at
        now = execution.status().current_time
        if now != k * step_ns:
            raise RuntimeError(f"libcosim is at t = {now} ns, expected {k * step_ns} ns")
        rows.append({"time_s": k * step_s, **observe()})
    del execution
    frame = pd.DataFrame(rows)
    for fmu, var, v in output_refs:
        if CosimVariableType(v.type) == CosimVariableType.BOOLEAN:
            frame[f"{fmu}.{var}"] = frame[f"{fmu}.{var}"].astype("boolean")
    return frame


def simulate_ssp(scenario: Scenario, path: str | Path) -> pd.DataFrame:
    """Export the scenario to ``path`` and run it with libcosim, with the scenario's events, outputs and step."""
    spec = scenario.section("system")
    ssp = export_ssp(scenario, path)
    return run_ssp_libcosim(ssp, step_s=spec["step_s"], stop_s=spec["stop_s"], events=spec["events"],
                            outputs=spec["outputs"], output_every=spec["output_every"])
