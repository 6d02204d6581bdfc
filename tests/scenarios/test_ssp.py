"""The system as an SSP file: pyssp-standard writes it, libcosim runs it, and it agrees with our Jacobi master.

Each shipped ``system_*`` scenario is shortened, its events moved into the
window, and run twice in a fresh process (this file run as a script): the SSP
under libcosim's fixed-step master (Jacobi by construction) and the scenario
under ``simulate_system`` with ``master = "jacobi"``. Each process must exit 0.

Aligning the initialization: libcosim transfers connected values while the
FMUs are in initialization mode, where our FMUs' outputs still hold their
declared start values; our master sets the scenario's start values instead.
The transmission builds its static deflection from ``torque_drive_Nm``, so the
two runs would start from different states (1000 N.m from the engine's
declared start vs the scenario's 123 / 988.6 N.m). Our master is therefore run
with every connected input started at the value libcosim's initialization
delivered (row 0 of the libcosim run); after initialization both masters
overwrite the connected inputs from the outputs before the first step.

Tolerances, measured (see test docstrings):
- step 1/512 s, dyadic in seconds and whole in nanoseconds: communication
  points and step sizes are the same doubles in both masters, and the runs
  are bit-identical - every output, every row, both scenarios (tolerance 0).
- the scenario's own step (1e-4, 2e-4 s): libcosim passes each FMU the
  difference of two rounded time points, so the step size differs from ours
  in the last bit from the third step on; the gear contacts amplify that.
  Over 0.1 s the largest difference is 4e-10 of the column's largest value
  (mesh force 34); the bound is 1e-8 of it. Over 0.4 s the power-loss case
  drifts to 50 % once the clutch approaches overrun - sensitivity of the
  rattle, not a different algorithm - so the window is 0.1 s.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path
from typing import Any

import numpy as np
import pytest

HERE = Path(__file__).resolve()
REPO_ROOT = HERE.parents[2]
SCENARIOS = REPO_ROOT / "scenarios"
SYSTEMS = sorted(p.stem for p in SCENARIOS.glob("system_*.toml"))
DYADIC_STEP_S = 1.0 / 512.0  # 1953125 ns, and exact in binary
CASES = {  # name: (step_s or None for the scenario's, stop_s, output_every or None for the scenario's)
    "dyadic": (DYADIC_STEP_S, 0.4, 1),
    "own_step": (None, 0.1, None),
}
OWN_STEP_RTOL = 1e-8  # of each column's largest magnitude; measured <= 4e-10


# ---- the worker: runs in a fresh process ------------------------------------------------------------

def write_variant(source: Path, dest: Path, dist: Path, *, step_s: float | None, stop_s: float,
                  output_every: int | None) -> Path:
    """A shortened copy of a shipped system scenario: jacobi, FMU paths absolute, events spread over (0, stop)."""
    import tomli_w

    data = tomllib.loads(source.read_text())
    system = data["system"]
    system["master"] = "jacobi"
    system["stop_s"] = stop_s
    if step_s is not None:
        system["step_s"] = step_s
    if output_every is not None:
        system["output_every"] = output_every
    for fmu in system["fmus"]:
        fmu["path"] = str(dist / Path(fmu["path"]).name)
    events = sorted(system.get("events", []), key=lambda e: e["time"])
    for i, event in enumerate(events):  # in order, evenly inside the window
        event["time"] = round(stop_s * (i + 1) / (len(events) + 1), 6)
    system["events"] = events
    dest.write_text(tomli_w.dumps(data))
    return dest


def worker(case_dir: Path) -> dict[str, Any]:
    """Export, run under libcosim, align the start values, run our master; pickles both frames."""
    import tomli_w

    from twospeed.cosim.scenario import load_scenario
    from twospeed.cosim.ssp import SspError, export_ssp, run_ssp_libcosim, validate_ssd
    from twospeed.cosim.system import simulate_system

    scenario = load_scenario(case_dir / "scenario.toml")
    spec = scenario.section("system")
    ssp = export_ssp(scenario, case_dir / "system.ssp")
    problems = validate_ssd(ssp)
    connected = [c["to"] for c in spec["connections"]]
    lib = run_ssp_libcosim(ssp, step_s=spec["step_s"], stop_s=spec["stop_s"], events=spec["events"],
                           outputs=[*spec["outputs"], *connected], output_every=spec["output_every"])
    data = tomllib.loads((case_dir / "scenario.toml").read_text())
    fmus = {f["name"]: f for f in data["system"]["fmus"]}
    for ref in connected:
        fmu, var = ref.split(".", 1)
        fmus[fmu].setdefault("parameters", {})[var] = float(lib[ref].iloc[0])
    (case_dir / "aligned.toml").write_text(tomli_w.dumps(data))
    ours = simulate_system(load_scenario(case_dir / "aligned.toml")).to_dataframe()
    lib.to_pickle(case_dir / "libcosim.pkl")
    ours.to_pickle(case_dir / "ours.pkl")
    errors = {}
    try:  # an event on a connected input is refused (the override would cut the connection)
        run_ssp_libcosim(ssp, step_s=spec["step_s"], stop_s=spec["stop_s"], outputs=[],
                         events=[{"time": 0.0, "set": {connected[0]: 1.0}}])
    except SspError as exc:
        errors["connected_event"] = str(exc)
    try:
        run_ssp_libcosim(ssp, step_s=spec["step_s"], stop_s=spec["stop_s"], outputs=["rotor.no_such_variable"])
    except SspError as exc:
        errors["unknown_output"] = str(exc)
    return {"problems": problems, "errors": errors}


# ---- fixtures -----------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def runs(fmu_dist: Path, tmp_path_factory: pytest.TempPathFactory) -> dict[tuple[str, str], dict[str, Any]]:
    """(scenario, case) -> {'lib', 'ours', 'dir', 'info'}; every case in its own process, two at a time."""
    import pandas as pd

    jobs = []
    for name in SYSTEMS:
        for case, (step_s, stop_s, every) in CASES.items():
            case_dir = tmp_path_factory.mktemp(f"{name}_{case}")
            write_variant(SCENARIOS / f"{name}.toml", case_dir / "scenario.toml", fmu_dist, step_s=step_s,
                          stop_s=stop_s, output_every=every)
            jobs.append(((name, case), case_dir))
    results = {}
    for start in range(0, len(jobs), 2):  # two cores here
        procs = [(key, d, subprocess.Popen([sys.executable, str(HERE), str(d)], cwd=REPO_ROOT, text=True,
                                           stdout=subprocess.PIPE, stderr=subprocess.PIPE))
                 for key, d in jobs[start:start + 2]]
        for key, d, proc in procs:
            out, err = proc.communicate(timeout=300)
            assert proc.returncode == 0, f"{key} exited with {proc.returncode}\n{out[-3000:]}\n{err[-3000:]}"
            results[key] = {"lib": pd.read_pickle(d / "libcosim.pkl"), "ours": pd.read_pickle(d / "ours.pkl"),
                            "dir": d, "info": json.loads(out.strip().splitlines()[-1])}
    return results


def _max_scaled_difference(lib, ours, column: str, skip_first: bool = False) -> float:
    a = lib[column].to_numpy(dtype=float, na_value=np.nan)
    b = ours[column].to_numpy(dtype=float)
    if skip_first:
        a, b = a[1:], b[1:]
    scale = max(np.max(np.abs(b)), 1e-300)
    return float(np.max(np.abs(a - b)) / scale)


# ---- tests --------------------------------------------------------------------------------------------

@pytest.mark.slow
@pytest.mark.parametrize("name", SYSTEMS)
def test_the_exported_ssd_validates_and_reads_back(runs, name):
    from twospeed.cosim.scenario import load_scenario
    from twospeed.cosim.ssp import read_ssd, validate_ssd

    run = runs[(name, "dyadic")]
    ssp = run["dir"] / "system.ssp"
    assert run["info"]["problems"] == [] and validate_ssd(ssp) == []
    scenario = load_scenario(run["dir"] / "scenario.toml")
    system = read_ssd(ssp)
    assert [(c.name, c.parameters) for c in system.components] == [(r.name, r.parameters) for r in scenario.fmus]
    assert all(c.source == f"resources/{r.path.name}" for c, r in zip(system.components, scenario.fmus))
    expected = [(*c["from"].split("."), *c["to"].split(".")) for c in scenario.section("system")["connections"]]
    assert list(system.connections) == expected
    assert system.stop_s == scenario.section("system")["stop_s"]
    with zipfile.ZipFile(ssp) as z:
        assert {f"resources/{r.path.name}" for r in scenario.fmus} <= set(z.namelist())


@pytest.mark.slow
@pytest.mark.parametrize("name", SYSTEMS)
def test_libcosim_and_our_jacobi_master_are_bit_identical_at_a_dyadic_step(runs, name):
    """At h = 1/512 s both masters hand the FMUs the same doubles: every output agrees exactly, events included."""
    run = runs[(name, "dyadic")]
    lib, ours = run["lib"], run["ours"]
    assert list(lib["time_s"]) == list(ours["time_s"])
    assert len(ours) == math.floor(CASES["dyadic"][1] / DYADIC_STEP_S) + 1
    for column in ours.columns[1:]:
        boolean = str(lib[column].dtype) == "boolean"
        assert _max_scaled_difference(lib, ours, column, skip_first=boolean) == 0.0, column
        if boolean:
            assert lib[column].isna().tolist() == [True] + [False] * (len(lib) - 1)  # not observable at t = 0


@pytest.mark.slow
@pytest.mark.parametrize("name", SYSTEMS)
def test_libcosim_and_our_jacobi_master_agree_at_the_scenario_step(runs, name):
    """The scenario's step: libcosim's step sizes differ from ours in the last bit; 1e-8 of scale over 0.1 s."""
    run = runs[(name, "own_step")]
    lib, ours = run["lib"], run["ours"]
    np.testing.assert_array_equal(lib["time_s"].to_numpy(), ours["time_s"].to_numpy())
    worst = {c: _max_scaled_difference(lib, ours, c, skip_first=True) for c in ours.columns[1:]}
    assert max(worst.values()) <= OWN_STEP_RTOL, worst
    for column in ours.columns[1:]:  # row 0, after initialization, is the same state in both
        first = lib[column].iloc[0]
        if not (first is None or (isinstance(first, float) and math.isnan(first)) or str(first) == "<NA>"):
            assert first == ours[column].iloc[0], column


@pytest.mark.slow
def test_events_on_connected_inputs_and_unknown_outputs_are_refused_by_name(runs):
    errors = runs[(SYSTEMS[0], "own_step")]["info"]["errors"]
    assert "is not an unconnected input" in errors["connected_event"]
    assert "rotor has no variable 'no_such_variable'; allowed: " in errors["unknown_output"]
    assert "collective" in errors["unknown_output"]


def test_an_unknown_variable_in_a_connection_fails_with_its_name(tmp_path, fmu_dist):
    from twospeed.cosim.scenario import load_scenario
    from twospeed.cosim.ssp import SspError, export_ssp

    path = write_variant(SCENARIOS / f"{SYSTEMS[0]}.toml", tmp_path / "bad.toml", fmu_dist, step_s=None,
                         stop_s=0.1, output_every=None)
    path.write_text(path.read_text().replace('"transmission.torque_drive_Nm"', '"transmission.torque_drive"', 1))
    with pytest.raises(SspError, match=r"connections\[\d\]\.to = 'transmission.torque_drive': FMU instance "
                                       r"'transmission' has no variable 'torque_drive'; allowed: .*torque_drive_Nm"):
        export_ssp(load_scenario(path), tmp_path / "bad.ssp")
    assert not (tmp_path / "bad.ssp").exists()


@pytest.mark.slow
def test_validation_reports_a_broken_ssd(runs, tmp_path):
    from twospeed.cosim.ssp import SSD_NAME, validate_ssd

    good = runs[(SYSTEMS[0], "own_step")]["dir"] / "system.ssp"
    with zipfile.ZipFile(good) as z:
        text = z.read(SSD_NAME).decode()
        resources = [n for n in z.namelist() if n.endswith(".fmu")]
    assert validate_ssd(good) == []
    for label, broken in {
        "schema": text.replace('<ssd:System name=', '<ssd:Sistem name=', 1).replace('</ssd:System>', '</ssd:Sistem>'),
        "connector": text.replace('endConnector="torque_drive_Nm"', 'endConnector="torque_drive"', 1),
        "source": text.replace('source="resources/MainRotor.fmu"', 'source="resources/Missing.fmu"', 1),
    }.items():
        assert broken != text, label
        path = tmp_path / f"{label}.ssp"
        with zipfile.ZipFile(path, "w") as z:
            z.writestr(SSD_NAME, broken)
            for name in resources:
                z.writestr(name, b"")
        problems = validate_ssd(path)
        assert len(problems) == 1, (label, problems)
        assert {"schema": "schema:", "connector": "does not declare", "source": "Missing.fmu is not in"}[label] \
            in problems[0], problems


if __name__ == "__main__":
    sys.stdout.write("\n" + json.dumps(worker(Path(sys.argv[1]))) + "\n")
    sys.stdout.flush()
    sys.exit(0)
