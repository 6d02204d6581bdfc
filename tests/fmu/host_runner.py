"""Host patterns in one process: FMUs of any kind, build and order, threads, and the host's own global state.

Run as ``python host_runner.py <scenario> <json-args>``; the last stdout line is the scenario's JSON result.
Each scenario loads several FMUs into its one process the way users do (fmpy's ``simulate_fmu``, which
extracts every run to a fresh folder and deletes it afterwards; libcosim executions, which do the same;
worker threads), so the FMUs must each run their own build's code; the tests compare every result with the
same FMU run alone in a fresh process, and check that the process exits with 0.
"""

from __future__ import annotations

import json
import logging
import signal
import sys
import tempfile
import textwrap
import threading
import warnings
from pathlib import Path
from typing import Any

from fmpy import read_model_description, simulate_fmu

#: the outputs recorded per model (modelIdentifier)
OUTPUTS: dict[str, tuple[str, ...]] = {
    "TwoSpeedTransmission": ("omega_1_rad_s", "mesh_force_12_max_N", "dte_12_rms_m", "clutch_windup_rad",
                             "internal_steps"),
    "TwoSpeedTransmission3": ("omega_1_rad_s", "mesh_force_12_max_N", "dte_12_rms_m", "clutch_windup_rad",
                              "internal_steps"),
    "TurboshaftEngine": ("torque_Nm", "speed_reference_rad_s"),
    "MainRotor": ("torque_mast_Nm", "omega_rotor_rad_s"),
}


def _model(path: str) -> str:
    return read_model_description(path).coSimulation.modelIdentifier


def _fmpy_run(path: str, a: dict) -> dict[str, list[float]]:
    """One simulate_fmu run (its own extraction folder, deleted when the run ends)."""
    names = OUTPUTS[_model(path)]
    result = simulate_fmu(path, stop_time=a["stop_time"], output_interval=a["step"], output=list(names))
    return {name: result[name].tolist() for name in names}


def fmpy_sequence(a: dict) -> dict:
    """simulate_fmu on each FMU of a["fmus"] in turn, in this one process."""
    return {"results": [_fmpy_run(path, a) for path in a["fmus"]]}


def _libcosim_run(path: str, a: dict, *, instances: int = 1, torques: list[float] | None = None) -> list[dict]:
    """One libcosim execution of ``instances`` instances of the FMU (libcosim steps them from its worker
    threads); returns each instance's rows of OUTPUTS (real-valued) after every step."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    md = read_model_description(path)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    reals = [n for n in OUTPUTS[md.coSimulation.modelIdentifier] if n != "internal_steps"]
    execution = CosimExecution.from_step_size(step_size=int(round(a["step"] * 1e9)))
    indices = []
    for k in range(instances):
        index = execution.add_local_slave(local_slave=CosimLocalSlave(fmu_path=path, instance_name=f"instance{k}"))
        if torques is not None:
            execution.real_initial_value(index, vr["torque_drive_Nm"], torques[k])
        indices.append(index)
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer=observer)
    rows: list[list[dict]] = [[] for _ in indices]
    for _ in range(a["steps"]):
        if not execution.step():
            raise RuntimeError(f"libcosim step failed ({path})")
        for k, index in enumerate(indices):
            values = observer.last_real_values(slave_index=index, variable_references=[vr[n] for n in reals])
            rows[k].append(dict(zip(reals, values)))
    del execution  # libcosim unloads the FMU and deletes its extraction folder
    return rows


def libcosim_sequence(a: dict) -> dict:
    """One libcosim execution per FMU of a["fmus"], one after the other, in this one process."""
    return {"results": [_libcosim_run(path, a)[0] for path in a["fmus"]]}


def libcosim_threads(a: dict) -> dict:
    """One transmission instance per entry of a["torques"] in one libcosim execution, stepped at once by
    libcosim's worker threads."""
    return {"rows": _libcosim_run(a["fmu"], a, instances=len(a["torques"]), torques=a["torques"])}


