"""Nonlinear-dynamics tools: period detection, Lyapunov exponents, sections, bifurcation diagrams.

Reference systems with known answers first (constructed sequences, the logistic
map, a rotation, the driven double-well Duffing oscillator), then the
transmission: a linear configuration against its eigen-analysis, and a short
classified sweep of the standard set checked for internal consistency.
"""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from twospeed import Parameters, SweepSettings
from twospeed.analysis.nonlinear import (
    KINDS,
    ElasticNorm,
    SectionSettings,
    bifurcation_diagram,
    classify_map,
    classify_response,
    decide_kind,
    find_period,
    largest_lyapunov,
    largest_lyapunov_map,
    least_damped_decay_rate_per_s,
    poincare_section,
    time_history,
)
from twospeed.analysis.point_runner import StepGrid
from twospeed.core import kernels as K
from twospeed.core.statistics import new_statistics
from twospeed.model.equations import static_state

# ---- constructed sequences -------------------------------------------------------------------------


def test_find_period_finds_a_planted_period_three_and_none_for_an_irrational_rotation():
    rng = np.random.default_rng(0)
    cycle = np.array([[0.0, 1.0], [2.0, -1.0], [1.0, 3.0]])
    points = np.tile(cycle, (20, 1)) + 1e-9 * rng.standard_normal((60, 2))
    period, radius, separation = find_period(points, 8, 1e-6)
    assert period == 3
    assert radius[2] < 1e-8 and radius[0] > 1.0 and radius[1] > 1.0
    assert separation[2] > 2.0
    angle = 2.0 * math.pi * (math.sqrt(5.0) - 1.0) / 2.0
    ring = np.column_stack([np.cos(angle * np.arange(200)), np.sin(angle * np.arange(200))])
    period, radius, _ = find_period(ring, 16, 1e-3)
    assert period is None and radius.min() > 0.05


def test_a_decaying_near_commensurate_rotation_is_not_taken_for_a_subharmonic():
    # A free vibration at nearly 1/5 of the sampling frequency, decaying about a fixed
    # point: five tight clusters (the plain test says period 5), but their means lie
    # within a few tolerances of each other, which the separation rule rejects.
    j = np.arange(40)
    theta = 2.0 * math.pi / 5.0 * (1.0 + 0.002)
    points = 2.0 * np.column_stack([np.cos(theta * j), np.sin(theta * j)]) * np.exp(-1e-3 * j)[:, None]
    plain, radius, separation = find_period(points, 8, 1.0)
    assert plain == 5 and radius[4] < 1.0 and separation[4] < 10.0
    guarded, _, _ = find_period(points, 8, 1.0, min_separation=10.0)
    assert guarded is None


def test_decide_kind_rules():
    assert decide_kind(1, -5.0, 0.5) == "periodic"
    assert decide_kind(3, -5.0, 0.5) == "subharmonic"
    assert decide_kind(None, 2.0, 0.5) == "chaotic"
    assert decide_kind(None, 0.3, 0.5) == "quasi-periodic"
    assert decide_kind(None, -0.3, 0.5) == "quasi-periodic"
    assert decide_kind(None, -2.0, 0.5) == "unresolved"
    assert set(KINDS) == {"periodic", "subharmonic", "quasi-periodic", "chaotic", "unresolved"}


# ---- maps with known answers --------------------------------------------------------------------------


def _logistic(r):
    return lambda x: r * x * (1.0 - x)


def test_logistic_map_period_two_with_the_analytic_exponent():
    r = 3.2
    c = classify_map(_logistic(r), np.array([0.3]), transient=500, iterations=400)
    assert c.kind == "subharmonic" and c.period == 2
    root = math.sqrt((r + 1.0) * (r - 3.0))
    x1, x2 = (r + 1.0 + root) / (2.0 * r), (r + 1.0 - root) / (2.0 * r)
    np.testing.assert_allclose(np.sort(c.samples[-2:, 0]), [x2, x1], rtol=1e-10)
    exact = 0.5 * math.log(abs(r * (1 - 2 * x1) * r * (1 - 2 * x2)))  # -0.9163
    assert c.lyapunov.exponent_per_s == pytest.approx(exact, rel=1e-3)


