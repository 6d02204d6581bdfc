"""Figures read at a glance: what they draw, their titles and legends, checked on the figure objects."""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest

from twospeed import Parameters, plotting
from twospeed.analysis.continuation import Branch, ContinuationResult, ContinuationSettings, OrbitPoint
from twospeed.analysis.results import file_stem
from twospeed.analysis.sweep import clutch_stiffness_variants, module_variants
from twospeed.cosim import figures
from twospeed.model.eigen import modes

REPO_ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize(("label", "stem"), [
    ("m = 2 mm", "m_2_mm"), ("K_c x 0.5", "K_c_x_0.5"), ("backlash_half_1_m = 2e-5", "backlash_half_1_m_2e-5"),
    ("clutch_law = sprag", "clutch_law_sprag"), (" = ", "variant"),
])
def test_file_stems_keep_the_words_and_numbers_of_a_label(label, stem):
    assert file_stem(label) == stem


def test_parameter_set_text_names_what_the_variants_share():
    assert plotting.parameter_set_text(module_variants().values()) == "standard parameter set"
    sprag = [p.replace(clutch_law="sprag") for p in module_variants().values()]
    assert plotting.parameter_set_text(sprag) == "standard parameter set with clutch_law = sprag"
    assert plotting.parameter_set_text([Parameters(module_m=3e-3)], omit=["module_m"]) == "standard parameter set"


class _Columns:
    def __init__(self, **columns: np.ndarray) -> None:
        self.columns = columns

    def column(self, name: str) -> np.ndarray:
        return self.columns[name]


def test_rms_windup_is_drawn_minus_its_static_value_colour_per_variant_style_per_direction():
    """The static windup T_c / K_c differs tenfold between the clutch-stiffness variants; subtracted, every
    curve shows only its dynamic part (here a constant 0.01 mrad above static)."""
    variants = clutch_stiffness_variants()
    omega_h = np.array([0.5, 1.0, 1.5])
    curves = [(label, d, _Columns(omega_h=omega_h, rms_windup_mrad=np.full(3, plotting.static_windup_mrad(p) + 0.01)))
              for label, p in variants.items() for d in ("up", "down")]
    fig = plotting.plot_sweeps(curves, "rms_windup_mrad", variants=variants)
    ax = fig.axes[0]
    lines = ax.get_lines()
    # the subtraction of two ~mrad values loses at most a few ulp of 61.5 mrad (1e-14 mrad): bound 1e-12
    assert np.concatenate([line.get_ydata() for line in lines]) == pytest.approx(np.full(3 * len(curves), 0.01),
                                                                                 abs=1e-12)
    assert len({line.get_color() for line in lines}) == len(variants)
    assert {line.get_linestyle() for line in lines} == {"-", "--"}
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert legend == [*variants, "up sweep", "down sweep"]
    assert ax.get_ylabel() == plotting.RELATIVE_LABELS["rms_windup_mrad"]


def test_campbell_diagram_ends_past_its_last_crossing_and_names_the_parameter_set():
    p = Parameters(module_m=3e-3)
    fig = plotting.plot_campbell(p)
    ax = fig.axes[0]
    m = modes(p)
    top_mode = max(md.omega_rad_s for md in m.modes) / m.omega_n_rad_s
    assert ax.get_xlim()[1] == pytest.approx(1.2 * top_mode)  # the 1x pair-12 line leaves the axis there
    assert "module 3 mm" in ax.get_title() and "standard parameter set" in ax.get_title()
    texts = [t for t in ax.texts if "pair" in t.get_text()]
    assert all(0.0 < t.xy[1] < ax.get_ylim()[1] for t in texts)  # harmonic labels inside the axes


def test_runup_panels_leave_out_series_that_are_zero_throughout():
    table = pd.DataFrame({"contact_loss1": [0.0, 0.2], "contact_loss2": [0.0, 0.0], "overrun": [0.0, 0.0],
                          "clutch_windup_rad": [0.0, 0.0]})
    kept = figures._without_zero_columns(table, figures.RUNUP_PANELS)
    assert kept == [(("contact_loss1",), "time fraction (-)")]


def test_system_figure_has_one_panel_per_unit_named_by_the_fmus(fmu_dist, tmp_path, monkeypatch):
    from twospeed.cosim.scenario import load_scenario

    text = (REPO_ROOT / "scenarios" / "system_runup.toml").read_text().replace("../dist", str(fmu_dist))
    (tmp_path / "s.toml").write_text(text)
    scenario = load_scenario(tmp_path / "s.toml")
    t = np.arange(0.0, 1.0, 2e-3)
    table = pd.DataFrame({"time_s": t, **{name: np.sin(50 * t) + 2 for name in scenario.section("system")["outputs"]}})
    table["transmission.clutch_engaged"] = 1.0
    captured = {}
    real = plotting.plot_time_history

    def spy(frame, panels, **kwargs):
        captured.update(panels=panels, **kwargs)
        return real(frame, panels, **kwargs)

    monkeypatch.setattr(plotting, "plot_time_history", spy)  # records what the real function is given
    figures.system_figure(scenario, table, tmp_path / "system.png")
    assert [label for _, label in captured["panels"]] == ["torque (N m)", "speed (rad/s)", "force (N)",
                                                         "angle (mrad)"]
    assert "clutch engaged = 1" in captured["title"]
    assert captured["labels"]["transmission.omega_1_rad_s"] == "transmission: Speed of gear 1"
    assert captured["scales"]["transmission.clutch_windup_rad"] == 1e3
    assert (tmp_path / "system.png").stat().st_size > 10_000


def test_response_legend_groups_the_branches_switched_from_one_branch():
    """A branch switched at a +1 crossing (its parent's period) shares one legend entry with the others switched
    from the same root; seeded and period-doubled branches keep their own."""
    def branch(index: int, multiple: int, parent: int | None, mu: float) -> Branch:
        points = [OrbitPoint(lam=lam, y=np.zeros(2), multipliers=np.array([mu]), tangent_lam=1.0, key=64,
                             newton_iterations=2, residual=0.0, metrics={"odte1_um": lam + index})
                  for lam in (1.0, 1.1, 1.2)]
        return Branch(index=index, multiple=multiple, parameter="omega_h", points=points, parent=parent)

    branches = [branch(0, 1, None, 0.5), branch(1, 2, 0, 0.5), branch(2, 1, 0, 2.0), branch(3, 1, 2, 0.5)]
    result = ContinuationResult(problem=SimpleNamespace(parameter="omega_h"), settings=ContinuationSettings(),
                                branches=branches, bifurcations=[])
    for fig in (plotting.plot_response(result, "odte1_um"), plotting.plot_multipliers(result)):
        labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
        assert labels.count("2 branches switched from branch 0 at +1 crossings") == 1
        assert "branch 0 (period x1)" in labels and "branch 1 (period x2)" in labels
        assert not any(label.startswith(("branch 2", "branch 3")) for label in labels)
