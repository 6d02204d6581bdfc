"""The three FMUs under FMI 2.0 call sequences and values an audit tries: refused cleanly, never a crash.

Every case runs conformance_host.py (the real fmpy) in a fresh process with a
time limit; the process must exit with code 0. Common to every call
(conformance_host.run_calls): a refused call (fmi2Discard, fmi2Error, NULL instance)
logs at least one message, and every message carries one of the FMU's declared
LogCategories and the status it is filed under.
"""

from __future__ import annotations

import math
import os
import shutil
import stat
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from conformance_host import (
    DISCARD,
    ERROR,
    FMUS,
    INT_MAX,
    NULL,
    OK,
    messages,
    model_description,
    model_description_of_unzip,
)
from conformance_host import run_calls as _run

HERE = Path(__file__).resolve().parent

START = [["instantiate"], ["setupExperiment", 0.0], ["enterInitializationMode"]]
INIT = [*START, ["exitInitializationMode"]]


# ---- 1. fmi2Instantiate never crashes ----------------------------------------------------------

def _uri_forms(folder: Path) -> dict[str, str]:
    resources = str(folder / "resources")
    from urllib.parse import quote

    encoded = quote(resources)
    return {"file:/": f"file:{encoded}", "file:///": f"file://{encoded}", "file://localhost/": f"file://localhost{encoded}",
            "trailing slash": f"file://{encoded}/", "every byte escaped": "file://" + "".join(
                f"%{b:02X}" if b != ord("/") else "/" for b in resources.encode())}


def test_instantiate_accepts_every_local_file_uri_form(unzipped):
    engine = unzipped["TurboshaftEngine"]
    forms = _uri_forms(engine)
    calls = []
    for uri in forms.values():
        calls += [["instantiate", {"uri": uri}], ["setupExperiment", 0.0], ["enterInitializationMode"],
                  ["exitInitializationMode"], ["doStep", 0.0, 0.01]]
    records = _run(engine, calls)
    assert [r["status"] for r in records] == [OK] * len(calls), [r for r in records if r["status"]]


@pytest.mark.parametrize("case", ["empty", "relative", "http", "other host", "bad escape", "escaped NUL",
                                  "missing folder", "folder without slave", "GUID mismatch", "model exchange"])
def test_instantiate_refuses_with_null_and_one_message(unzipped, tmp_path, case):
    engine = unzipped["TurboshaftEngine"]
    resources = (engine / "resources").as_uri()
    empty = tmp_path / "empty"
    empty.mkdir()
    kwargs = {
        "empty": {"uri": ""}, "relative": {"uri": "file:resources"}, "http": {"uri": "http://example.org/r"},
        "other host": {"uri": resources.replace("file://", "file://elsewhere")},
        "bad escape": {"uri": resources + "%zz"}, "escaped NUL": {"uri": resources + "%00"},
        "missing folder": {"uri": (tmp_path / "nope").as_uri()}, "folder without slave": {"uri": empty.as_uri()},
        "GUID mismatch": {"guid": "{00000000-0000-0000-0000-000000000000}"}, "model exchange": {"kind": 0},
    }[case]
    r = _run(engine, [["instantiate", kwargs]])[0]
    assert r["status"] == NULL and len(r["log"]) == 1 and r["log"][0][0] == ERROR, r
    assert messages(r).startswith("fmi2Instantiate: ")


def test_instantiate_refuses_a_slave_whose_package_is_missing(unzipped, tmp_path):
    folder = tmp_path / "broken"
    shutil.copytree(unzipped["TurboshaftEngine"], folder)
    slave = folder / "resources" / ((folder / "resources" / "slavemodule.txt").read_text().strip() + ".py")
    slave.write_text(slave.read_text() + "\nimport twospeed_no_such_package  # noqa\n")  # after the __future__ import
    r = _run(folder, [["instantiate"]])[0]
    assert r["status"] == NULL and len(r["log"]) == 1 and "twospeed_no_such_package" in messages(r), r


