"""A fixed-step co-simulation master over fmpy: FMUs connected by variable name, Gauss-Seidel or Jacobi.

Communication points come from an integer step counter (t = k h). Jacobi
steps every FMU with the inputs of the previous point; Gauss-Seidel steps the
FMUs in the order the scenario lists them, each with the newest outputs of
those already stepped. Events set variables at given times (for example a
collective step or an engine power loss). Any FMU given by path and variable
names connects the same way; nothing in the scenario is executed.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .fmu import FmuCallError, FmuInstance, steps_covering, steps_within
from .report import RunReport
from .scenario import FmuRef, ScenarioError

if TYPE_CHECKING:
    from .scenario import Scenario

__all__ = ["Connection", "SystemRun", "run_system", "simulate_system"]


@dataclass(frozen=True)
class Connection:
    """Output ``src_fmu.src_var`` feeds input ``dst_fmu.dst_var``."""

    src_fmu: str
    src_var: str
    dst_fmu: str
    dst_var: str

    @classmethod
    def parse(cls, table: dict[str, str]) -> Connection:
        a, b = table["from"].split(".", 1)
        c, d = table["to"].split(".", 1)
        return cls(a, b, c, d)


@dataclass
class SystemRun:
    """Recorded outputs: column name 'fmu.var' -> values, plus 'time_s'."""

    columns: dict[str, list[float]]

    def to_dataframe(self):
        import pandas as pd

        return pd.DataFrame(self.columns)


def _check_variables(instances: dict[str, FmuInstance], refs: list[tuple[str, str]], where: str) -> None:
    for fmu, var in refs:
        if var not in instances[fmu].variables:
            allowed = ", ".join(sorted(instances[fmu].variables))
            raise ValueError(f"{where}: {fmu}.{var} does not exist; {fmu} has: {allowed}")


def simulate_system(scenario: Scenario, *, progress: bool = False) -> SystemRun:
    """Run the scenario's [system] and return the recorded outputs."""
    from tqdm import tqdm

    spec = scenario.section("system")
    connections = [Connection.parse(c) for c in spec["connections"]]
    events = sorted(spec["events"], key=lambda e: e["time"])
    outputs = [tuple(o.split(".", 1)) for o in spec["outputs"]]
    h = float(spec["step_s"])
    n_steps = steps_within(spec["stop_s"], h)
    order = [ref.name for ref in scenario.fmus]
    instances: dict[str, FmuInstance] = {}
    try:
        for ref in scenario.fmus:  # logging on: an FMU that rejects its start values says why
            instances[ref.name] = FmuInstance(ref.path, ref.name, logging_on=True)
        where = str(scenario.path)
        _check_variables(instances, [(c.src_fmu, c.src_var) for c in connections]
                         + [(c.dst_fmu, c.dst_var) for c in connections] + outputs, where)
        _check_variables(instances, [tuple(k.split(".", 1)) for e in events for k in e["set"]], where)
        for ref in scenario.fmus:
            _initialize(instances, ref, where)
        columns: dict[str, list[float]] = {"time_s": []}
        columns.update({f"{f}.{v}": [] for f, v in outputs})
        inbound = {name: [c for c in connections if c.dst_fmu == name] for name in order}
        pending = list(events)

        def exchange(targets: list[str]) -> None:
            for name in targets:
                conns = inbound[name]
                if conns:
                    values = {c.dst_var: _value(instances[c.src_fmu], c.src_var) for c in conns}
                    instances[name].set(values)

        def record(t: float) -> None:
            columns["time_s"].append(t)
            for f, v in outputs:
                columns[f"{f}.{v}"].append(float(_value(instances[f], v)))

        exchange(order)
        record(0.0)
        bar = tqdm(total=n_steps, desc=f"system {scenario.path.stem}", disable=not progress, unit="step",
                   mininterval=0.5)
        for k in range(n_steps):
            while pending and steps_covering(pending[0]["time"], h) <= k:  # events at or before t = k h
                for key, value in pending.pop(0)["set"].items():
                    f, v = key.split(".", 1)
                    instances[f].set({v: value})
            if spec["master"] == "jacobi":
                snapshot = {(c.src_fmu, c.src_var): _value(instances[c.src_fmu], c.src_var) for c in connections}
                for name in order:
                    vals = {c.dst_var: snapshot[(c.src_fmu, c.src_var)] for c in inbound[name]}
                    if vals:
                        instances[name].set(vals)
                for name in order:
                    instances[name].step(h)
            else:
                for name in order:
                    exchange([name])
                    instances[name].step(h)
            if (k + 1) % spec["output_every"] == 0 or k + 1 == n_steps:
                record((k + 1) * h)
            bar.update(1)
        bar.close()
        return SystemRun(columns)
    finally:
        for inst in instances.values():
            inst.close()


_RAISED = re.compile(r"\w+Error\(['\"](.*)['\"]\)")


def _initialize(instances: dict[str, FmuInstance], ref: FmuRef, where: str) -> None:
    """Initialize with the scenario's start values; a rejection is a scenario error naming the FMU and the reason.

    fmpy's logger proxy hands every instance's messages to the logger registered last, so the reason is looked
    for in the logs of all instances (they are empty until an FMU reports an error).
    """
    try:
        instances[ref.name].initialize(dict(ref.parameters))
    except FmuCallError as exc:
        messages = [text for inst in instances.values() for _, text in inst.log]
        reason = messages[0] if messages else str(exc)
        raised = _RAISED.search(reason)  # the slave's own message inside the export library's report
        reason = raised.group(1) if raised else reason
        raise ScenarioError(f"{where}: [[system.fmus]] {ref.name} ({ref.path.name}) rejected its parameters: "
                            f"{reason}") from None


def _value(instance: FmuInstance, name: str) -> Any:
    return instance.get([name])[name]


def run_system(scenario: Scenario, out: Path, report: RunReport, *, progress: bool = True) -> None:
    """Simulate; then write system.csv, the time-history figure and the system as SSP (system.ssp) into out.

    Nothing is written when the simulation fails. The SSP file (FMUs, start values, connections, step) runs in
    other masters, e.g. libcosimpy (:func:`twospeed.cosim.ssp.run_ssp_libcosim`).
    """
    from . import figures
    from .ssp import export_ssp

    run = simulate_system(scenario, progress=progress)
    df = run.to_dataframe()
    out.mkdir(parents=True, exist_ok=True)
    report.tables["ssp"] = export_ssp(scenario, out / "system.ssp")
    path = out / "system.csv"
    df.to_csv(path, index=False, float_format="%.12g")
    report.tables["system"] = path
    report.figures.append(figures.system_figure(scenario, df, out / "system.png"))
