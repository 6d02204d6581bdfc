"""The FMI 3.0 transmission FMU (TwoSpeedTransmission3.fmu) against fmpy and against the FMI 2.0 FMU.

Both FMUs run the same slave object (the FMI 3.0 export delegates every call
to the FMI 2.0 slave class) and the same compiled kernels, shipped in each
FMU from one compilation: the same machine code on the same float64 inputs in
the same order, so their outputs are expected to be bit-identical.
EQUAL_OUTPUTS allows 1e-12 relative (about 4500 ulp) only so that a host
whose CPU misses the shipped kernels, and compiles them again with other
instruction choices (FMA contraction changes last bits), does not fail on
rounding; anything that is not the same arithmetic (another step split, a
lost input, a changed parameter) shows up far above it.

Each scenario runs in a fresh process (fmi3_runner.py / fmu_runner.py) whose
exit code 0 is asserted: unloading the FMU is clean.
"""

from __future__ import annotations

import importlib.util
import json
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from twospeed import Parameters
from twospeed.core.fmu_variables import FMU_PARAMETERS, INPUTS, OUTPUTS, PAIR_ARRAYS

HERE = Path(__file__).resolve().parent
REPO_ROOT = HERE.parents[1]
RUNNER3 = HERE / "fmi3_runner.py"
FMI3_FMU = "TwoSpeedTransmission3.fmu"
#: see the module docstring: same kernel, same arithmetic; the margin covers a recompiled kernel only
EQUAL_OUTPUTS = 1e-12
#: what the FMI 3.0 FMU has beyond the FMI 2.0 one's variables: the pair arrays, name -> (element 12, element 34)
ARRAYS = {array.name: array.elements for array in PAIR_ARRAYS}
ERROR = 3  # fmi3Error


def _run(name: str, args: dict[str, Any], *, env: dict[str, str] | None = None, runner: Path = RUNNER3,
         timeout: float = 300) -> dict[str, Any]:
    """One scenario in a fresh process; asserts exit code 0 and returns its JSON result."""
    proc = subprocess.run([sys.executable, str(runner), name, json.dumps(args)], capture_output=True, text=True,
                          timeout=timeout, cwd=HERE, env=env)
    assert proc.returncode == 0, f"{name} exited with {proc.returncode}\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="module")