@pytest.mark.parametrize("folder_name", ["with space", "José", "a#b", "50%", "Ünïcödé 50% #1"])
def test_fmpy_extracts_into_odd_folder_names_and_runs(fmu_dist, tmp_path, folder_name):
    from fmpy import extract

    folder = Path(extract(str(fmu_dist / "MainRotor.fmu"), str(tmp_path / folder_name)))
    records = _run(folder, [*INIT, ["doStep", 0.0, 0.01], ["getReal", "omega_rotor_rad_s"]])
    assert [r["status"] for r in records] == [OK] * len(records)
    assert math.isfinite(records[-1]["value"])


# ---- 2. the state machine ------------------------------------------------------------------------

ILLEGAL_SEQUENCES = {
    "doStep after terminate": [*INIT, ["terminate"], ["doStep", 0.0, 0.01]],
    "setReal after terminate": [*INIT, ["terminate"], ["setReal", "omega_rad_s", 80.0]],
    "enterInitializationMode after terminate": [*INIT, ["terminate"], ["enterInitializationMode"]],
    "exitInitializationMode without enter": [["instantiate"], ["setupExperiment", 0.0], ["exitInitializationMode"]],
    "enterInitializationMode twice": [*START, ["enterInitializationMode"]],
    "exitInitializationMode twice": [*INIT, ["exitInitializationMode"]],
    "setupExperiment in step mode": [*INIT, ["setupExperiment", 5.0]],
    "enterInitializationMode without setupExperiment": [["instantiate"], ["enterInitializationMode"]],
    "doStep before initialization": [["instantiate"], ["setupExperiment", 0.0], ["doStep", 0.0, 0.01]],
    "doStep in the error state": [*INIT, ["doStep", 1.0, 0.01], ["doStep", 0.0, 0.01]],
    "getReal before initialization mode": [["instantiate"], ["getReal", "torque_Nm"]],
    "cancelStep (never pending)": [*INIT, ["cancelStep"]],
    "setReal on an output": [*INIT, ["setReal", "torque_Nm", 123.0]],
    "fixed parameter after initialization": [*INIT, ["setReal", "gain_p_Nms_per_rad", 100.0]],
    "unknown value reference": [*START, ["setReal", 1066, 1.0]],
    "wrong type for a value reference": [*START, ["setInteger", "torque_Nm", 1]],
}


@pytest.mark.parametrize("case", list(ILLEGAL_SEQUENCES))
def test_illegal_call_is_an_error_naming_it_and_the_instance_recovers(unzipped, case):
    engine = unzipped["TurboshaftEngine"]
    calls = ILLEGAL_SEQUENCES[case]
    recovery = [["reset"], *INIT[1:], ["doStep", 0.0, 0.01], ["getReal", "torque_Nm"]]
    records = _run(engine, calls + recovery)
    *prefix, refused = records[:len(calls)]
    into_error_state = 1 if case == "doStep in the error state" else 0  # a doStep at a wrong time: fmi2Error
    assert [r["status"] for r in prefix] == [OK] * (len(prefix) - into_error_state) + [ERROR] * into_error_state
    assert refused["status"] == ERROR, refused
    text = messages(refused)
    function = "fmi2" + refused["call"][0][0].upper() + refused["call"][0][1:]
    assert text.startswith(function), text
    assert len(refused["log"]) == 1, refused
    assert [r["status"] for r in records[len(calls):]] == [OK] * len(recovery), records[len(calls):]
    assert math.isfinite(records[-1]["value"])


def test_setup_experiment_in_step_mode_leaves_the_expected_time(unzipped):
    records = _run(unzipped["TurboshaftEngine"], [*INIT, ["setupExperiment", 5.0], ["doStep", 0.0, 0.01]])
    assert records[-2]["status"] == ERROR and records[-1]["status"] == OK


@pytest.mark.parametrize("kind,name,value", [("Real", "mesh_force_12_N", 123.0), ("Integer", "internal_steps", 7),
                                             ("Boolean", "clutch_engaged", False)])
def test_outputs_cannot_be_set_in_any_state(unzipped, kind, name, value):
    setter = [f"set{kind}", name, value]
    records = _run(unzipped["TwoSpeedTransmission"], [["instantiate"], setter, ["setupExperiment", 0.0],
                                                       ["enterInitializationMode"], setter,
                                                       ["exitInitializationMode"], setter, [f"get{kind}", name]])
    refused = [r for r in records if r["call"] == setter]
    assert [r["status"] for r in refused] == [ERROR] * 3
    assert all(f"{name} (value reference" in messages(r) and "output" in messages(r) for r in refused)
    assert records[-1]["value"] != value or kind == "Boolean"


