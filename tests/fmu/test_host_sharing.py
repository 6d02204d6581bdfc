"""Our FMUs share a host process politely (issue 20): any mix and order, threads, the host's state untouched.

Every FMU carries its Python modules under names of its own (buildtools/module_isolation.py), so in one
process each runs the code it was built with: the FMI 2.0 and 3.0 transmissions, the engine, the rotor and a
transmission built from a changed package, in any order, with every extraction folder deleted after its run
(fmpy's simulate_fmu, libcosim executions) and the host's own twospeed imported. Each result is compared with
the same FMU run alone in a fresh process. host_runner.py holds the scenarios.
"""

from __future__ import annotations

import functools
import json
import shutil
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest

HERE = Path(__file__).resolve().parent
REPO_ROOT = HERE.parents[1]
RUNNER = HERE / "host_runner.py"
RUN = {"stop_time": 0.004, "step": 0.001, "steps": 4}


def _host(name: str, args: dict[str, Any], *, timeout: float = 600) -> dict[str, Any]:
    """One host_runner scenario in a fresh process; asserts exit code 0 and returns its JSON result."""
    proc = subprocess.run([sys.executable, str(RUNNER), name, json.dumps({**RUN, **args})], capture_output=True,
                          text=True, timeout=timeout, cwd=HERE)
    assert proc.returncode == 0, f"{name} exited with {proc.returncode}\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _fmus(dist: Path, *names: str) -> list[str]:
    return [str(dist / f"{name}.fmu") for name in names]


@pytest.fixture(scope="module")
def alone(fmu_dist: Path) -> dict[str, dict]:
    """Each FMU run alone in a fresh process (fmpy), the reference of every mixed run."""
    names = ("TwoSpeedTransmission", "TwoSpeedTransmission3", "TurboshaftEngine", "MainRotor")
    return {name: _host("fmpy_sequence", {"fmus": _fmus(fmu_dist, name)})["results"][0] for name in names}


@functools.cache
def _libcosim_alone(fmu: str) -> dict:
    """The FMU run alone in a fresh process under libcosim, the reference of every mixed libcosim run: once per
    FMU and session (the run is deterministic, so repeating it would only repeat the work)."""
    return _host("libcosim_sequence", {"fmus": [fmu]})["results"][0]


@pytest.mark.slow
def test_any_mix_and_order_through_simulate_fmu(fmu_dist: Path, alone: dict[str, dict]) -> None:
    """The issue's script and its mirror images: the transmission, then the engine, the rotor, the FMI 3.0
    transmission and the first ones again, each extracted to a fresh folder that simulate_fmu deletes."""
    order = ("TwoSpeedTransmission", "TurboshaftEngine", "TwoSpeedTransmission3", "MainRotor",
             "TwoSpeedTransmission", "TurboshaftEngine", "TwoSpeedTransmission3")
    results = _host("fmpy_sequence", {"fmus": _fmus(fmu_dist, *order)})["results"]
    assert results == [alone[name] for name in order]


@pytest.mark.slow
def test_any_mix_and_order_through_libcosim(fmu_dist: Path) -> None:
    """The same under libcosim (FMI 2.0 only): one execution per FMU, each deleting its folder when done; the
    results equal each FMU's alone in a fresh process."""
    order = ("TurboshaftEngine", "TwoSpeedTransmission", "MainRotor", "TurboshaftEngine", "TwoSpeedTransmission")
    mixed = _host("libcosim_sequence", {"fmus": _fmus(fmu_dist, *order)})["results"]
    for name, result in zip(order, mixed):
        assert result == _libcosim_alone(*_fmus(fmu_dist, name)), name


