"""The real TwoSpeedTransmission FMU (built by build_fmu.py) through the real fmpy and libcosimpy.

Every FMU run happens in a fresh process (see conftest.py) whose exit code must be 0.
"""

from __future__ import annotations

import math
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pytest

from twospeed import Parameters, SweepSettings, sweep

REPO_ROOT = Path(__file__).resolve().parents[2]
STANDARD = Parameters()
OMEGA_N = STANDARD.derived.omega_n_rad_s
Z1 = STANDARD.teeth_1
BALANCED_LOAD = STANDARD.derived.torque_load_Nm


def effective_inertia() -> tuple[float, float]:
    """(I_eff referred to gear 1 in kg m^2, r_4 = omega_4/omega_1), from the parameters, independently of the FMU."""
    z1, z2, z3, z4 = STANDARD.teeth_1, STANDARD.teeth_2, STANDARD.teeth_3, STANDARD.teeth_4
    r = [1.0, z1 / z2, z1 / z2, z1 / z2, z1 / z2, z1 * z3 / (z2 * z4)]
    return sum(i * ri**2 for i, ri in zip(STANDARD.derived.inertia_kgm2, r)), r[5]


# ---- build and validation ----

def test_build_reports_no_problem_and_fmpy_validate_passes(fmu_build):
    assert "0 problem(s)" in fmu_build["stdout"]
    proc = subprocess.run([str(Path(sys.executable).with_name("fmpy")), "validate", fmu_build["fmu"]],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    from fmpy.validation import validate_fmu

    assert validate_fmu(fmu_build["fmu"]) == []


def test_fmutool_check_reports_no_problem(fmu_build):
    fmutool = Path(sys.executable).with_name("fmutool")
    proc = subprocess.run([str(fmutool), "-check", "-input", fmu_build["fmu"]], capture_output=True, text=True,
                          timeout=120)
    text = proc.stdout + proc.stderr
    assert proc.returncode == 0, text
    assert "ERROR" not in text and "No semantic error" in text, text


def test_model_description_units_descriptions_and_capabilities(fmu_build):
    with zipfile.ZipFile(fmu_build["fmu"]) as zf:
        root = ET.fromstring(zf.read("modelDescription.xml"))
        names = zf.namelist()
    cs = root.find("CoSimulation")
    assert cs.get("needsExecutionTool") == "false"
    assert cs.get("canGetAndSetFMUstate") == "true" and cs.get("canSerializeFMUstate") == "true"
    assert cs.get("canHandleVariableCommunicationStepSize") == "true"
    units = {u.get("name") for u in root.find("UnitDefinitions")}
    variables = list(root.iter("ScalarVariable"))
    assert len(variables) > 60
    for sv in variables:
        assert sv.get("description"), sv.get("name")
        real = sv.find("Real")
        if real is not None:
            assert real.get("unit") in units, sv.get("name")
    causality = {sv.get("name"): sv.get("causality") for sv in variables}
    assert causality["torque_drive_Nm"] == causality["torque_load_Nm"] == "input"
    for name in ("mesh_force_12_N", "dte_34_m", "clutch_engaged", "contact_lost_12", "mesh_force_12_max_N",
                 "dte_12_rms_m", "clutch_windup_rms_rad", "mesh_frequency_12_rad_s", "theta_4_rad"):
        assert causality[name] == "output"
    package = next(n.split("/")[1] for n in names if re.match(r"resources/twospeed_[0-9a-f]{12}/__init__.py$", n))
    assert {f"resources/{package}/core/drive.py", f"resources/{package}/core/kernels.py"} <= set(names)
    slave = zipfile.ZipFile(fmu_build["fmu"]).read("resources/slavemodule.txt").decode()
    assert slave == "TwoSpeedTransmission" + package.removeprefix("twospeed")  # one digest for the whole payload
    assert not [n for n in names if re.match(r"resources/(twospeed|pythonfmu|TwoSpeedTransmission)[/.]", n)]


def test_build_counts_problems():
    from twospeed.cosim import fmu_build as build

    xml = (b'<?xml version="1.0"?><fmiModelDescription fmiVersion="2.0"><CoSimulation modelIdentifier="X"/>'
           b'<ModelVariables><ScalarVariable name="a" description="no unit"><Real/></ScalarVariable>'
           b'<ScalarVariable name="b" description="bad [furlong]"><Real/></ScalarVariable>'
           b'<ScalarVariable name="c" description="ok [N.m]"><Real/></ScalarVariable></ModelVariables>'
           b'<ModelStructure/></fmiModelDescription>')
    out, problems = build.postprocess_model_description(xml)
    assert len(problems) == 2 and "a:" in problems[0] and "furlong" in problems[1]
    assert b'unit="N.m"' in out and b"<UnitDefinitions>" in out


# ---- physics ----

@pytest.mark.parametrize("omega_h", [0.5, 1.6])
def test_constant_speed_matches_the_library_sweep_point(scenario, omega_h):
    settings = SweepSettings(omega_h_start=omega_h, omega_h_stop=omega_h)
    row = sweep(STANDARD, "up", settings=settings).rows[0]
    omega_1 = omega_h * OMEGA_N / Z1
    res = scenario("constant_speed", omega_1=omega_1, teeth_1=Z1, transient_periods=400, chunk_periods=50,
                   record_periods=50)
    c = res["coarse"]
    f1, f2 = STANDARD.derived.static_force_N
    fmu = {
        "rms_dte1_um": c["dte_12_rms_m"] * 1e6,
        "odte1_um": math.sqrt(max(c["dte_12_rms_m"] ** 2 - c["dte_12_mean_m"] ** 2, 0.0)) * 1e6,
        "kv1": c["mesh_force_12_max_N"] / f1,
        "min_force1_N": c["mesh_force_12_min_N"],
        "rms_dte2_um": c["dte_34_rms_m"] * 1e6,
        "kv2": c["mesh_force_34_max_N"] / f2,
        "rms_windup_mrad": c["clutch_windup_rms_rad"] * 1e3,
    }
    assert c["internal_steps"] == 50 * row["steps_per_period"]
    for key, value in fmu.items():
        assert value == pytest.approx(row[key], rel=5e-3, abs=1e-9 if key != "min_force1_N" else 5e-3 * f1), key
    # a master stepping one mesh period at a time gets the same window metrics
    fine = res["fine"]
    assert max(r["mesh_force_12_max_N"] for r in fine) == pytest.approx(c["mesh_force_12_max_N"], rel=1e-9)
    assert min(r["mesh_force_34_min_N"] for r in fine) == pytest.approx(c["mesh_force_34_min_N"], rel=1e-9)
    rms = math.sqrt(np.mean([r["dte_12_rms_m"] ** 2 for r in fine]))
    assert rms == pytest.approx(c["dte_12_rms_m"], rel=1e-9)
    rms = math.sqrt(np.mean([r["clutch_windup_rms_rad"] ** 2 for r in fine]))
    assert rms == pytest.approx(c["clutch_windup_rms_rad"], rel=1e-9)


@pytest.mark.parametrize("direction", ["up", "down"])
def test_run_up_and_run_down_cross_the_resonance_and_follow_the_torque_imbalance(scenario, direction):
    i_eff, r4 = effective_inertia()
    low, high = 0.6 * OMEGA_N / Z1, 1.4 * OMEGA_N / Z1
    duration = 1.0
    imbalance = i_eff * (high - low) / duration  # N m referred to gear 1
    start, sign = (low, 1.0) if direction == "up" else (high, -1.0)
    step, steps = 2e-3, int(round(duration / 2e-3))
    drive = STANDARD.torque_drive_Nm + sign * imbalance
    res = scenario("speed_ramp", omega_1=start, torque_drive=drive, torque_load=BALANCED_LOAD, step=step,
                   steps=steps)
    rows = res["rows"]
    t = np.arange(len(rows)) * step
    rate = (drive - r4 * BALANCED_LOAD) / i_eff
    predicted = start + rate * t
    rigid = np.array([r["omega_rigid_rad_s"] for r in rows])
    change = abs(predicted[-1] - start)
    assert np.max(np.abs(rigid - predicted)) < 1e-3 * change
    # the speed of gear 1 itself, averaged over 50 ms from its angle, follows the same line within 0.1 %
    theta = np.array([r["theta_1_rad"] for r in rows])
    m = 25
    mean_speed = (theta[m::m] - theta[:-m:m]) / (m * step)
    mid = 0.5 * (predicted[m::m] + predicted[:-m:m])
    assert np.max(np.abs(mean_speed / mid - 1.0)) < 1e-3
    k = 5
    # the ramp crosses the pair-12 resonance (omega_h = 1) with its jump: contact loss sets in (up) or the
    # dynamic load collapses (down) near it, as the hysteresis of the library's sweeps shows
    omega_h = np.array([r["mesh_frequency_12_rad_s"] for r in rows[1:]]) / OMEGA_N
    kv = np.array([r["mesh_force_12_max_N"] for r in rows[1:]]) / STANDARD.derived.static_force_N[0]
    assert omega_h.min() < 0.62 and omega_h.max() > 1.38
    smooth = np.convolve(kv, np.ones(k) / k, mode="valid")
    oh = np.convolve(omega_h, np.ones(k) / k, mode="valid")
    ratio = smooth[2 * k + k:] / smooth[2 * k:-k]  # change over 10 ms, after the first 20 ms of start-up
    where = oh[2 * k:-k]
    jump = np.argmax(ratio) if direction == "up" else np.argmin(ratio)
    assert 0.7 < where[jump] < 1.2, where[jump]
    assert (ratio[jump] > 1.3) if direction == "up" else (ratio[jump] < 1 / 1.3), ratio[jump]


# ---- FMI capabilities ----

def test_state_get_set_serialize_and_reset_are_bit_identical(scenario):
    res = scenario("state_and_reset", step=1e-3, steps=20, torque_drive=1100.0)
    assert res["restored"] == res["original"]
    assert res["deserialized"] == res["original"]
    assert res["after_reset"] == res["start"]
    assert res["original"] != res["start"]
    assert res["serialized_bytes"] > 100


def test_two_instances_in_one_process_are_independent(scenario):
    res = scenario("two_instances", step=1e-3, steps=15, torque_a=900.0, torque_b=1200.0, module_b=4e-3)
    assert res["inter_a"] == res["solo_a"]
    assert res["inter_b"] == res["solo_b"]
    assert res["inter_a"] != res["inter_b"]


@pytest.mark.slow
def test_libcosimpy_runs_the_fmu_with_the_same_results_as_fmpy(scenario, fmu_build, run_scenario):
    args = {"fmu": fmu_build["fmu"], "unzip": fmu_build["unzip"], "step": 1e-3, "steps": 20, "torque_drive": 1050.0}
    cosim = run_scenario("cosim_libcosimpy", args)["rows"]
    ref = scenario("cosim_fmpy", **{k: v for k, v in args.items() if k not in ("fmu", "unzip")})["rows"]
    assert len(cosim) == len(ref) == 20
    for a, b in zip(cosim, ref):
        for key in b:
            assert a[key] == pytest.approx(b[key], rel=1e-9, abs=1e-15), key


# ---- bad input: the host survives, the log names what was wrong ----

@pytest.fixture(scope="module")
def bad(scenario):
    return scenario("bad_input")


def test_out_of_range_parameter_is_refused_when_set_and_cross_checks_at_initialization(bad):
    r = bad["bad_parameter"]
    assert r["status"] == 3
    text = " ".join(r["log"])
    assert "module_m" in text and "-0.001" in text and "allowed: >= 0.0002 and <= 0.05 m" in text
    assert bad["bad_parameter_not_taken"] == STANDARD.module_m and bad["bad_parameter_then_init"] == 0
    r = bad["undercut"]
    assert r["status"] == 3 and "teeth_1 = 10" in " ".join(r["log"]) and "allowed: >=" in " ".join(r["log"])
    assert bad["after_reset_ok"]


@pytest.mark.parametrize("key", ["nan_torque", "inf_torque"])
def test_non_finite_torque_is_an_error(bad, key):
    r = bad[key]
    assert r["status"] == 3 and "torque_drive_Nm" in " ".join(r["log"]) and "finite" in " ".join(r["log"])


@pytest.mark.parametrize("key", ["zero_step", "negative_step", "nan_step", "wrong_point", "past_point"])
def test_bad_step_or_communication_point_is_an_error(bad, key):
    r = bad[key]
    text = " ".join(r["log"])
    assert r["status"] == 3
    assert ("step size" in text) if "step" in key else ("not the expected one" in text)
    assert math.isfinite(bad["after_bad_steps_ok"])


def test_fixed_parameter_after_initialization_is_an_error(bad):
    assert bad["fixed_parameter"]["status"] == 3 and "fixed parameter" in bad["fixed_parameter"]["log"][0]


def test_blow_up_is_a_discard_with_time_and_state_and_no_nan(bad):
    r = bad["blow_up"]
    text = " ".join(r["log"])
    assert r["status"] == 2 and 2 in r["log_status"]  # logged as a Discard, not an Error
    assert "blow-up at t = " in text and "omega_gear1=" in text and "rolled back" in text
    assert bad["blow_up_outputs_finite"] and bad["blow_up_outputs_unchanged"] and bad["after_blow_up_ok"]


def test_errors_reach_the_log_with_logging_off(scenario):
    r = scenario("bad_input", logging_on=False)
    assert r["bad_parameter"]["status"] == 3 and any("module_m" in m for m in r["bad_parameter"]["log"])


# ---- every process that loads the FMU exits with 0 ----

@pytest.mark.slow
def test_twenty_processes_exit_with_code_zero(fmu_build, record_property):
    def one(i: int) -> int:
        proc = subprocess.run([sys.executable, str(Path(__file__).with_name("fmu_runner.py")), "smoke",
                               f'{{"fmu": "{fmu_build["fmu"]}", "unzip": "{fmu_build["unzip"]}", "steps": 3}}'],
                              capture_output=True, text=True, timeout=120)
        return proc.returncode

    with ThreadPoolExecutor(max_workers=2) as pool:
        codes = list(pool.map(one, range(20)))
    record_property("exit_codes", codes)
    print("exit codes of 20 processes:", codes)
    assert codes == [0] * 20
