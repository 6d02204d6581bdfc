"""Scenario files: every shipped one validates; every kind of bad key is rejected with file, key and range."""

from __future__ import annotations

from pathlib import Path

import pytest

from twospeed.cosim.scenario import DEFAULT_FMU, KINDS, ScenarioError, load_scenario

SCENARIOS = Path(__file__).resolve().parents[2] / "scenarios"


@pytest.mark.parametrize("path", sorted(SCENARIOS.glob("*.toml")), ids=lambda p: p.stem)
def test_shipped_scenarios_validate(path):
    s = load_scenario(path)
    assert s.kind in KINDS and s.title and s.description
    for ref in s.fmus:
        assert ref.path.is_absolute()


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "case.toml"
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('kind = "sweeep"', r"kind = 'sweeep' is not allowed; allowed: sweep, runup, study, system, attractor_plane"),
        ('kind = "sweep"\nspeed = 3', r"unknown key\(s\) \['speed'\]"),
        ('kind = "sweep"\n[sweep]\nomega_h_step = -0.01', r"\[sweep\]\.omega_h_step = -0.01 is out of range; allowed"),
        ('kind = "sweep"\n[sweep]\nomega_h_step = "fast"', r"\[sweep\]\.omega_h_step = 'fast' has the wrong type"),
        ('kind = "sweep"\n[sweep]\nrecord_periods = 0', r"record_periods = 0 is out of range; allowed: an integer"),
        ('kind = "sweep"\n[sweep]\ndirections = ["up", "sideways"]', r"directions = .* allowed: a non-empty list"),
        ('kind = "sweep"\n[sweep]\nomega_h_start = 2.0\nomega_h_stop = 1.0', r"omega_h_stop = 1.0 is out of range"),
        ('kind = "sweep"\n[sweep]\nomega_h_stepp = 0.1', r"\[sweep\]: unknown key\(s\) \['omega_h_stepp'\]"),
        ('kind = "sweep"\n[model]\nmodule_m = -1.0', r"\[model\] module_m = -1.0 is out of range; allowed: >= 0.0002"),
        ('kind = "sweep"\n[model]\nmodul_m = 1.0', r"\[model\] unknown key\(s\) \['modul_m'\]"),
        ('kind = "sweep"\n[runup]\nduration_s = 1.0', r"table\(s\) \['runup'\] do not belong to kind = 'sweep'"),
        ('kind = "study"\n[study]\nparameter = "module_m"', r"\[study\]: missing key 'values'"),
        ('kind = "study"\n[study]\nparameter = "modul_m"\nvalues = [1]', r"parameter = 'modul_m' is out of range"),
        ('kind = "study"\n[study]\nparameter = "module_m"\nvalues = [0.005, -1.0]',
         r"\[study\]\.values\[1\] = -1.0: module_m = -1.0 is out of range"),
        ('kind = "runup"\n[runup]\ncommunication_step_s = 0', r"communication_step_s = 0 is out of range"),
        ('kind = "system"\n[system]\nmaster = "newton"', r"master = 'newton' is out of range; allowed: gauss-seidel"),
        ('kind = "system"\n[system]\nstop_s = 1.0', r"\[system\]: missing key 'fmus'"),
        ('kind = "system"\n[[system.fmus]]\nname = "a"\npath = "a.fmu"\n[[system.connections]]\nfrom = "a.y"\n'
         'to = "b.u"', r"connections\[0\]\.to = 'b.u' names an unknown FMU 'b'"),
        ('kind = "system"\n[[system.fmus]]\nname = "a"\npath = "a.fmu"\ncolour = 1', r"fmus\[0\]: unknown key"),
        ('kind = "system"\n[system]\nstop_s = 1.0\n[[system.fmus]]\nname = "a"\npath = "a.fmu"\n'
         '[[system.events]]\ntime = 2.0\nset = {"a.u" = 1.0}', r"events\[0\]\.time = 2.0 is out of range"),
        ('kind = "sweep"\n[fmu]\npath = 3', r"\[fmu\]\.path = 3 must be a path string"),
        ('kind = "sweep" = ', r"not valid TOML"),
    ],
)
def test_bad_scenarios_name_file_key_and_allowed(tmp_path, text, message):
    path = _write(tmp_path, text)
    with pytest.raises(ScenarioError, match=message) as info:
        load_scenario(path)
    assert str(path) in str(info.value)


def test_paths_resolve_relative_to_the_scenario_file(tmp_path):
    sub = tmp_path / "deep"
    sub.mkdir()
    path = sub / "s.toml"
    path.write_text('kind = "system"\n[[system.fmus]]\nname = "x"\npath = "../fmus/x.fmu"\n')
    s = load_scenario(path)
    assert s.fmus[0].path == (tmp_path / "fmus" / "x.fmu").resolve()
    path.write_text('kind = "sweep"\n[fmu]\npath = "t.fmu"\n')
    assert load_scenario(path).fmu_path == (sub / "t.fmu").resolve()
    path.write_text('kind = "sweep"\n')
    assert load_scenario(path).fmu_path == DEFAULT_FMU


def test_nothing_in_a_scenario_is_executed(tmp_path):
    marker = tmp_path / "pwned"
    path = _write(tmp_path, f'kind = "sweep"\ntitle = "__import__(\'os\').system(\'touch {marker}\')"\n')
    s = load_scenario(path)
    assert "__import__" in s.title and not marker.exists()