def fmu3(fmu_dist: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[str, str]:
    """{'fmu', 'unzip'} of the session's FMI 3.0 FMU, extracted once (numba's cache hits from then on)."""
    fmu = fmu_dist / FMI3_FMU
    unzip = tmp_path_factory.mktemp("fmu3")
    with zipfile.ZipFile(fmu) as zf:
        zf.extractall(unzip)
    for so in (unzip / "binaries").rglob("*.so"):
        so.chmod(0o755)
    return {"fmu": str(fmu), "unzip": str(unzip)}


def _variables(fmu: str) -> dict[str, dict[str, Any]]:
    """name -> attributes of the variable (causality, variability, description, type and its attributes)."""
    with zipfile.ZipFile(fmu) as zf:
        root = ET.fromstring(zf.read("modelDescription.xml"))
    found = {}
    for element in root.find("ModelVariables"):
        typed = next(iter(element)) if element.tag == "ScalarVariable" else element
        found[element.get("name")] = {**{k: element.get(k) for k in ("causality", "variability", "description")},
                                      **{k: typed.get(k) for k in ("unit", "min", "max", "start")},
                                      "type": typed.tag}
    return found


def test_fmi3_fmu_validates_and_carries_our_library(fmu_dist: Path, fmu3: dict[str, str]) -> None:
    from fmpy.validation import validate_fmu

    assert f"{FMI3_FMU}: 0 problem(s)" in (fmu_dist / "build_stdout.txt").read_text()
    assert validate_fmu(fmu3["fmu"]) == []
    spec = importlib.util.spec_from_file_location("pythonfmu3_export_for_test",
                                                  REPO_ROOT / "buildtools" / "pythonfmu3_export.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    assert module.fmu_has_fixed_library(fmu3["fmu"])
    with zipfile.ZipFile(fmu3["fmu"]) as zf:
        names = zf.namelist()
    assert not [n for n in names if n.startswith("sources/")]  # pythonfmu3's stock C++ is not shipped
    assert any(re.match(r"resources/twospeed_[0-9a-f]{12}/_numba_cache/", n) for n in names)  # kernels compiled in


def test_fmi3_variables_are_the_fmi2_variables(fmu_build: dict[str, Any], fmu3: dict[str, str]) -> None:
    fmi2, fmi3 = _variables(fmu_build["fmu"]), _variables(fmu3["fmu"])
    assert set(fmi3) == set(fmi2) | {"time"} | set(ARRAYS)
    fmi3_type = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}
    for name, v2 in fmi2.items():
        v3 = fmi3[name]
        assert v3["type"] == fmi3_type[v2["type"]], name
        for key in ("causality", "variability", "description", "unit", "min", "max"):
            assert v3[key] == v2[key], (name, key, v2[key], v3[key])
        if v2["start"] is not None:  # 16 significant digits in both; booleans as true/false
            assert v3["start"] == v2["start"] or float(v3["start"] == "true") == float(v2["start"] == "true"), name
    assert fmi3["time"]["causality"] == "independent" and fmi3["time"]["unit"] == "s"
    for name, (first, _) in ARRAYS.items():
        assert fmi3[name]["causality"] == "output" and fmi3[name]["unit"] == fmi2[first]["unit"]


def test_both_fmus_export_the_declared_variables_in_their_order(fmu_build: dict[str, Any],
                                                                 fmu3: dict[str, str]) -> None:
    """The FMU's own variables are twospeed.core.fmu_variables' (name, causality, description with its unit,
    unit, type), in its order, and nothing else beside the library's parameters (and FMI 3.0's time and
    arrays)."""
    fmi_type = {float: ("Real", "Float64"), int: ("Integer", "Int32"), bool: ("Boolean", "Boolean")}
    declared = [*((p, "parameter", None) for p in FMU_PARAMETERS), *((i, "input", float) for i in INPUTS),
                *((o, "output", o.kind) for o in OUTPUTS)]
    for version, variables in ((0, _variables(fmu_build["fmu"])), (1, _variables(fmu3["fmu"]))):
        own = [name for name in variables if name not in Parameters.field_info() or name.startswith("torque_")]
        extra = ("time", *ARRAYS) if version else ()
        assert [n for n in own if n not in extra] == [v.name for v, _, _ in declared], own
        assert {n for n in own if n in extra} == set(extra), own
        for variable, causality, kind in declared:
            found = variables[variable.name]
            assert (found["causality"], found["description"]) == (causality, variable.fmi_description), found
            assert found["unit"] == (variable.unit if found["type"] in ("Real", "Float64") else None), found
            assert kind is None or found["type"] == fmi_type[kind][version], found
    for array in PAIR_ARRAYS:
        assert (variables[array.name]["description"], variables[array.name]["unit"]) == (array.fmi_description,
                                                                                          array.unit)


def test_fmi3_outputs_equal_the_fmi2_outputs_on_the_same_steps(fmu_build: dict[str, Any],
                                                                fmu3: dict[str, str]) -> None:
    args = {"torque_drive": 1200.0, "steps": 40, "step": 1e-3}
    fmi2 = _run("trajectory", {**args, "fmu": fmu_build["fmu"], "unzip": fmu_build["unzip"]})
    fmi3 = _run("trajectory", {**args, **fmu3})
    assert (fmi2["fmi_version"], fmi3["fmi_version"]) == (2, 3)
    assert len(fmi2["rows"]) == len(fmi3["rows"]) == args["steps"] + 1
    for row2, row3 in zip(fmi2["rows"], fmi3["rows"]):
        for name, value in row2.items():
            if isinstance(value, float):
                np.testing.assert_allclose(row3[name], value, rtol=EQUAL_OUTPUTS, atol=0.0, err_msg=name)
            else:
                assert row3[name] == value, name
        for name, elements in ARRAYS.items():
            assert row3[name] == [row3[e] for e in elements], name
    assert fmi2["rows"][-1]["omega_1_rad_s"] != fmi2["rows"][0]["omega_1_rad_s"]  # the run did move


def test_fmpy_simulate_fmu_runs_the_fmi3_fmu(fmu3: dict[str, str]) -> None:
    result = _run("simulate", {**fmu3, "stop_time": 0.01, "step": 1e-3})
    assert result["rows"] == 11 and result["last"]["time"] == pytest.approx(0.01)
    last = result["last"]
    assert last["mesh_force_max_N"] == [last["mesh_force_12_max_N"], last["mesh_force_34_max_N"]]
    assert 0.0 < last["omega_1_rad_s"] < 200.0


def test_bad_input_is_fmi3_error_with_a_log_line_and_the_instance_survives(fmu3: dict[str, str]) -> None:
    result = _run("bad_input", fmu3)
    expected = {"nan_torque": ("torque_drive_Nm", "nan"), "huge_torque": ("torque_drive_Nm", "1e+300"),
                "set_output": ("omega_1_rad_s", "output"), "fixed_after_init": ("module_m", "fixed parameter"),
                "set_time": ("time", "independent variable"),
                "wrong_point": ("communication point", "expected")}
    for key, words in expected.items():
        assert result[key]["status"] == ERROR, key
        assert any(all(w in line for w in words) for line in result[key]["log"]), (key, result[key]["log"])
    assert "allowed" in result["huge_torque"]["log"][-1]  # the range is named
    assert result["torque_kept"] == 1000.0
    assert result["after_errors"]["time"] == pytest.approx(3e-4)
    assert 50.0 < result["after_errors"]["omega_1_rad_s"] < 150.0


def test_nan_and_1e300_are_refused_for_every_bounded_variable(fmu3: dict[str, str]) -> None:
    result = _run("bounded", fmu3)
    assert len(result) > 25  # every model parameter, the start speed, the internal step and both torques
    for name, outcome in result.items():
        assert outcome["statuses"] == [ERROR, ERROR], name
        assert outcome["unchanged"], name
        assert all(name in line for line in outcome["log"]), (name, outcome["log"])


def test_fmi3_state_get_set_serialize_and_reset_round_trip(fmu3: dict[str, str]) -> None:
    result = _run("state_and_reset", {**fmu3, "torque_drive": 1100.0, "steps": 5, "step": 1e-3},
                  runner=HERE / "fmu_runner.py")
    assert result["restored"] == result["original"]
    assert result["deserialized"] == result["original"]
    assert result["after_reset"] == result["start"]
    assert result["original"] != result["start"] and result["serialized_bytes"] > 0


def test_fmi3_instantiates_from_an_odd_folder(fmu3: dict[str, str], tmp_path: Path) -> None:
    result = _run("odd_path", {**fmu3, "tmp": str(tmp_path)})
    assert "%20" in result["resources"] and "ü" in result["resources"] and "#" in result["resources"]
    assert result["outputs"]["time"] == pytest.approx(3e-3)


def test_a_missing_package_gives_no_instance_and_a_message(fmu3: dict[str, str], tmp_path: Path) -> None:
    (tmp_path / "numba.py").write_text('raise ImportError("numba is hidden for this test")\n')
    env = {"PYTHONPATH": str(tmp_path), "PATH": "/usr/bin:/bin", "HOME": str(Path.home())}
    result = _run("missing_package", fmu3, env=env)
    assert not result["instantiated"]
    # the bootstrap binary imports the recorded requirements first and names the missing one and the fix
    assert any(status == ERROR and "lacks the module numba" in text and "pip install" in text
               for status, text in result["messages"]), result["messages"]


@pytest.mark.slow
def test_fmi3_processes_exit_cleanly_every_time(fmu3: dict[str, str]) -> None:
    for _ in range(5):  # _run asserts exit code 0 (the stock library's exit crash is intermittent)
        out = _run("smoke", {**fmu3, "steps": 3}, runner=HERE / "fmu_runner.py")
        assert out["omega_1_rad_s"] > 0.0


#: where each call of the fixed walk is refused (status fmi3Error): every call the walk makes in these states
REFUSED_IN = {"Instantiated": {"step", "get", "exit_init", "terminate", "enter_step_mode", "enter_event_mode",
                               "enter_configuration_mode"},
              "InitializationMode": {"enter_init", "step", "terminate"},
              "StepMode": {"enter_init", "exit_init", "enter_step_mode", "step_wrong_point"},
              "Error": {"step", "terminate", "set_input", "exit_init"},
              "Terminated": {"step", "set_input", "terminate", "enter_init"}}


def test_a_call_in_the_wrong_state_is_fmi3_error_with_a_message_and_changes_nothing(fmu3: dict[str, str]) -> None:
    result = _run("wrong_states", fmu3)
    calls = result["calls"]
    assert {c["state"] for c in calls} == set(REFUSED_IN) | {"run"}
    for c in calls:
        refused = c["call"] in REFUSED_IN.get(c["state"], ())
        assert c["status"] == (ERROR if refused else 0), c
        if refused and c["call"] != "step_wrong_point":  # that one is the slave's refusal (see bad_input)
            assert c["log"] == [next(line for line in c["log"] if f"not allowed in state {c['state']}" in line)], c
    assert sum(c["status"] == ERROR for c in calls) == sum(len(v) for v in REFUSED_IN.values())
    # after it all: reset, initialize and two steps work, and time is the expected communication point
    assert result["time"] == result["expected_time"] == pytest.approx(2e-4)
    assert 50.0 < result["omega_1_rad_s"] < 150.0


def test_random_call_sequences_follow_the_call_state_table(fmu3: dict[str, str]) -> None:
    # the runner checks every call's status against fmu_src/README.md's table and raises on a mismatch
    # (exit code != 0); 300 sequences of up to 25 calls take about 2 s
    result = _run("random_sequences", {**fmu3, "examples": 300, "length": 25})
    assert result["sequences"] == 300 and result["calls"] > 1000
    assert set(result["states"]) == {"Instantiated", "InitializationMode", "StepMode", "Error", "Terminated"}
    assert min(result["states"].values()) > 50  # every state is met often, not once by chance


def test_published_float64_scalars_read_and_write_the_same_as_through_python(fmu3: dict[str, str]) -> None:
    # the same slave arrays read two ways: equal to the bit (no arithmetic in between)
    result = _run("fast_path", fmu3)
    assert len(result["names"]) > 20 and "omega_1_rad_s" in result["names"]
    assert result["fast"] == result["through_python"]
    assert result["torque_read"] == result["torque_after_step"] == 1234.5