# ---- 3. bounded, meaningful values ------------------------------------------------------------

@pytest.mark.parametrize("name", FMUS)
def test_every_parameter_and_input_has_min_max_holding_its_start(fmu_dist, name):
    root = model_description(fmu_dist / f"{name}.fmu")
    ranged = 0
    for sv in root.iter("ScalarVariable"):
        typed = next(iter(sv))
        if sv.get("causality") not in ("parameter", "input") or typed.tag not in ("Real", "Integer"):
            continue
        low, high, start = (float(typed.get(k, "nan")) for k in ("min", "max", "start"))
        assert low <= start <= high, (sv.get("name"), low, start, high)
        assert math.isfinite(low) and math.isfinite(high)
        if typed.tag == "Integer":
            assert -INT_MAX <= low and high <= INT_MAX
        ranged += 1
    assert ranged >= 3


def _bad_values(low: float, high: float, integer: bool) -> list[float]:
    above = high + max(1.0, abs(high)) if integer else high * 10 + 1.0
    below = low - max(1.0, abs(low)) if integer else low - (abs(low) * 10 + 1.0)
    values = [above, below] if not integer else [min(above, INT_MAX), max(below, -INT_MAX)]
    return values + ([] if integer else [math.nan, math.inf, -math.inf, 1e300])


@pytest.mark.parametrize("name", FMUS)
def test_out_of_range_and_non_finite_values_are_refused_and_not_taken(unzipped, name):
    root = model_description_of_unzip(unzipped[name])
    calls, expected = list(START), []
    for sv in root.iter("ScalarVariable"):
        typed = next(iter(sv))
        if sv.get("causality") not in ("parameter", "input") or typed.get("min") is None:
            continue
        integer = typed.tag == "Integer"
        for value in _bad_values(float(typed.get("min")), float(typed.get("max")), integer):
            calls.append([f"set{typed.tag}", sv.get("name"), int(value) if integer else value])
            expected.append(sv.get("name"))
        calls.append([f"get{typed.tag}", sv.get("name")])
        expected.append((sv.get("name"), float(typed.get("start"))))
    assert len(expected) > 10, "no ranged parameter or input"
    records = _run(unzipped[name], calls)[len(START):]
    for r, what in zip(records, expected):
        if isinstance(what, tuple):
            assert r["status"] == OK and r["value"] == pytest.approx(what[1], rel=1e-15), (r, what)
        else:
            assert r["status"] == ERROR and what in messages(r) and "allowed" in messages(r) or (
                r["status"] == ERROR and "finite" in messages(r)), r


AUDIT_VALUES = {  # the audit's values that hung the host or gave absurd results with fmi2OK
    "module_m": 5e9, "face_width_m": 3e10, "shaft_length_1_m": 1.5e11, "omega_1_start_rad_s": 1e14,
    "stiffness_factor": 0.8e12, "clutch_stiffness_Nm_per_rad": 2e17, "clutch_exponent_a": 1e12,
    "shear_modulus_Pa": 7.93e22, "teeth_1": INT_MAX,
}


def test_audit_values_of_the_transmission_are_refused_at_once(unzipped):
    """Each value is refused by its setter (fmi2Error naming it) and never taken: the variable keeps its start
    value and the initialization that follows runs on the defaults."""
    unzip = unzipped["TwoSpeedTransmission"]
    starts = {sv.get("name"): float(next(iter(sv)).get("start"))
              for sv in model_description_of_unzip(unzip).iter("ScalarVariable") if sv.get("name") in AUDIT_VALUES}
    calls = [*START]
    for name, value in AUDIT_VALUES.items():
        kind = "Integer" if name == "teeth_1" else "Real"
        calls += [[f"set{kind}", name, value], [f"get{kind}", name]]
    records = _run(unzip, [*calls, ["exitInitializationMode"]])[len(START):]
    for refused, kept in zip(records[:-1:2], records[1:-1:2]):
        name = refused["call"][1]
        assert refused["status"] == ERROR and name in messages(refused), refused
        assert kept["status"] == OK and kept["value"] == starts[name], (kept, starts[name])
    assert records[-1]["status"] == OK, records[-1]


