"""Scenario files: declarative TOML, validated key by key; nothing in a scenario is executed as code.

A scenario has a ``kind`` (``sweep``, ``runup``, ``study``, ``system`` or ``attractor_plane``: the
library's attractor atlas over omega_h x one parameter, no FMU), an
optional ``[model]`` table of :class:`twospeed.Parameters` fields (SI units)
and the table of its kind. Every key is checked: an unknown key, a wrong type
or an out-of-range value raises :class:`ScenarioError` naming the file, the
key and what is allowed. FMU paths resolve relative to the scenario file.
"""

from __future__ import annotations

import math
import tomllib
import zipfile
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from ..model.parameters import FIELD_NAMES, Parameters

__all__ = ["ScenarioError", "Scenario", "load_scenario", "with_transmission_fmu", "KINDS", "DEFAULT_FMU"]

KINDS = ("sweep", "runup", "study", "system", "attractor_plane")
REPO_ROOT = Path(__file__).resolve().parents[2]
DEFAULT_FMU = REPO_ROOT / "dist" / "TwoSpeedTransmission.fmu"
#: modelName of the transmission FMU's FMI 2.0 and FMI 3.0 builds (how a system finds it)
TRANSMISSION_MODEL_NAMES = ("TwoSpeedTransmission", "TwoSpeedTransmission3")


class ScenarioError(ValueError):
    """A scenario file is invalid; the message names the file, the key and what is allowed."""


@dataclass(frozen=True)
class Key:
    """One allowed key: its type(s), default, and a check returning an error text or None."""

    types: tuple[type, ...]
    default: Any
    check: Callable[[Any], str | None] | None = None
    doc: str = ""


def _positive(x: Any) -> str | None:
    return None if math.isfinite(x) and x > 0 else "allowed: finite and > 0"


def _at_least(n: int) -> Callable[[Any], str | None]:
    return lambda x: None if x >= n else f"allowed: an integer >= {n}"


def _one_of(*choices: str) -> Callable[[Any], str | None]:
    return lambda x: None if x in choices else f"allowed: {', '.join(choices)}"


def _directions(x: Any) -> str | None:
    ok = isinstance(x, list) and x and all(d in ("up", "down") for d in x) and len(set(x)) == len(x)
    return None if ok else "allowed: a non-empty list of distinct 'up' / 'down'"