def test_logistic_map_period_four_exponent_matches_the_cycle_derivatives():
    r = 3.5
    c = classify_map(_logistic(r), np.array([0.3]), transient=500, iterations=400)
    assert c.kind == "subharmonic" and c.period == 4
    cycle = c.samples[-4:, 0]
    exact = float(np.mean(np.log(np.abs(r * (1.0 - 2.0 * cycle)))))  # -0.8725
    assert c.lyapunov.exponent_per_s == pytest.approx(exact, rel=1e-3)


def test_logistic_map_at_r4_is_chaotic_with_exponent_ln2():
    c = classify_map(_logistic(4.0), np.array([0.3]), transient=100, iterations=20000)
    assert c.kind == "chaotic" and c.period is None
    assert c.lyapunov.exponent_per_s == pytest.approx(math.log(2.0), rel=0.03)


def test_irrational_rotation_is_quasi_periodic_with_zero_exponent():
    a = 2.0 * math.pi * (math.sqrt(5.0) - 1.0) / 2.0
    rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    c = classify_map(lambda x: rot @ x, np.array([1.0, 0.0]), transient=10, iterations=2000)
    assert c.kind == "quasi-periodic" and c.period is None
    assert abs(c.lyapunov.exponent_per_s) < 1e-9


def _duffing_map(gamma, delta=0.3, omega=1.2, steps=100):
    """Stroboscopic map of x'' + delta x' - x + x^3 = gamma cos(omega t) (RK4), and its period."""
    period = 2.0 * math.pi / omega
    h = period / steps

    def f(t, x):
        return np.array([x[1], -delta * x[1] + x[0] - x[0] ** 3 + gamma * math.cos(omega * t)])

    def step(x):
        for i in range(steps):
            t = i * h
            k1 = f(t, x)
            k2 = f(t + 0.5 * h, x + 0.5 * h * k1)
            k3 = f(t + 0.5 * h, x + 0.5 * h * k2)
            k4 = f(t + h, x + h * k3)
            x = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        return x

    return step, period


@pytest.mark.parametrize(
    "gamma, kind, period",
    [(0.20, "periodic", 1), (0.28, "subharmonic", 2), (0.29, "subharmonic", 4), (0.37, "subharmonic", 5),
     (0.50, "chaotic", None), (0.65, "subharmonic", 2)],
)
def test_driven_duffing_oscillator_reproduces_the_textbook_cascade(gamma, kind, period):
    # delta = 0.3, omega = 1.2, alpha = -1, beta = 1, from (1, 0): the textbook sequence
    # period 1, 2, 4, 5, chaos, 2 (e.g. the Poincare sections of the Duffing-equation article).
    step, t_force = _duffing_map(gamma)
    c = classify_map(step, np.array([1.0, 0.0]), transient=200, iterations=200, max_period=8, rel_tol=1e-5,
                     dt=t_force)
    assert (c.kind, c.period) == (kind, period)
    if kind == "chaotic":
        assert c.lyapunov.exponent_per_s > max(0.05, 5.0 * c.lyapunov.stderr_per_s)  # 0.098 +- 0.011
    else:
        # the two exponents sum to -delta; the largest is at least -delta/2 (= -delta/2 for a complex pair)
        assert -0.15 * 1.01 <= c.lyapunov.exponent_per_s < 0.0
    if gamma in (0.20, 0.28, 0.65):  # Floquet multipliers complex conjugate: lambda = -delta/2 exactly
        assert c.lyapunov.exponent_per_s == pytest.approx(-0.15, rel=0.01)


def test_largest_lyapunov_map_does_not_depend_on_the_separation():
    values = [largest_lyapunov_map(_logistic(4.0), np.array([0.3]), 5000, separation=d).exponent_per_s
              for d in (1e-6, 1e-9, 1e-12)]
    np.testing.assert_allclose(values, math.log(2.0), rtol=0.05)


# ---- the transmission ----------------------------------------------------------------------------------

LINEAR = Parameters(backlash_half_1_m=0.0, backlash_half_2_m=0.0, clutch_law="locked", stiffness_variation=0.0)


