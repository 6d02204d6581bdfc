"""The ensemble kernel against the single-state kernel it must reproduce, member by member.

Every member of :func:`twospeed.core.ensemble.integrate_ensemble` takes the
steps of :func:`twospeed.core.kernels.integrate_point` from its own start: the
same state, statistics and Poincare points, to rounding (the two compiled
loops contract multiply-adds differently, by an ulp per step; over the 448
steps of a rattling run that grows to about 1e-10, so the bound is the 1e-9 of
tests/test_fast_kernels.py, and one step is held to a few ulp). The runs are
those of the oracle tests: light load and a large transmission error, so the
members rattle through the dead zone onto the back flanks and the clutch
overruns; eleven members fill one block of lanes and part of a second.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest
from test_fast_kernels import (  # the oracle tests' grid and parameter sets (SHOOTING_CASES: constant speed)
    COMMON_PERIODS,
    MESH_RATIO,
    N_PER_PERIOD,
    OMEGA_H,
    RTOL,
    SHOOTING_CASES,
    START_PERIOD,
    _params,
)

from twospeed import Parameters
from twospeed.analysis.point_runner import Carry, StepGrid
from twospeed.analysis.protocol import SweepSettings
from twospeed.core import kernels as K
from twospeed.core.ensemble import LANES, integrate_ensemble, section_count
from twospeed.core.excitation import excitation_table
from twospeed.core.metrics import new_statistics, point_metrics
from twospeed.core.shooting import reduced_state
from twospeed.core.statistics import S_BACK12, S_BACK34, S_COUNT, S_LOSS12, S_LOSS34, S_OVERRUN, S_SIZE
from twospeed.model.dofs import N_STATES
from twospeed.model.equations import P_BOUND12, P_RB3, P_RB4, P_TD, P_TL, pack, static_state

SKIP_PERIODS, RECORD_PERIODS = 4, 10  # from START_PERIOD across the table's wrap-around (period 16)
N_MEMBERS = 11
assert LANES < N_MEMBERS < 2 * LANES, "one full block of lanes and a partial one"


def _members(p: Parameters) -> np.ndarray:
    """Static states with the clutch wound up or slackened (an overrun) and a random kick on every body."""
    rng = np.random.default_rng(7)
    v = pack(p)
    x = np.tile(static_state(p), (N_MEMBERS, 1))
    for k in range(N_MEMBERS):
        slack = (x[k, 2] - x[k, 3]) * rng.uniform(-0.5, 1.5)  # rad
        x[k, 3:5] += slack
        x[k, 5] += slack * v[P_RB3] / v[P_RB4]
        x[k, 6:] += rng.uniform(-6.0, 6.0, 6)  # rad/s
    return x


def _grid(p: Parameters) -> tuple[np.ndarray, float, float, float]:
    """(excitation table, omega_m1, omega_m2 in rad/s, step h in s) of the test runs."""
    omega_m1 = OMEGA_H * p.derived.omega_n_rad_s
    tab = excitation_table(N_PER_PERIOD, COMMON_PERIODS, MESH_RATIO, pack(p))
    return tab, omega_m1, omega_m1 * MESH_RATIO, 2.0 * math.pi / (N_PER_PERIOD * omega_m1)


def _assert_close(actual: np.ndarray, expected: np.ndarray, v: np.ndarray, rtol: float = RTOL):
    """Rows of absolute states agree in the coordinates the physics depends on (the element deflections and
    rates of :func:`twospeed.core.shooting.reduced_state`) and in gear 1's angle and speed, per column."""
    def coordinates(states):
        return np.array([[*reduced_state(x, v), x[0], x[N_STATES // 2]] for x in states])

    a, e = coordinates(actual), coordinates(expected)
    err = np.max(np.abs(a - e), axis=0) / np.max(np.abs(e), axis=0)
    assert np.all(err <= rtol), f"relative errors per column: {err}"


def _single(p: Parameters, x0: np.ndarray, n_skip: int, n_record: int, *, v: np.ndarray | None = None,
            j_start: int = START_PERIOD * N_PER_PERIOD):
    """The single-state kernel from x0: (code, state, statistics)."""
    v = pack(p) if v is None else v
    tab, omega_m1, omega_m2, h = _grid(p)
    x = x0.copy()
    stats = new_statistics()
    code = K.integrate_point(x, v, K.ExcitationTable(tab, j_start, omega_m1, omega_m2),
                             steps=K.Steps(h, n_skip, n_record), statistics=stats)
    return code, x, stats


def _ensemble(p: Parameters, x0: np.ndarray, n_skip: int, n_record: int, *, v: np.ndarray | None = None,
              sections: int = 0):
    """The ensemble kernel from the rows of x0: (table index, codes, states, statistics, sections)."""
    v = pack(p) if v is None else v
    tab, omega_m1, omega_m2, h = _grid(p)
    states = x0.copy()
    stats = np.zeros((len(x0), S_SIZE))
    kept = np.empty((sections, len(x0), N_STATES))
    j, codes = integrate_ensemble(states, tab, START_PERIOD * N_PER_PERIOD, h, omega_m1, omega_m2, n_skip, n_record,
                                  v[P_TD], v[P_TL], v, stats=stats, sections=kept)
    return j, codes, states, stats, kept


@pytest.mark.parametrize("name", SHOOTING_CASES)
def test_every_member_is_the_single_state_kernel(name):
    p = _params(name)
    v = pack(p)
    x0 = _members(p)
    n_skip, n_record = SKIP_PERIODS * N_PER_PERIOD, RECORD_PERIODS * N_PER_PERIOD
    boundaries = section_count(START_PERIOD * N_PER_PERIOD, n_skip + n_record, COMMON_PERIODS * N_PER_PERIOD)
    assert boundaries == 1
    j, codes, states, stats, sections = _ensemble(p, x0, n_skip, n_record, sections=boundaries)
    assert j == (START_PERIOD + SKIP_PERIODS + RECORD_PERIODS) % COMMON_PERIODS * N_PER_PERIOD
    assert np.all(codes == K.OK)
    to_boundary = (COMMON_PERIODS - START_PERIOD) * N_PER_PERIOD
    for k in range(N_MEMBERS):
        code, x, single_stats = _single(p, x0[k], n_skip, n_record)
        assert code == j
        _assert_close(states[k:k + 1], x[None, :], v)
        got, expected = point_metrics(stats[k], p, OMEGA_H), point_metrics(single_stats, p, OMEGA_H)
        for key, value in expected.items():
            assert got[key] == pytest.approx(value, rel=RTOL, abs=1e-12), (k, key)
        _, at_boundary, _ = _single(p, x0[k], to_boundary, 0)
        _assert_close(sections[0, k:k + 1], at_boundary[None, :], v)

    # the members visit contact loss and back-flank contact at both meshes, the clutch engaged and overrunning
    for column in (S_LOSS12, S_LOSS34, S_BACK12, S_BACK34):
        assert stats[:, column].sum() > 0, column
    if _params(name).clutch_law != "locked":
        assert 0 < stats[:, S_OVERRUN].sum() < stats[:, S_COUNT].sum()


def test_one_step_agrees_to_a_few_ulp():
    """Before the rattle amplifies it, the difference between the two compiled loops is that of rounding."""
    p = _params("displacement")
    v = pack(p)
    x0 = _members(p)
    _, _, states, _, _ = _ensemble(p, x0, 1, 0)
    for k in range(N_MEMBERS):
        _, x, _ = _single(p, x0[k], 1, 0)
        _assert_close(states[k:k + 1], x[None, :], v, rtol=1e-14)


def test_a_member_that_blows_up_stops_alone():
    """With a lowered mesh bound some members blow up, each at the step the single-state kernel reports, with
    its state after that step, its statistics before it and NaN Poincare points after it; the others are bit
    for bit those of a run in which the failing members were replaced by surviving ones (same lanes)."""
    p = _params("displacement")
    v = pack(p)
    x0 = _members(p)
    n_skip, n_record = SKIP_PERIODS * N_PER_PERIOD, RECORD_PERIODS * N_PER_PERIOD
    v[P_BOUND12] = 150e-6  # m; the members' largest pair-12 deflections spread over about 100-200 um
    _, codes, states, stats, sections = _ensemble(p, x0, n_skip, n_record, v=v, sections=1)
    failed = np.flatnonzero(codes < 0)
    assert 0 < len(failed) < N_MEMBERS, codes
    assert len(set(codes[failed])) > 1, "members fail at different steps"
    for k in range(N_MEMBERS):
        code, x, single_stats = _single(p, x0[k], n_skip, n_record, v=v)
        assert codes[k] == min(code, K.OK)
        _assert_close(states[k:k + 1], x[None, :], v)
        np.testing.assert_allclose(stats[k], single_stats, rtol=RTOL, atol=1e-12)
        if code < 0 and -code <= (COMMON_PERIODS - START_PERIOD) * N_PER_PERIOD:
            assert np.all(np.isnan(sections[0, k]))
        else:
            assert np.all(np.isfinite(sections[0, k]))
    survivor = int(np.flatnonzero(codes == K.OK)[0])
    replaced = x0.copy()
    replaced[failed] = x0[survivor]
    _, codes_ok, states_ok, stats_ok, sections_ok = _ensemble(p, replaced, n_skip, n_record, v=v, sections=1)
    assert np.all(codes_ok == K.OK)
    others = codes == K.OK
    np.testing.assert_array_equal(states[others], states_ok[others])
    np.testing.assert_array_equal(stats[others], stats_ok[others])
    np.testing.assert_array_equal(sections[:, others], sections_ok[:, others])


def test_statistics_accumulate_over_calls_and_an_empty_ensemble_runs():
    """Two calls of half the record each give the record of one call (stats accumulate, as integrate_point's)."""
    p = _params("velocity")
    x0 = _members(p)
    half = RECORD_PERIODS * N_PER_PERIOD // 2
    _, _, whole, whole_stats, _ = _ensemble(p, x0, 0, 2 * half)
    tab, omega_m1, omega_m2, h = _grid(p)
    v = pack(p)
    states, stats = x0.copy(), np.zeros((N_MEMBERS, S_SIZE))
    j = START_PERIOD * N_PER_PERIOD
    for _ in range(2):
        j, _ = integrate_ensemble(states, tab, j, h, omega_m1, omega_m2, 0, half, v[P_TD], v[P_TL], v, stats=stats)
    _assert_close(states, whole, v)  # each call converts to and from relative coordinates: rounding
    np.testing.assert_allclose(stats, whole_stats, rtol=RTOL, atol=1e-12)
    empty = np.empty((0, N_STATES))
    j, codes = integrate_ensemble(empty, tab, 0, h, omega_m1, omega_m2, 10, 10, v[P_TD], v[P_TL], v)
    assert j == 20 and codes.shape == (0,)


def test_bad_arguments_name_themselves():
    p = _params("displacement")
    tab, omega_m1, omega_m2, h = _grid(p)
    v = pack(p)
    states = _members(p)
    with pytest.raises(ValueError, match="states must be a float64 array"):
        integrate_ensemble(states[:, :6].copy(), tab, 0, h, omega_m1, omega_m2, 1, 0, v[P_TD], v[P_TL], v)
    with pytest.raises(ValueError, match="stats must have the shape"):
        integrate_ensemble(states, tab, 0, h, omega_m1, omega_m2, 1, 0, v[P_TD], v[P_TL], v,
                           stats=np.zeros((S_SIZE, N_MEMBERS)))
    with pytest.raises(ValueError, match="clutch_law = 'sprag'"):
        sprag = pack(Parameters(clutch_law="sprag"))
        integrate_ensemble(states, tab, 0, h, omega_m1, omega_m2, 1, 0, v[P_TD], v[P_TL], sprag)


# ---- the entry point of the analyses: ConstantSpeed.advance_ensemble ----

@pytest.fixture(scope="module")
def speed():
    return StepGrid(Parameters(), SweepSettings()).at(1.5)


def test_advance_ensemble_rows_are_the_sweep_point_rows(speed):
    """Each member's metrics row is the row ConstantSpeed.record gives for its start, its Poincare points the
    states advance leaves at the common-period boundaries, and the period index runs on."""
    p = speed.grid.params
    rng = np.random.default_rng(3)
    x0 = np.tile(static_state(p), (5, 1))
    x0[:, 6:] += rng.uniform(-20.0, 20.0, (5, 6))
    states = x0.copy()
    start = 3
    run = speed.advance_ensemble(states, 2 * speed.q, period_index=start, record_periods=speed.q, sections=True)
    assert run.period_index == start and run.sections.shape == (2, 5, N_STATES)
    assert not run.blown_up.any() and np.all(np.isnan(run.blow_up_time_s))
    v = speed.grid.vector
    for k in range(5):
        carry = Carry(state=x0[k].copy(), period_index=start)
        speed.to_common_boundary(carry)
        _assert_close(run.sections[0, k:k + 1], carry.state[None, :], v)
        speed.advance(carry, speed.q)
        _assert_close(run.sections[1, k:k + 1], carry.state[None, :], v)
        carry = Carry(state=x0[k].copy(), period_index=start)
        expected = speed.record(carry, speed.q, skip_periods=speed.q)
        got = run.metrics(k)
        assert got.keys() == expected.keys()
        for key, value in expected.items():
            assert got[key] == pytest.approx(value, rel=RTOL, abs=1e-12), (k, key)
        _assert_close(states[k:k + 1], carry.state[None, :], v)


def test_reduced_coordinates_are_the_shooting_map(speed):
    """Members in the 10 reduced coordinates step as the shooting's period map (reduced_map) steps them."""
    v = speed.grid.vector
    rng = np.random.default_rng(5)
    y0 = np.tile(reduced_state(static_state(speed.grid.params), v), (5, 1))
    y0[:, [0, 4]] += rng.uniform(-150e-6, 150e-6, (5, 2))  # the mesh deflections (m) ...
    y0[:, [5, 9]] += rng.uniform(-150e-6, 150e-6, (5, 2)) * speed.grid.omega_n  # ... and their rates (m/s)
    ys = y0.copy()
    run = speed.advance_ensemble(ys, speed.q, sections=True)
    assert run.sections.shape == (1, 5, 10) and not run.blown_up.any()
    np.testing.assert_array_equal(run.sections[0], ys)
    expected = y0.copy()
    for y in expected:
        assert speed.reduced_map(y, speed.q * speed.n, np.empty((10, 0))) == 0
    err = np.max(np.abs(ys - expected), axis=0) / np.max(np.abs(expected), axis=0)
    assert np.all(err <= RTOL), err


def test_advance_ensemble_refuses_bad_input(speed):
    states = np.tile(static_state(speed.grid.params), (2, 1))
    with pytest.raises(ValueError, match=r"record_periods = 5 is out of range: allowed 0 \.\. periods = 4"):
        speed.advance_ensemble(states, 4, record_periods=5)
    with pytest.raises(ValueError, match="periods = -1 is out of range"):
        speed.advance_ensemble(states, -1)
    with pytest.raises(ValueError, match=f"period_index = {speed.q} is out of range"):
        speed.advance_ensemble(states, 1, period_index=speed.q)
    with pytest.raises(ValueError, match="states must have the shape"):
        speed.advance_ensemble(states[:, :8], 1)
    run = speed.advance_ensemble(states, 1)
    with pytest.raises(ValueError, match="no statistics"):
        run.metrics(0)


_UNCOMPILED = """
import json, math, numpy as np
from twospeed import Parameters
from twospeed.core.ensemble import integrate_ensemble
from twospeed.core.excitation import excitation_table
from twospeed.core.statistics import S_SIZE
from twospeed.model.equations import P_TD, P_TL, pack, static_state
p = Parameters(torque_drive_Nm=100.0, ste_amplitude_1_m=40e-6, ste_amplitude_2_m=40e-6, clutch_law="{law}")
v = pack(p)
omega_m1 = {omega_h} * p.derived.omega_n_rad_s
tab = excitation_table(16, 16, 95.0 / 80.0, v)
states = np.tile(static_state(p), (3, 1))
states[:, 6:] += np.array([[3.0, -4.0, 6.0, -6.0, 2.0, -3.0]]) * np.array([[0.5], [1.0], [2.0]])
stats = np.zeros((3, S_SIZE))
j, codes = integrate_ensemble(states, tab, 40, 2.0 * math.pi / (16 * omega_m1), omega_m1, omega_m1 * 95.0 / 80.0,
                              32, 32, v[P_TD], v[P_TL], v, stats=stats)
print(json.dumps([j, codes.tolist(), states.tolist(), stats.tolist()]))
"""


@pytest.mark.parametrize("law", ["displacement", "locked"])
def test_same_code_runs_uncompiled(law):
    """NUMBA_DISABLE_JIT=1 runs the ensemble kernel as plain Python; the results agree with the compiled ones."""
    script = _UNCOMPILED.format(law=law, omega_h=OMEGA_H)
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    run = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True)
    j_py, codes_py, states_py, stats_py = json.loads(run.stdout)
    scope: dict = {}
    exec(script.replace("print(json.dumps([j, codes.tolist(), states.tolist(), stats.tolist()]))", ""), scope)
    assert j_py == scope["j"] and codes_py == scope["codes"].tolist()
    v = pack(Parameters(clutch_law=law))
    _assert_close(np.array(states_py), scope["states"], v, rtol=1e-12)
    np.testing.assert_allclose(stats_py, scope["stats"], rtol=1e-10, atol=1e-15)