NUM = (int, float)
SECTIONS: dict[str, dict[str, Key]] = {
    "sweep": {
        "omega_h_start": Key(NUM, 0.1, _positive, "first omega_h of the up sweep"),
        "omega_h_stop": Key(NUM, 2.5, _positive, "last omega_h of the up sweep"),
        "omega_h_step": Key(NUM, 0.01, _positive, "omega_h increment"),
        "directions": Key((list,), ["up", "down"], _directions, "sweeps to run, each from the static state"),
        "transient_periods": Key((int,), 100, _at_least(0), "pair-12 mesh periods from the start of the speed "
                                 "change to the recording"),
        "settle_periods": Key((int,), 25, _at_least(0), "pair-12 mesh periods held at least after the "
                              "speed-change pulse, where the pulse is longer than the transient"),
        "first_transient_periods": Key((int,), 400, _at_least(0), "the same at the first point"),
        "record_periods": Key((int,), 50, _at_least(1), "pair-12 mesh periods recorded per point"),
        "speed_change_low_mode_periods": Key(NUM, 2.0, _positive,
                                             "length of the shaped torque pulse that changes the speed between "
                                             "points, in periods of the lowest elastic mode"),
        "speed_change_pieces": Key((int,), 16, _at_least(4), "piecewise-constant pieces (one doStep each) of "
                                   "that pulse; 4 or more keep its spectral zero at the lowest mode"),
    },
    "runup": {
        "omega_h_start": Key(NUM, 0.5, _positive, "omega_h at the start (initial speed)"),
        "omega_h_stop": Key(NUM, 1.5, _positive, "omega_h at the end (run-down if below the start)"),
        "duration_s": Key(NUM, 1.0, _positive, "time of the speed ramp (s)"),
        "communication_step_s": Key(NUM, 1e-4, _positive, "master step (s)"),
        "output_every": Key((int,), 1, _at_least(1), "keep every k-th communication point in the CSV"),
    },
    "study": {
        "parameter": Key((str,), None, lambda x: None if x in FIELD_NAMES else "allowed: a Parameters field name",
                         "parameter varied"),
        "values": Key((list,), None, lambda x: None if isinstance(x, list) and x else "allowed: a non-empty list",
                      "values of the parameter (SI units)"),
        "base": Key((str,), "sweep", _one_of("sweep", "runup"), "the kind repeated for every value"),
        "workers": Key((int,), 2, _at_least(1), "local worker processes"),
        "scheduler": Key((str,), "", None, "Dask scheduler address; empty: local processes"),
    },
    "system": {
        "master": Key((str,), "gauss-seidel", _one_of("gauss-seidel", "jacobi"), "coupling algorithm"),
        "step_s": Key(NUM, 1e-4, _positive, "communication step (s)"),
        "stop_s": Key(NUM, 1.0, _positive, "end time (s)"),
        "output_every": Key((int,), 10, _at_least(1), "keep every k-th communication point"),
        "fmus": Key((list,), None, None, "[[system.fmus]] tables: name, path, parameters"),
        "connections": Key((list,), [], None, "[[system.connections]] tables: from = 'a.y', to = 'b.u'"),
        "events": Key((list,), [], None, "[[system.events]] tables: time, set = {'fmu.var' = value}"),
        "outputs": Key((list,), [], None, "variables 'fmu.var' written to the CSV and plotted"),
    },
    "attractor_plane": {
        "parameter": Key((str,), None, lambda x: None if x in FIELD_NAMES else "allowed: a Parameters field name",
                         "parameter varied (a real-valued field)"),
        "values": Key((list,), None, lambda x: None if isinstance(x, list) and x else "allowed: a non-empty list",
                      "values of the parameter (SI units)"),
        "omega_h_start": Key(NUM, 1.1, _positive, "first omega_h"),
        "omega_h_stop": Key(NUM, 2.06, _positive, "last omega_h"),
        "omega_h_step": Key(NUM, 0.02, _positive, "omega_h increment"),
        "states": Key((int,), 64, _at_least(1), "starts sampled in the box per point"),
        "seed": Key((int,), 20261216, None, "seed of the sampled starts"),
        "workers": Key((int,), 2, _at_least(1), "local worker processes"),
        "scheduler": Key((str,), "", None, "Dask scheduler address; empty: local processes"),
    },
}
TOP_LEVEL = {"kind", "title", "description", "model", "fmu", *SECTIONS}


@dataclass(frozen=True)
class FmuRef:
    """An FMU of a system: its instance name, resolved path and start values."""

    name: str
    path: Path
    parameters: dict[str, float | bool | str] = field(default_factory=dict)


@dataclass(frozen=True)
class Scenario:
    """A validated scenario: kind, model parameters, the settings of each table, and where it came from."""

    path: Path
    kind: str
    title: str
    description: str
    params: Parameters
    fmu_path: Path
    settings: dict[str, dict[str, Any]]
    fmus: tuple[FmuRef, ...] = ()

    def section(self, name: str) -> dict[str, Any]:
        return self.settings[name]


def _type_name(types: tuple[type, ...]) -> str:
    return " or ".join("number" if t in NUM and len(types) == 2 else t.__name__ for t in types[:1]) if types else ""


def _check_table(where: str, table: Any, spec: dict[str, Key], required: tuple[str, ...] = ()) -> dict[str, Any]:
    if not isinstance(table, dict):
        raise ScenarioError(f"{where} must be a table")
    unknown = sorted(set(table) - set(spec))
    if unknown:
        raise ScenarioError(f"{where}: unknown key(s) {unknown}; allowed: {', '.join(spec)}")
    out: dict[str, Any] = {}
    for name, key in spec.items():
        if name not in table:
            if key.default is None and name in required:
                raise ScenarioError(f"{where}: missing key '{name}' ({key.doc})")
            out[name] = key.default
            continue
        value = table[name]
        if isinstance(value, bool) or not isinstance(value, key.types):
            raise ScenarioError(f"{where}.{name} = {value!r} has the wrong type; allowed: {_type_name(key.types)}")
        if key.check is not None and (problem := key.check(value)) is not None:
            raise ScenarioError(f"{where}.{name} = {value!r} is out of range; {problem}")
        out[name] = value
    return out