def test_companions_refuse_the_audit_values(unzipped):
    engine = _run(unzipped["TurboshaftEngine"], [*INIT, ["setReal", "omega_rad_s", 1e300],
                                                 ["doStep", 0.0, 0.01], ["getReal", "torque_Nm"]])
    assert engine[-3]["status"] == ERROR and engine[-2]["status"] == OK
    assert abs(engine[-1]["value"]) <= 1600.0 + 2.0 * 85.0  # torque limit + drag at the start speed
    rotor = _run(unzipped["MainRotor"], [*START, ["setReal", "omega_start_rad_s", math.nan],
                                         ["setInteger", "substeps", INT_MAX], ["exitInitializationMode"],
                                         ["setReal", "omega_in_rad_s", 1e300], ["doStep", 0.0, 0.01],
                                         ["setReal", "omega_in_rad_s", 60.0], ["doStep", 0.01, 0.01], ["outputs"]])
    assert [r["status"] for r in rotor[len(START):]] == [ERROR, ERROR, OK, ERROR, OK, OK, OK, OK]
    assert all(math.isfinite(v) for v in rotor[-1]["value"].values())


def test_rotor_refuses_a_step_its_rk4_cannot_take(unzipped):
    """Found by the property test: a 1e6 s step in 10 sub-steps gave non-finite outputs with fmi2OK."""
    r = _run(unzipped["MainRotor"], [*INIT, ["outputs"], ["doStep", 0.0, 1e6], ["outputs"], ["reset"]])
    assert r[-3]["status"] == DISCARD and "substeps >= " in messages(r[-3]) and r[-3]["log"][0][0] == DISCARD
    assert r[-2]["value"] == r[-4]["value"]  # nothing changed


# ---- 3b and 4. the work budget, Discard, retry, reset and the status functions ----------------

def test_step_budget_refuses_up_front_and_status_follows_discard_retry_and_reset(unzipped):
    """A refused doStep takes no internal step: every output (internal_steps among them) is what
    the initialization left, before and after the refusal."""
    unzip = unzipped["TwoSpeedTransmission"]
    calls = [*START, ["setReal", "internal_step_s", 1e-12], ["exitInitializationMode"], ["getFMUstate"],
             ["outputs"], ["doStep", 0.0, 1e-3], ["outputs"],  # 1e9 internal steps: refused
             ["lastSuccessfulTime"], ["terminated"], ["doStep", 0.0, 1e-9],  # not in StepFailed
             ["setFMUstate", 0], ["doStep", 0.0, 1e-9],   # retry from the saved state: 1000 steps
             ["lastSuccessfulTime"], ["terminated"], ["getInteger", "internal_steps"],
             ["reset"], *START[1:], ["setInteger", "max_internal_steps", 10], ["exitInitializationMode"],
             ["lastSuccessfulTime"], ["outputs"], ["doStep", 0.0, 1e-3], ["outputs"], ["lastSuccessfulTime"]]
    r = _run(unzip, calls)[len(START) + 3:]
    before, refused, after = r[:3]
    assert refused["status"] == DISCARD
    assert refused["log"][0][0] == DISCARD and "1000000000 internal RK4 steps" in messages(refused)
    assert "max_internal_steps = 1000000" in messages(refused)
    assert before["value"]["internal_steps"] == 0 and after["value"] == before["value"]
    assert r[3]["value"] == 0.0 and r[4]["value"] is False
    assert r[5]["status"] == ERROR and "StepFailed" in messages(r[5])
    assert r[7]["status"] == OK
    assert r[8]["value"] == 1e-9 and r[9]["value"] is False
    assert r[10]["value"] == 1000
    last_time, before, refused, after, last_time_after = r[-5:]
    assert refused["status"] == DISCARD and "max_internal_steps = 10" in messages(refused)
    assert before["value"]["internal_steps"] == 0 and after["value"] == before["value"]
    assert last_time["value"] == 0.0 and last_time_after["value"] == 0.0


def test_no_integer_output_can_overflow(fmu_dist):
    """internal_steps <= max_internal_steps (refused above it) <= its declared max < 2^31."""
    root = model_description(fmu_dist / "TwoSpeedTransmission.fmu")
    budget = next(sv for sv in root.iter("ScalarVariable") if sv.get("name") == "max_internal_steps")
    assert int(next(iter(budget)).get("max")) < INT_MAX
    integer_outputs = [sv.get("name") for sv in root.iter("ScalarVariable")
                       if sv.get("causality") == "output" and next(iter(sv)).tag == "Integer"]
    assert integer_outputs == ["internal_steps"]


