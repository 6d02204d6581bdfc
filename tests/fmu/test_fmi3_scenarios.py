"""Every scenario kind that runs the transmission, once with the FMI 2.0 FMU and once with the FMI 3.0 one.

The scenario runner picks the FMU by the ``[fmu] path`` (sweep, run-up,
study) or by a ``[[system.fmus]]`` path (system) and reads its FMI version
from the model description. The settings here are the shipped scenarios'
kinds shortened to a few seconds each. The tables must agree to
EQUAL_OUTPUTS: both FMUs run the same slave object and the same compiled
kernels (see test_fmi3.py's docstring for why 1e-12 relative is the margin
of a recompiled kernel only). A system also writes its SSP file; the FMI 3.0
transmission's connectors must be the FMI 2.0 one's, in SSP's types.

Runs in this process like test_fmi3.py's sweep comparison: both FMUs carry
the slave module ``TwoSpeedTransmission`` of the same build, so the module
cache hands each the same code.
"""

from __future__ import annotations

import json
import zipfile
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from test_fmi3 import EQUAL_OUTPUTS, FMI3_FMU

FMI2_FMU = "TwoSpeedTransmission.fmu"

#: scenario text per kind; {fmu} is the transmission FMU, {dist} the folder of all FMUs
SCENARIOS = {
    "sweep": """
kind = "sweep"
[fmu]
path = "{fmu}"
[sweep]
omega_h_start = 2.1
omega_h_stop = 2.2
omega_h_step = 0.1
transient_periods = 40
first_transient_periods = 40
record_periods = 20
directions = ["up", "down"]
""",
    "study": """
kind = "study"
[fmu]
path = "{fmu}"
[study]
parameter = "module_m"
values = [0.003, 0.004]
base = "sweep"
workers = 1
[sweep]
omega_h_start = 2.0
omega_h_stop = 2.0
omega_h_step = 0.1
transient_periods = 20
first_transient_periods = 20
record_periods = 10
directions = ["up"]
""",
    "runup": """
kind = "runup"
[fmu]
path = "{fmu}"
[runup]
omega_h_start = 0.6
omega_h_stop = 0.7
duration_s = 0.02
communication_step_s = 1e-4
output_every = 5
""",
    "rundown": """
kind = "runup"
[fmu]
path = "{fmu}"
[runup]
omega_h_start = 1.4
omega_h_stop = 1.3
duration_s = 0.02
communication_step_s = 1e-4
output_every = 5
""",
    "system": """
kind = "system"
[system]
master = "gauss-seidel"
step_s = 2e-4
stop_s = 0.04
output_every = 10
outputs = ["engine.torque_Nm", "transmission.omega_1_rad_s", "transmission.mesh_force_12_max_N",
           "transmission.clutch_windup_rad", "transmission.clutch_engaged", "rotor.torque_mast_Nm"]
[[system.fmus]]
name = "engine"
path = "{dist}/TurboshaftEngine.fmu"
[system.fmus.parameters]
speed_idle_rad_s = 30.0
speed_cruise_rad_s = 85.0
ramp_start_s = 0.0
ramp_time_s = 3.0
omega_start_rad_s = 30.0
torque_start_Nm = 123.0
[[system.fmus]]
name = "transmission"
path = "{fmu}"
parameters = {{ omega_1_start_rad_s = 30.0, torque_drive_Nm = 123.0, torque_load_Nm = 175.4, clutch_law = "sprag" }}
[[system.fmus]]
name = "rotor"
path = "{dist}/MainRotor.fmu"
parameters = {{ omega_start_rad_s = 21.051, theta_in_rad = 0.0, omega_in_rad_s = 21.051, collective = 0.5 }}
[[system.connections]]
from = "engine.torque_Nm"
to = "transmission.torque_drive_Nm"
[[system.connections]]
from = "transmission.omega_1_rad_s"
to = "engine.omega_rad_s"
[[system.connections]]
from = "transmission.theta_4_rad"
to = "rotor.theta_in_rad"
[[system.connections]]
from = "transmission.omega_4_rad_s"
to = "rotor.omega_in_rad_s"
[[system.connections]]
from = "rotor.torque_mast_Nm"
to = "transmission.torque_load_Nm"
[[system.events]]
time = 0.02
set = {{ "rotor.collective" = 0.7 }}
""",
}
#: the table each kind writes, and how many rows the shortened settings give
TABLES = {"sweep": ("sweep", 4), "study": ("sweep", 2), "runup": ("runup", 40), "rundown": ("runup", 40),
          "system": ("system", 21)}