def _resolve(base: Path, text: Any, where: str) -> Path:
    if not isinstance(text, str) or not text:
        raise ScenarioError(f"{where} = {text!r} must be a path string")
    path = Path(text)
    return path if path.is_absolute() else (base / path).resolve()


def _split_variable(ref: Any, where: str, names: set[str]) -> tuple[str, str]:
    if not isinstance(ref, str) or "." not in ref:
        raise ScenarioError(f"{where} = {ref!r} must be 'fmu.variable'")
    fmu, var = ref.split(".", 1)
    if fmu not in names:
        raise ScenarioError(f"{where} = {ref!r} names an unknown FMU {fmu!r}; allowed: {', '.join(sorted(names))}")
    return fmu, var


def _check_system(where: str, system: dict[str, Any], base: Path) -> tuple[FmuRef, ...]:
    fmus = system["fmus"]
    if not isinstance(fmus, list) or not fmus:
        raise ScenarioError(f"{where}.fmus: at least one [[system.fmus]] table is required")
    refs = []
    for i, item in enumerate(fmus):
        w = f"{where}.fmus[{i}]"
        if not isinstance(item, dict):
            raise ScenarioError(f"{w} must be a table")
        unknown = sorted(set(item) - {"name", "path", "parameters"})
        if unknown:
            raise ScenarioError(f"{w}: unknown key(s) {unknown}; allowed: name, path, parameters")
        name = item.get("name")
        if not isinstance(name, str) or not name.isidentifier():
            raise ScenarioError(f"{w}.name = {name!r} must be an identifier")
        params = item.get("parameters", {})
        if not isinstance(params, dict) or not all(isinstance(v, (int, float, bool, str)) for v in params.values()):
            raise ScenarioError(f"{w}.parameters must be a table of numbers, Booleans or strings")
        refs.append(FmuRef(name, _resolve(base, item.get("path"), f"{w}.path"), dict(params)))
    names = {r.name for r in refs}
    if len(names) != len(refs):
        raise ScenarioError(f"{where}.fmus: instance names must be unique")
    for i, c in enumerate(system["connections"]):
        w = f"{where}.connections[{i}]"
        if not isinstance(c, dict) or set(c) != {"from", "to"}:
            raise ScenarioError(f"{w} must be a table with exactly the keys 'from' and 'to'")
        _split_variable(c["from"], f"{w}.from", names)
        _split_variable(c["to"], f"{w}.to", names)
    for i, e in enumerate(system["events"]):
        w = f"{where}.events[{i}]"
        if not isinstance(e, dict) or set(e) != {"time", "set"}:
            raise ScenarioError(f"{w} must be a table with exactly the keys 'time' and 'set'")
        if isinstance(e["time"], bool) or not isinstance(e["time"], NUM) or not 0 <= e["time"] <= system["stop_s"]:
            raise ScenarioError(f"{w}.time = {e['time']!r} is out of range; allowed: 0 <= time <= stop_s")
        if not isinstance(e["set"], dict) or not e["set"]:
            raise ScenarioError(f"{w}.set must be a non-empty table of 'fmu.variable' = value")
        for ref, value in e["set"].items():
            _split_variable(ref, f"{w}.set", names)
            if not isinstance(value, (int, float, bool)):
                raise ScenarioError(f"{w}.set.{ref} = {value!r} must be a number or Boolean")
    for i, ref in enumerate(system["outputs"]):
        _split_variable(ref, f"{where}.outputs[{i}]", names)
    return tuple(refs)