def _stepped_instance(a: dict, unzip: Path, name: str, torque: float, barrier: threading.Barrier | None) -> list:
    """A transmission instance through fmpy: initialized with a driving torque, stepped a["steps"] times."""
    from twospeed.cosim.fmu import FmuInstance

    fmu = FmuInstance(a["fmu"], name, unzip_dir=unzip)
    fmu.initialize({"torque_drive_Nm": torque})
    if barrier is not None:
        barrier.wait(timeout=60)
    rows = []
    for _ in range(a["steps"]):
        fmu.step(a["step"])
        rows.append(fmu.get(list(OUTPUTS["TwoSpeedTransmission"])))
    fmu.close()
    return rows


def fmpy_threads(a: dict) -> dict:
    """Two transmission instances stepped at the same time from two plain threads, then one after the other."""
    from fmpy import extract

    unzip = Path(extract(a["fmu"]))
    torques = a["torques"]
    sequential = [_stepped_instance(a, unzip, f"seq{k}", torque, None) for k, torque in enumerate(torques)]
    barrier = threading.Barrier(len(torques))
    concurrent: list[Any] = [None] * len(torques)
    errors: list[str] = []

    def work(k: int) -> None:
        try:
            concurrent[k] = _stepped_instance(a, unzip, f"thread{k}", torques[k], barrier)
        except Exception as exc:  # reported, not swallowed: the test names it
            errors.append(repr(exc))

    threads = [threading.Thread(target=work, args=(k,), daemon=True) for k in range(len(torques))]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join(timeout=a.get("timeout", 240))
    deadlocked = sum(thread.is_alive() for thread in threads)
    return {"sequential": sequential, "concurrent": concurrent, "errors": errors, "deadlocked": deadlocked}


_HOST_KERNEL = """
from numba import njit

@njit(cache=True)
def host_kernel(x):
    return 2.0 * x
"""


def _host_kernel(folder: Path, name: str):
    """A host module of ours with a cache=True numba function, compiled and called once."""
    (folder / f"{name}.py").write_text(textwrap.dedent(_HOST_KERNEL))
    sys.path.insert(0, str(folder))
    try:
        module = __import__(name)
    finally:
        sys.path.remove(str(folder))
    module.host_kernel(1.0)
    return module.host_kernel


def _snapshot() -> dict[str, Any]:
    """The process-wide state a guest must leave as it found it."""
    import numba.core.caching as caching
    import numba.core.config as config

    handlers = {name: list(logger.handlers) for name, logger in logging.Logger.manager.loggerDict.items()
                if getattr(logger, "handlers", None)}  # a new logger without handlers changes nothing
    catchable = [s for s in signal.valid_signals() if s not in (signal.SIGKILL, signal.SIGSTOP)]
    return {
        "sys.path": list(sys.path),
        "sys.modules": set(sys.modules),
        "warnings.filters": list(warnings.filters),
        "logging handlers": {"": list(logging.root.handlers), **handlers},
        "signals": {s: signal.getsignal(s) for s in catchable},
        "numba.config.CACHE_DIR": config.CACHE_DIR,
        "numba locators": list(caching.CacheImpl._locator_classes),
    }


def host_state(a: dict) -> dict:
    """A host with its own twospeed and its own cache=True numba function loads, runs and frees every FMU of
    a["fmus"]; reports what of its global state changed and where its numba functions cache."""
    import twospeed  # the host's own installation, not the FMUs' copies

    folder = Path(tempfile.mkdtemp(prefix="host-kernels-"))
    before_kernel = _host_kernel(folder, "host_kernels_before")
    before = _snapshot()
    results = [_fmpy_run(path, a) for path in a["fmus"]]
    after = _snapshot()
    after_kernel = _host_kernel(folder, "host_kernels_after")
    new_modules = sorted(after.pop("sys.modules") - before.pop("sys.modules"))
    changed = sorted(key for key in before if before[key] != after[key])
    return {
        "results": results,
        "changed": changed,
        "new_modules": new_modules,
        "host_cache_paths": [before_kernel._cache.cache_path, after_kernel._cache.cache_path],
        "host_folder": str(folder),
        "twospeed_file": twospeed.__file__,
        "twospeed_is_host": sys.modules["twospeed"] is twospeed,
    }


SCENARIOS = {f.__name__: f for f in (fmpy_sequence, libcosim_sequence, libcosim_threads, fmpy_threads, host_state)}

if __name__ == "__main__":
    result = SCENARIOS[sys.argv[1]](json.loads(sys.argv[2]))
    print(json.dumps(result, default=repr))