def _ssd_connectors(ssp: Path) -> dict[str, list[tuple[str, str, str]]]:
    """component -> sorted (connector, kind, type tag) of the SSP's SystemStructure.ssd."""
    import xml.etree.ElementTree as ET

    with zipfile.ZipFile(ssp) as zf:
        root = ET.fromstring(zf.read("SystemStructure.ssd"))
    found = {}
    for component in root.iter():
        if component.tag.endswith("}Component"):
            found[component.get("name")] = sorted(
                (c.get("name"), c.get("kind"), next(iter(c)).tag.rsplit("}", 1)[-1])
                for c in component.iter() if c.tag.endswith("}Connector"))
    return found


@pytest.mark.parametrize("kind", list(SCENARIOS))
def test_every_scenario_kind_gives_the_same_table_with_either_fmu(kind: str, fmu_dist: Path,
                                                                  tmp_path: Path) -> None:
    from twospeed.cosim.runner import run_scenario

    table, rows = TABLES[kind]
    frames, reports = {}, {}
    for version, name in ((2, FMI2_FMU), (3, FMI3_FMU)):
        scenario = tmp_path / f"{kind}{version}.toml"
        scenario.write_text(SCENARIOS[kind].format(fmu=fmu_dist / name, dist=fmu_dist))
        report = run_scenario(scenario, tmp_path / f"out{version}", progress=False, figures=False)
        assert not report.failures, report.failures
        frames[version] = pd.read_csv(report.tables[table])
        reports[version] = report
    fmi2, fmi3 = frames[2], frames[3]
    assert list(fmi3.columns) == list(fmi2.columns)
    assert len(fmi2) == len(fmi3) == rows
    numeric = fmi2.select_dtypes("number").columns
    assert len(numeric) > 5
    np.testing.assert_allclose(fmi3[numeric].to_numpy(), fmi2[numeric].to_numpy(), rtol=EQUAL_OUTPUTS, atol=0.0)
    assert (fmi2[numeric].iloc[-1] != fmi2[numeric].iloc[0]).any()  # the run did move
    for column in fmi2.columns.difference(numeric):
        assert (fmi3[column] == fmi2[column]).all(), column
    if kind == "system":
        connectors = {v: _ssd_connectors(reports[v].tables["ssp"]) for v in (2, 3)}
        assert connectors[3] == connectors[2]
        assert ("torque_drive_Nm", "input", "Real") in connectors[3]["transmission"]


def test_run_option_fmu_swaps_the_transmission_of_a_system(fmu_dist: Path, tmp_path: Path) -> None:
    """`twospeed run --fmu`: the scenario names the FMI 2.0 transmission, the run uses the FMI 3.0 one, and the
    table is the one the FMI 3.0 scenario file gives."""
    from twospeed.cli import main

    scenario = tmp_path / "system2.toml"
    scenario.write_text(SCENARIOS["system"].format(fmu=fmu_dist / FMI2_FMU, dist=fmu_dist))
    direct = tmp_path / "system3.toml"
    direct.write_text(SCENARIOS["system"].format(fmu=fmu_dist / FMI3_FMU, dist=fmu_dist))
    assert main(["run", str(scenario), "--fmu", str(fmu_dist / FMI3_FMU), "--out", str(tmp_path / "swapped"),
                 "--quiet"]) == 0
    assert main(["run", str(direct), "--out", str(tmp_path / "direct"), "--quiet"]) == 0
    swapped, by_file = (pd.read_csv(tmp_path / d / "system.csv") for d in ("swapped", "direct"))
    pd.testing.assert_frame_equal(swapped, by_file, check_exact=False, rtol=EQUAL_OUTPUTS, atol=0.0)
    used = json.loads((tmp_path / "swapped" / "run.json").read_text())["system_fmus"]
    assert Path(used["transmission"]).name == FMI3_FMU
    assert Path(used["engine"]).name == "TurboshaftEngine.fmu" and Path(used["rotor"]).name == "MainRotor.fmu"


def test_run_option_fmu_refuses_an_fmu_that_is_not_the_transmission(fmu_dist: Path, tmp_path: Path,
                                                                     capsys: pytest.CaptureFixture[str]) -> None:
    from twospeed.cli import main

    scenario = tmp_path / "sweep.toml"
    scenario.write_text(SCENARIOS["sweep"].format(fmu=fmu_dist / FMI2_FMU, dist=fmu_dist))
    assert main(["run", str(scenario), "--fmu", str(fmu_dist / "MainRotor.fmu"), "--quiet"]) != 0
    error = capsys.readouterr().err
    assert "MainRotor.fmu" in error and "'MainRotor'" in error and "allowed: a transmission FMU" in error