def test_energy_norm_ignores_the_rigid_body_and_measures_mesh_deflection(standard):
    norm = ElasticNorm(standard)
    np.testing.assert_allclose(norm.geometry @ norm.rigid, 0.0, atol=1e-15)
    rigid = np.concatenate([norm.rigid, 3.0 * norm.rigid]) * 1e-3
    assert norm.norm(rigid) < 1e-12 * norm.norm(norm.from_elastic(np.r_[1e-3, np.zeros(9)]))
    # a pure pair-12 deflection of 1 um (others zero) has norm 1 um
    assert norm.norm(norm.from_elastic(np.r_[1e-6, np.zeros(9)])) == pytest.approx(1e-6, rel=1e-12)
    dx = np.random.default_rng(3).standard_normal(12) * 1e-5  # the quadratic form of K and M_el, the same
    th, w = dx[:6], dx[6:]
    assert norm.norm(dx) == pytest.approx(math.sqrt(th @ norm.stiffness @ th + w @ norm.mass @ w), rel=1e-8)
    np.testing.assert_allclose(norm.coordinates(norm.from_elastic(np.arange(1.0, 11.0))), np.arange(1.0, 11.0))


def test_time_history_is_the_kernel_integration(standard):
    grid = StepGrid(standard, SweepSettings())
    omega_h = 1.3
    n = grid.steps_per_period(omega_h)
    w1 = omega_h * grid.omega_n
    x = static_state(standard)
    K.integrate_point(x, grid.vector, K.ExcitationTable(grid.table(n), 0, w1, w1 * grid.mesh_ratio),
                      steps=K.Steps(2 * math.pi / (n * w1), 40 * n, 0), statistics=new_statistics())
    hist = time_history(standard, omega_h, periods=40)
    np.testing.assert_allclose(hist.states[-1], x, rtol=1e-12, atol=1e-15)
    assert hist.states.shape == (40 * n, 12) and hist.time_s[-1] == pytest.approx(40 * 2 * math.pi / w1)
    # the mesh section is the history at the end of every mesh period; its common section
    # keeps the points where both mesh phases are 0 (period index 0)
    sec = poincare_section(standard, omega_h, points=40, transient_periods=0)
    np.testing.assert_allclose(sec.states, hist.states[n - 1::n], rtol=1e-9, atol=1e-14)
    np.testing.assert_allclose(sec.common().states, hist.states[16 * n - 1::16 * n], rtol=1e-9, atol=1e-14)
    common = poincare_section(standard, omega_h, points=2, per="common", transient_periods=0)
    np.testing.assert_allclose(common.states, hist.states[16 * n - 1::16 * n][:2], rtol=1e-9, atol=1e-14)


def test_linear_configuration_is_synchronous_with_the_decay_rate_of_the_least_damped_mode():
    sigma = least_damped_decay_rate_per_s(LINEAR)  # clutch mode: zeta 0.0022 at 414 rad/s -> 0.909 1/s
    c = classify_response(LINEAR, 1.0, section=SectionSettings(max_settle_s=15.0))
    assert c.kind == "periodic" and c.period_common == 1
    # pair 34's STE forcing (z3/z2 = 95/80) makes the mesh section 16-periodic, not 1-periodic
    assert c.period_mesh == 16 and c.common_periods == 16
    # pair 34's DTE at the mesh section: 16 distinct points spread over 5.9 um; at the common section one (2 nm)
    assert np.ptp(c.section.dte2_um) > 1000.0 * np.ptp(c.section.common().dte2_um)
    assert c.lyapunov_per_s == pytest.approx(-sigma, rel=0.05)
    lam = largest_lyapunov(LINEAR, 0.5, duration_s=0.5)
    assert lam.exponent_per_s == pytest.approx(-sigma, rel=0.05)


def test_section_settings_are_validated_with_the_field_named():
    with pytest.raises(ValueError, match="window_common_periods"):
        SectionSettings(window_common_periods=8, max_subharmonic=8)
    with pytest.raises(ValueError, match="rel_tol"):
        SectionSettings(rel_tol=0.0)
    with pytest.raises(ValueError, match="per"):
        poincare_section(None, 1.0, per="tooth")  # type: ignore[arg-type]


SHORT = SweepSettings(omega_h_start=0.8, omega_h_stop=1.2, omega_h_step=0.05)


@pytest.fixture(scope="module")
def short_up(standard):
    return bifurcation_diagram(standard, "up", SHORT)