def load_scenario(path: str | Path) -> Scenario:
    """Read and validate a scenario file."""
    path = Path(path).resolve()
    try:
        data = tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot read: {exc.strerror}") from None
    where = str(path)
    unknown = sorted(set(data) - TOP_LEVEL)
    if unknown:
        raise ScenarioError(f"{where}: unknown key(s) {unknown}; allowed: {', '.join(sorted(TOP_LEVEL))}")
    kind = data.get("kind")
    if kind not in KINDS:
        raise ScenarioError(f"{where}: kind = {kind!r} is not allowed; allowed: {', '.join(KINDS)}")
    for text_key in ("title", "description"):
        if not isinstance(data.get(text_key, ""), str):
            raise ScenarioError(f"{where}: {text_key} must be a string")
    model = data.get("model", {})
    if not isinstance(model, dict):
        raise ScenarioError(f"{where}: [model] must be a table")
    bad = sorted(set(model) - set(FIELD_NAMES))
    if bad:
        raise ScenarioError(f"{where}: [model] unknown key(s) {bad}; allowed: {', '.join(FIELD_NAMES)}")
    try:
        params = Parameters(**model)
    except (ValueError, TypeError) as exc:
        raise ScenarioError(f"{where}: [model] {exc}") from None
    fmu_table = data.get("fmu", {})
    if not isinstance(fmu_table, dict) or set(fmu_table) - {"path"}:
        raise ScenarioError(f"{where}: [fmu] allows only the key 'path'")
    fmu_path = _resolve(path.parent, fmu_table["path"], f"{where}: [fmu].path") if fmu_table else DEFAULT_FMU
    needed = {"sweep": ("sweep",), "runup": ("runup",), "study": ("study",), "system": ("system",),
              "attractor_plane": ("attractor_plane",)}[kind]
    present = [s for s in SECTIONS if s in data]
    settings: dict[str, dict[str, Any]] = {}
    for section in SECTIONS:
        required = ("parameter", "values", "fmus") if section in needed else ()
        if section in data or section in needed:
            settings[section] = _check_table(f"{where}: [{section}]", data.get(section, {}), SECTIONS[section],
                                             required)
    if kind == "study":
        settings.setdefault(settings["study"]["base"], _check_table("", {}, SECTIONS[settings["study"]["base"]]))
        _check_study_values(where, settings["study"], params)
    extra = [s for s in present if s not in needed and not (kind == "study" and s == settings["study"]["base"])]
    if extra:
        raise ScenarioError(f"{where}: table(s) {extra} do not belong to kind = {kind!r}")
    fmus: tuple[FmuRef, ...] = ()
    if kind == "system":
        fmus = _check_system(f"{where}: [system]", settings["system"], path.parent)
    sweep = settings.get("sweep")
    if sweep is not None and sweep["omega_h_stop"] < sweep["omega_h_start"]:
        raise ScenarioError(f"{where}: [sweep].omega_h_stop = {sweep['omega_h_stop']} is out of range; "
                            f"allowed: >= omega_h_start = {sweep['omega_h_start']}")
    return Scenario(path=path, kind=kind, title=data.get("title", path.stem), description=data.get("description", ""),
                    params=params, fmu_path=fmu_path, settings=settings, fmus=fmus)


def _model_name(fmu: Path) -> str | None:
    """modelName of an FMU archive, None when it is not a readable FMU."""
    import xml.etree.ElementTree as ET

    try:
        with zipfile.ZipFile(fmu) as archive:
            return ET.fromstring(archive.read("modelDescription.xml")).get("modelName")
    except (OSError, KeyError, zipfile.BadZipFile, ET.ParseError):
        return None


def with_transmission_fmu(scenario: Scenario, fmu: str | Path) -> Scenario:
    """The scenario with another transmission FMU (e.g. the FMI 3.0 build): ``[fmu] path`` and, in a system,
    every ``[[system.fmus]]`` whose FMU is a transmission (by modelName)."""
    fmu = Path(fmu).resolve()
    name = _model_name(fmu)
    if name not in TRANSMISSION_MODEL_NAMES:
        found = "not a readable FMU" if name is None else f"an FMU of model {name!r}"
        raise ScenarioError(f"transmission FMU {str(fmu)!r} is {found}; allowed: a transmission FMU "
                            f"(model {' or '.join(TRANSMISSION_MODEL_NAMES)}, built by build_fmu.py)")
    is_transmission = [_model_name(ref.path) in TRANSMISSION_MODEL_NAMES for ref in scenario.fmus]
    refs = tuple(replace(ref, path=fmu) if hit else ref for ref, hit in zip(scenario.fmus, is_transmission))
    if scenario.kind == "system" and not any(is_transmission):
        raise ScenarioError(f"{scenario.path}: no [[system.fmus]] entry is a transmission FMU "
                            f"(model {' or '.join(TRANSMISSION_MODEL_NAMES)}), so there is none to replace")
    return replace(scenario, fmu_path=fmu, fmus=refs)


def _check_study_values(where: str, study: dict[str, Any], params: Parameters) -> None:
    name = study["parameter"]
    for i, value in enumerate(study["values"]):
        try:
            params.replace(**{name: value})
        except (ValueError, TypeError) as exc:
            raise ScenarioError(f"{where}: [study].values[{i}] = {value!r}: {exc}") from None