# ---- 5. initial values ------------------------------------------------------------------------

@pytest.mark.parametrize("name", FMUS)
def test_outputs_are_calculated_and_listed_in_initial_unknowns(fmu_dist, name):
    root = model_description(fmu_dist / f"{name}.fmu")
    variables = list(root.iter("ScalarVariable"))
    outputs = {i for i, sv in enumerate(variables, start=1) if sv.get("causality") == "output"}
    assert outputs and all(variables[i - 1].get("initial") == "calculated" for i in outputs)
    assert all(next(iter(variables[i - 1])).get("start") is None for i in outputs)
    listed = {int(u.get("index")) for u in root.find("ModelStructure/InitialUnknowns")}
    assert listed == outputs


def test_calculated_outputs_follow_the_start_parameters(unzipped):
    r = _run(unzipped["TwoSpeedTransmission"], [*START, ["setReal", "omega_1_start_rad_s", 120.0],
                                                ["exitInitializationMode"], ["getReal", "omega_1_rad_s"]])
    assert r[-1]["value"] == pytest.approx(120.0, rel=1e-12)  # rigid rotation at the start speed


# ---- 6. logging -------------------------------------------------------------------------------

@pytest.mark.parametrize("name", FMUS)
def test_log_categories_are_declared(fmu_dist, name):
    declared = {c.get("name") for c in model_description(fmu_dist / f"{name}.fmu").iter("Category")}
    assert declared == {"logStatusWarning", "logStatusDiscard", "logStatusError", "logStatusFatal", "logEvents",
                        "logAll"}


def test_bad_value_reference_and_bad_state_blob_are_named(unzipped):
    for name in FMUS:
        in_init_mode = "02"  # the call-state byte of InitializationMode (CallState.hpp), then a JSON state
        r = _run(unzipped[name], [*START, ["getReal", 1066], ["deSerializeBytes", in_init_mode + b"{}".hex()],
                                  ["setFMUstate", 0], ["deSerializeBytes", "ff00"]])
        assert "value reference 1066 is not a Real variable" in messages(r[-4])
        assert r[-3]["status"] == OK and r[-2]["status"] == ERROR, r
        assert f"is not an FMU state of {name}" in messages(r[-2]) and "lacks" in messages(r[-2])
        assert r[-1]["status"] == ERROR and "not a serialized state of this FMU" in messages(r[-1])


# ---- 7. packaging -----------------------------------------------------------------------------

@pytest.mark.parametrize("name", FMUS)
def test_only_our_linux64_binary_and_mode_0644(fmu_dist, name):
    fmu = fmu_dist / f"{name}.fmu"
    assert stat.S_IMODE(os.stat(fmu).st_mode) == 0o644
    with zipfile.ZipFile(fmu) as zf:
        binaries = [n for n in zf.namelist() if n.startswith("binaries/") and not n.endswith("/")]
    # the bootstrap (buildtools/fmu_bootstrap.c) and the export library it loads, beside it
    assert sorted(binaries) == [f"binaries/linux64/{name}.so", f"binaries/linux64/{name}_pythonfmu.so"]


@pytest.mark.parametrize("name", FMUS)
def test_fmpy_validate_and_fmutool_check_are_clean(fmu_dist, name):
    from fmpy.validation import validate_fmu

    fmu = fmu_dist / f"{name}.fmu"
    assert validate_fmu(str(fmu)) == []
    proc = subprocess.run([str(Path(sys.executable).with_name("fmutool")), "-check", "-input", str(fmu)],
                          capture_output=True, text=True, timeout=120)
    text = proc.stdout + proc.stderr
    assert proc.returncode == 0 and "ERROR" not in text and "No semantic error" in text, text


@pytest.mark.parametrize("name", FMUS)
def test_readme_variable_tables_match_the_build(fmu_dist, name):
    from twospeed.cosim import fmu_build as build

    readme = (HERE.parents[1] / "fmu_src" / "README.md").read_text()
    assert f"### {name}\n\n{build.variables_table(fmu_dist / f'{name}.fmu')}" in readme
