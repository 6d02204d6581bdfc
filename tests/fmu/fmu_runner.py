"""Scenarios that load the TwoSpeedTransmission FMU with fmpy (or libcosimpy), one per process.

Run as ``python fmu_runner.py <scenario> <json-args>``; the last stdout line is
the scenario's JSON result. The tests start a fresh process per scenario so
that each process's exit code shows whether unloading the FMU is clean (the
process exits normally, never through os._exit); FMUs of different builds in
one process are host_runner.py's subject.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path
from typing import Any

from fmpy import read_model_description

from twospeed.core.fmu_variables import REAL_OUTPUTS
from twospeed.cosim.fmu import FmuInstance, fmi_status

#: every Real output (twospeed.core.fmu_variables declares them)
REALS = tuple(o.name for o in REAL_OUTPUTS)


def _open(a: dict, name: str = "instance", *, logging_on: bool = True) -> FmuInstance:
    """An instance of the session's FMU from its extracted folder, debug logging on."""
    return FmuInstance(a["fmu"], name, unzip_dir=Path(a["unzip"]), logging_on=logging_on)


# ---- scenarios ------------------------------------------------------------------------------

def constant_speed(a: dict) -> dict:
    """Balanced torques at speed omega_1: transient, then record windows of one or many mesh periods."""
    f = _open(a)
    f.initialize({"omega_1_start_rad_s": a["omega_1"]})
    period = 2.0 * math.pi / (a["teeth_1"] * a["omega_1"])
    for _ in range(a["transient_periods"] // a["chunk_periods"]):
        f.step(a["chunk_periods"] * period)
    coarse_state = f.get_state()
    f.step(a["record_periods"] * period)
    coarse = f.outputs()
    f.set_state(coarse_state)
    fine = []
    for _ in range(a["record_periods"]):
        f.step(period)
        fine.append(f.outputs())
    f.free_state(coarse_state)
    f.close()
    return {"coarse": coarse, "fine": fine}


def speed_ramp(a: dict) -> dict:
    """Run-up or run-down: constant torque imbalance; windows of a["step"] seconds."""
    f = _open(a)
    f.initialize({"omega_1_start_rad_s": a["omega_1"], "torque_drive_Nm": a["torque_drive"],
                  "torque_load_Nm": a["torque_load"]})
    rows = [f.outputs()]
    for _ in range(a["steps"]):
        f.step(a["step"])
        rows.append(f.outputs())
    f.close()
    return {"rows": [{k: r[k] for k in ("omega_rigid_rad_s", "omega_1_rad_s", "theta_1_rad", "mesh_force_12_max_N",
                                        "mesh_frequency_12_rad_s", "contact_loss_fraction_12")} for r in rows]}


def state_and_reset(a: dict) -> dict:
    """get/set, serialize/deserialize (into a second instance) and reset: each continued run vs the original."""
    h = a["step"]
    n = a["steps"]

    def run(f: FmuInstance, count: int) -> list[dict]:
        out = []
        for _ in range(count):
            f.step(h)
            out.append(f.outputs())
        return out

    f = _open(a, "first")
    f.initialize({"torque_drive_Nm": a["torque_drive"]})
    start = run(f, n)
    t_mid = f.time
    state = f.get_state()
    blob = f.serialize()
    original = run(f, n)
    f.set_state(state)
    restored = run(f, n)
    f.free_state(state)
    # reset returns to the start (parameters back to their start values too)
    f.reset()
    f.initialize({"torque_drive_Nm": a["torque_drive"]})
    after_reset = run(f, n)
    g = _open(a, "second")
    g.initialize()
    g.deserialize(blob, t_mid)
    deserialized = run(g, n)
    g.close()
    f.close()
    return {"start": start, "original": original, "restored": restored, "after_reset": after_reset,
            "deserialized": deserialized, "serialized_bytes": len(blob)}


def two_instances(a: dict) -> dict:
    """Two instances with different torques stepped alternately, then each alone in a new instance."""
    h, n = a["step"], a["steps"]
    fa = _open(a, "a")
    fb = _open(a, "b")
    fa.initialize({"torque_drive_Nm": a["torque_a"]})
    fb.initialize({"torque_drive_Nm": a["torque_b"], "module_m": a["module_b"]})
    inter_a, inter_b = [], []
    for _ in range(n):
        fa.step(h)
        fb.step(h)
        inter_a.append(fa.outputs())
        inter_b.append(fb.outputs())
    fa.close()
    fb.close()
    solo = {}
    for key, kwargs in (("a", {"torque_drive_Nm": a["torque_a"]}),
                        ("b", {"torque_drive_Nm": a["torque_b"], "module_m": a["module_b"]})):
        f = _open(a, f"solo-{key}")
        f.initialize(kwargs)
        rows = []
        for _ in range(n):
            f.step(h)
            rows.append(f.outputs())
        f.close()
        solo[key] = rows
    return {"inter_a": inter_a, "inter_b": inter_b, "solo_a": solo["a"], "solo_b": solo["b"]}


def bad_input(a: dict) -> dict:
    """Each bad input in turn, in one instance that must survive them all."""
    f = _open(a, logging_on=a.get("logging_on", True))
    torque_drive_vr, module_vr = f.value_references(["torque_drive_Nm", "module_m"])
    result: dict[str, Any] = {}

    def logged_since(mark: int) -> list[str]:
        return [msg for _, msg in f.log[mark:]]

    # out-of-range parameter: refused when set (fmi2Error, the value is not taken); initialization then succeeds
    mark = len(f.log)
    f.slave.setupExperiment(startTime=0.0)
    f.slave.enterInitializationMode()
    result["bad_parameter"] = {"status": fmi_status(f.slave.setReal, [module_vr], [-0.001]),
                               "log": logged_since(mark)}
    result["bad_parameter_not_taken"] = f.get(["module_m"])["module_m"]
    result["bad_parameter_then_init"] = fmi_status(f.slave.exitInitializationMode)
    f.slave.reset()
    # a cross-field check (undercut) fails at exitInitializationMode: fmi2Error, then reset and a good start
    mark = len(f.log)
    f.slave.setupExperiment(startTime=0.0)
    f.slave.enterInitializationMode()
    f.set({"teeth_1": 10})
    result["undercut"] = {"status": fmi_status(f.slave.exitInitializationMode), "log": logged_since(mark)}
    f.reset()
    f.initialize()
    f.step(1e-4)
    result["after_reset_ok"] = True
    # NaN / inf torques
    for key, value in (("nan_torque", math.nan), ("inf_torque", math.inf)):
        mark = len(f.log)
        status = fmi_status(f.slave.setReal, [torque_drive_vr], [value])
        result[key] = {"status": status, "log": logged_since(mark)}
    f.step(1e-4)  # the torque was not taken: still finite and stepping
    # bad step sizes and communication points: fmi2Error puts the instance in the Error state (FMI 2.0);
    # restoring a state saved before brings it back
    saved = f.get_state()
    for key, (t, h) in {"zero_step": (f.time, 0.0), "negative_step": (f.time, -1e-4),
                        "nan_step": (f.time, math.nan), "wrong_point": (f.time + 1e-3, 1e-4),
                        "past_point": (f.time - 1e-4, 1e-4)}.items():
        mark = len(f.log)
        result[key] = {"status": fmi_status(f.slave.doStep, t, h), "log": logged_since(mark)}
        f.set_state(saved)
    f.free_state(saved)
    f.step(1e-4)
    result["after_bad_steps_ok"] = f.get(["omega_1_rad_s"])["omega_1_rad_s"]
    # fixed parameter after initialization
    mark = len(f.log)
    result["fixed_parameter"] = {"status": fmi_status(f.slave.setReal, [module_vr], [0.004]),
                                 "log": logged_since(mark)}
    # blow-up: a fixed internal step far beyond RK4's stability limit; fmi2Discard, retry from a saved state
    f.reset()
    f.initialize({"internal_step_s": 1e-3})
    saved = f.get_state()
    before = f.outputs()
    mark = len(f.log)
    result["blow_up"] = {"status": fmi_status(f.slave.doStep, f.time, 1e-2), "log": logged_since(mark),
                         "log_status": [status for status, _ in f.log[mark:]]}
    after = f.outputs()
    result["blow_up_outputs_finite"] = all(math.isfinite(v) for k, v in after.items() if isinstance(v, float))
    result["blow_up_outputs_unchanged"] = before == after
    f.set_state(saved)
    f.free_state(saved)
    f.step(1e-3)
    result["after_blow_up_ok"] = math.isfinite(f.get(["omega_1_rad_s"])["omega_1_rad_s"])
    f.close()
    return result


def smoke(a: dict) -> dict:
    """Load, initialize, a few steps, free: the unit of the repeated exit-code check."""
    f = _open(a)
    f.initialize()
    for _ in range(a.get("steps", 5)):
        f.step(1e-3)
    out = f.get(["omega_1_rad_s", "mesh_force_12_max_N"])
    f.close()
    return out


def cosim_libcosimpy(a: dict) -> dict:
    """The same fixed-step run under libcosimpy's master (it extracts the FMU itself)."""
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimObserver import CosimObserver
    from libcosimpy.CosimSlave import CosimLocalSlave

    step_ns = int(round(a["step"] * 1e9))
    execution = CosimExecution.from_step_size(step_size=step_ns)
    slave = CosimLocalSlave(fmu_path=a["fmu"], instance_name="gearbox")
    index = execution.add_local_slave(local_slave=slave)
    md = read_model_description(a["fmu"])
    vr = {v.name: v.valueReference for v in md.modelVariables}
    execution.real_initial_value(index, vr["torque_drive_Nm"], a["torque_drive"])
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer=observer)
    rows = []
    names = list(REALS)
    for _ in range(a["steps"]):
        ok = execution.step()
        if not ok:
            raise RuntimeError("libcosim step failed")
        values = observer.last_real_values(slave_index=index, variable_references=[vr[n] for n in names])
        rows.append(dict(zip(names, values)))
    del CosimVariableType
    return {"rows": rows}


def cosim_fmpy(a: dict) -> dict:
    """The reference for cosim_libcosimpy: the same run stepped by fmpy."""
    f = _open(a)
    f.initialize({"torque_drive_Nm": a["torque_drive"]})
    rows = []
    for _ in range(a["steps"]):
        f.step(a["step"])
        rows.append(f.get(REALS))
    f.close()
    return {"rows": rows}


SCENARIOS = {fn.__name__: fn for fn in (constant_speed, speed_ramp, state_and_reset, two_instances, bad_input, smoke,
                                        cosim_libcosimpy, cosim_fmpy)}


def main() -> int:
    result = SCENARIOS[sys.argv[1]](json.loads(sys.argv[2]))
    sys.stdout.write("\n" + json.dumps(result) + "\n")
    sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