@pytest.mark.slow
def test_short_standard_sweep_classification_is_consistent(short_up):
    s = short_up.section_settings
    df = short_up.to_dataframe().set_index("omega_h")
    np.testing.assert_allclose(df.index, SHORT.grid("up"))
    for c in short_up.points:
        tol_um = s.rel_tol * c.amplitude_m * 1e6
        if c.kind in ("periodic", "subharmonic"):
            k = c.period_common
            # k clusters of radius <= tol in the energy norm; the DTE is one of its components
            for r in range(k):
                cluster = c.section.common().dte1_um[r::k]
                assert np.ptp(cluster) <= 2.0 * tol_um, c.omega_h
            assert (c.common_periods * k) % c.period_mesh == 0
            assert c.lyapunov_per_s < -c.lyapunov_tol_per_s  # an attracting orbit contracts
        else:
            assert c.period_common is None and c.residual_common > s.rel_tol
        if c.kind == "chaotic":
            assert c.lyapunov_per_s > max(10.0 * c.lyapunov_tol_per_s, 5.0 * c.lyapunov.stderr_per_s)
            assert c.lyapunov.max_log_growth < 10.0  # the separation stayed small between renormalizations
            assert np.ptp(c.section.common().dte1_um) > 10.0 * tol_um
        if c.kind == "quasi-periodic":
            assert abs(c.lyapunov_per_s) <= c.lyapunov_tol_per_s
    kinds = df["kind"]
    # what this window of the standard set shows, at points stable to the grid and history:
    # synchronous below the jump, period 2 on both sides of a chaotic band
    assert kinds[0.8] == "periodic" and kinds[0.85] == "periodic"
    assert kinds[1.0] == "subharmonic" and df.loc[1.0, "period_common"] == 2
    assert kinds[1.2] == "subharmonic" and df.loc[1.2, "period_common"] == 2
    assert kinds[1.05] == "chaotic" and kinds[1.1] == "chaotic"


@pytest.mark.slow
def test_chaotic_exponent_is_robust_to_separation_interval_and_step(short_up, standard):
    c = next(c for c in short_up.points if c.omega_h == pytest.approx(1.1))
    kwargs = dict(state=c.final_state, period_index=c.final_period_index, transient_periods=0, duration_s=1.0)
    base = c.lyapunov_per_s
    other = largest_lyapunov(standard, 1.1, separation_m=1e-11, interval_periods=1, **kwargs)
    finer = largest_lyapunov(standard, 1.1, settings=SweepSettings(step_refinement=2), **kwargs)
    for e in (other, finer):
        assert e.exponent_per_s == pytest.approx(base, rel=0.15)


@pytest.mark.slow
def test_bifurcation_result_tables_and_files(short_up, tmp_path):
    counts = short_up.counts()
    assert sum(counts.values()) == len(short_up.points) == 9
    assert sum(n for *_, n in short_up.ranges()) == 9
    df = short_up.to_dataframe()
    for col in ("omega_h", "kind", "period_mesh", "period_common", "lyapunov_per_s", "lyapunov_per_mesh_period",
                "rms_dte1_um", "odte1_um", "kv1", "overrun"):
        assert col in df.columns
    path = short_up.to_csv(tmp_path / "bif.csv")
    back = pd.read_csv(path)
    assert list(back["kind"]) == list(df["kind"])
    sections = pd.read_csv(tmp_path / "bif_sections.csv")
    assert len(sections) == 9 * short_up.section_settings.window_common_periods  # common section by default
    assert (tmp_path / "bif.json").exists()
    short_up.to_csv(tmp_path / "mesh.csv", sections="mesh")
    assert len(pd.read_csv(tmp_path / "mesh_sections.csv")) == 9 * short_up.section_settings.window_common_periods * 16


@pytest.mark.slow
def test_figures(short_up, standard, tmp_path):
    from twospeed.plotting import plot_bifurcation, plot_phase_portrait

    fig = plot_bifurcation([short_up, short_up], per="mesh")
    fig.savefig(tmp_path / "bif.png")
    c = short_up.points[4]
    hist = time_history(standard, c.omega_h, state=c.final_state, period_index=c.final_period_index, periods=32)
    fig = plot_phase_portrait(hist, c.section)
    fig.savefig(tmp_path / "phase.png")
    assert (tmp_path / "bif.png").stat().st_size > 10_000 and (tmp_path / "phase.png").stat().st_size > 10_000
    with pytest.raises(ValueError, match="coordinate"):
        plot_bifurcation(short_up, coordinate="speed")


def test_importing_the_tools_and_plotting_does_not_import_matplotlib():
    code = "import sys, twospeed.analysis.nonlinear, twospeed.plotting; print('matplotlib' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