@pytest.fixture(scope="module")
def variant_fmu(fmu_dist: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The transmission built from a changed package: the step rule's 32 steps per period of the highest mode
    become 48 (twospeed/core/step_rule.py), so the variant takes more internal steps per communication step."""
    tree = tmp_path_factory.mktemp("variant_tree")
    # the package with its FMU sources and build tools (twospeed/cosim/fmu_build_data: the links are copied as folders)
    shutil.copytree(REPO_ROOT / "twospeed", tree / "twospeed", ignore=shutil.ignore_patterns("__pycache__"))
    rule = tree / "twospeed" / "core" / "step_rule.py"
    text = rule.read_text()
    assert text.count("steps_per_wmax: float = 32.0") == 1
    rule.write_text(text.replace("steps_per_wmax: float = 32.0", "steps_per_wmax: float = 48.0"))
    dest = tmp_path_factory.mktemp("variant_dist")
    proc = subprocess.run([sys.executable, "-m", "twospeed", "fmu", "build", "--fmi", "2", "--out", str(dest)],
                          cwd=tree, capture_output=True, text=True, timeout=900)  # -m: the tree's package first
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return dest / "TwoSpeedTransmission.fmu"


@pytest.mark.slow
def test_transmissions_of_two_package_versions_in_one_process(fmu_dist: Path, variant_fmu: Path,
                                                              alone: dict[str, dict]) -> None:
    """Two transmissions built from different package versions, alternating in one process, each run its own
    code: the variant's step counts and results are its own, equal to its run alone."""
    variant_alone = _host("fmpy_sequence", {"fmus": [str(variant_fmu)]})["results"][0]
    assert variant_alone["internal_steps"] != alone["TwoSpeedTransmission"]["internal_steps"]
    main = str(fmu_dist / "TwoSpeedTransmission.fmu")
    results = _host("fmpy_sequence", {"fmus": [main, str(variant_fmu), main, str(variant_fmu)]})["results"]
    assert results == [alone["TwoSpeedTransmission"], variant_alone] * 2
    # a host with its own twospeed (the checkout's, not the variant's) runs the variant's code all the same
    report = _host("host_state", {"fmus": [str(variant_fmu), main]})
    assert report["results"] == [variant_alone, alone["TwoSpeedTransmission"]] and report["twospeed_is_host"]
    # and libcosim, one execution after the other
    fmus = [main, str(variant_fmu), main]
    mixed = _host("libcosim_sequence", {"fmus": fmus})["results"]
    assert mixed == [_libcosim_alone(fmu) for fmu in fmus]
    assert mixed[0] != mixed[1]


@pytest.mark.slow
def test_host_state_stays_the_hosts(fmu_dist: Path, alone: dict[str, dict]) -> None:
    """A host with its own twospeed and its own cache=True numba function runs and frees every FMU: sys.path,
    warning filters, logging handlers, signal handlers, numba's cache settings and locators are as before;
    sys.modules gained only the FMUs' own names, the runtime's (numpy, numba, scipy), fmpy's and the standard
    library's;
    the host's numba
    functions cache where numba puts them (beside their source), before and after; its twospeed stays its own."""
    order = ("TwoSpeedTransmission", "TwoSpeedTransmission3", "TurboshaftEngine", "MainRotor")
    report = _host("host_state", {"fmus": _fmus(fmu_dist, *order)})
    assert report["results"] == [alone[name] for name in order]
    assert report["changed"] == []
    foreign = [m for m in report["new_modules"]
               if not _fmu_own(m) and m.split(".")[0] not in RUNTIME_PACKAGES + tuple(sys.stdlib_module_names)
               + IMPORTER_PACKAGES]
    assert foreign == []
    assert any(_fmu_own(m) for m in report["new_modules"])
    expected = str(Path(report["host_folder"]) / "__pycache__")
    assert report["host_cache_paths"] == [expected, expected]
    assert report["twospeed_is_host"] and report["twospeed_file"] == str(REPO_ROOT / "twospeed" / "__init__.py")


#: third-party packages the FMUs import (the host may not have imported every submodule yet)
RUNTIME_PACKAGES = ("numpy", "numba", "llvmlite", "scipy")
#: the host's importer itself (fmpy reads and validates the model description with lxml on simulate_fmu)
IMPORTER_PACKAGES = ("fmpy", "lxml")


def _fmu_own(module: str) -> bool:
    """A module name of an FMU's own payload: ``<top-level name>_<12 hex digits>[.submodule]``."""
    head = module.split(".")[0]
    suffix = head.rsplit("_", 1)[-1]
    return len(suffix) == 12 and all(c in "0123456789abcdef" for c in suffix)


@pytest.mark.slow
def test_two_instances_step_at_once_from_plain_threads(fmu_dist: Path) -> None:
    """Two transmission instances stepped at the same time from two threads (fmpy) give the results of
    stepping them one after the other, with no deadlock."""
    report = _host("fmpy_threads", {"fmu": str(fmu_dist / "TwoSpeedTransmission.fmu"), "torques": [1000.0, 1300.0],
                                    "steps": 20})
    assert report["errors"] == [] and report["deadlocked"] == 0
    assert report["concurrent"] == report["sequential"]
    assert report["sequential"][0] != report["sequential"][1]


@pytest.mark.slow
def test_two_instances_step_at_once_under_libcosim(fmu_dist: Path) -> None:
    """libcosim steps two transmission instances of one execution from its worker threads: each gives the rows
    of its own execution run alone."""
    fmu = str(fmu_dist / "TwoSpeedTransmission.fmu")
    torques = [1000.0, 1300.0]
    together = _host("libcosim_threads", {"fmu": fmu, "torques": torques, "steps": 20})["rows"]
    apart = [_host("libcosim_threads", {"fmu": fmu, "torques": [t], "steps": 20})["rows"][0] for t in torques]
    assert together == apart
    assert together[0] != together[1]
