"""The optimized constant-speed kernels against a straightforward evaluation.

The oracle steps the absolute six-body state with classical RK4, calling the
plain-Python right-hand side :func:`twospeed.model.equations.rhs_py` with the
excitation evaluated directly by :func:`twospeed.model.equations.pair_excitation_py` at
each stage's phase - no table, no relative coordinates, no specialised clutch
law. The kernels must agree with it to 1e-9 relative over short runs (a few
hundred steps, too short for any sensitivity to rounding to grow) in which
contact loss, back-flank contact and clutch overrunning all occur.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys

import numpy as np
import pytest

from twospeed import Parameters
from twospeed.core import kernels as K
from twospeed.core import shooting as S
from twospeed.core.excitation import N_EXC, excitation_12, excitation_34, excitation_table
from twospeed.core.metrics import new_statistics, point_metrics
from twospeed.model.equations import (
    P_B12,
    P_B34,
    P_BOUND12,
    P_ENGAGEMENT,
    P_RATCHET,
    P_RB1,
    P_RB2,
    P_RB3,
    P_RB4,
    P_TD,
    P_TL,
    P_WINDUP_REF,
    engaged_py,
    forces_py,
    pack,
    pair_excitation_py,
    rhs_py,
    static_state,
)
from twospeed.model.parameters import ENGAGEMENT_RULES

RTOL = 1e-9
N_PER_PERIOD = 32
COMMON_PERIODS = 16  # z_3 / z_2 = 95 / 80 = 19 / 16
MESH_RATIO = 95.0 / 80.0
OMEGA_H = 0.9
START_PERIOD = 5  # start mid-table ...
RUN_PERIODS = 14  # ... and run across its wrap-around

CASES = {
    "displacement": dict(clutch_law="displacement"),
    "velocity": dict(clutch_law="velocity"),
    "locked": dict(clutch_law="locked"),
    "power-law clutch": dict(clutch_law="displacement", clutch_exponent_a=1.3, clutch_exponent_b=0.7,
                             clutch_exponent_c=0.5),
    "unbalanced load": dict(clutch_law="displacement", torque_load_Nm=1.05 * 1000.0 * (80 / 65) * (110 / 95)),
    "sprag": dict(clutch_law="sprag"),
    "power-law velocity clutch": dict(clutch_law="velocity", clutch_exponent_a=1.3, clutch_exponent_b=0.7,
                                      clutch_exponent_c=0.5),
}
#: The shooting map serves the constant-speed sweeps, which reject the sprag law (its ratchet is torque-driven).
SHOOTING_CASES = [name for name in CASES if CASES[name]["clutch_law"] != "sprag"]


def _params(name: str) -> Parameters:
    # light load, large transmission error: the meshes rattle through the dead zone onto the back flanks
    return Parameters(torque_drive_Nm=100.0, ste_amplitude_1_m=40e-6, ste_amplitude_2_m=40e-6, **CASES[name])


def _start_state(p: Parameters) -> np.ndarray:
    """Static state with the clutch slackened to an overrun and a kick on every body."""
    x = static_state(p)
    slack = x[2] - x[3] + 2e-4  # rad: windup -2e-4, the shafts and mesh 34 as at rest
    v = pack(p)
    x[3:5] += slack
    x[5] += slack * v[P_RB3] / v[P_RB4]
    x[6:] += np.array([3.0, -4.0, 6.0, -6.0, 2.0, -3.0])  # rad/s
    return x


def _grid(p: Parameters):
    omega_m1 = OMEGA_H * p.derived.omega_n_rad_s
    h = 2.0 * math.pi / (N_PER_PERIOD * omega_m1)
    return omega_m1, omega_m1 * MESH_RATIO, h


def _excitation(v, psi1, psi2, omega_m1, omega_m2):
    return pair_excitation_py(v, 0, psi1, omega_m1), pair_excitation_py(v, 1, psi2, omega_m2)


def _oracle(p: Parameters, x0: np.ndarray, first_step: int, n_steps: int):
    """Absolute states after each step, the excitation at each step's end and the clutch spring's zero (rad).

    Straightforward RK4; under the sprag law the spring's zero follows the windup down after every step
    that ends overrunning (the ratchet of docs/model.md).
    """
    v = pack(p)
    omega_m1, omega_m2, h = _grid(p)
    dpsi = math.pi / N_PER_PERIOD  # pair-12 phase per half step

    def f(x, half_steps):
        exc1, exc2 = _excitation(v, dpsi * half_steps, MESH_RATIO * dpsi * half_steps, omega_m1, omega_m2)
        return rhs_py(x, exc1, exc2, v, v[P_TD], v[P_TL])

    x = x0.copy()
    states, excitations, zeros = [], [], []
    for i in range(n_steps):
        j = 2 * (first_step + i)
        k1 = f(x, j)
        k2 = f(x + 0.5 * h * k1, j + 1)
        k3 = f(x + 0.5 * h * k2, j + 1)
        k4 = f(x + h * k3, j + 2)
        x = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        if v[P_RATCHET] and x[2] - x[3] < v[P_WINDUP_REF]:
            v[P_WINDUP_REF] = x[2] - x[3]
        states.append(x)
        excitations.append(_excitation(v, dpsi * (j + 2), MESH_RATIO * dpsi * (j + 2), omega_m1, omega_m2))
        zeros.append(v[P_WINDUP_REF])
    return np.array(states), excitations, np.array(zeros)


def _relative(states: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Columns the physics depends on: DTEs, shaft twists, windup (and rates), plus gear 1."""
    th, w = states[:, :6], states[:, 6:]
    cols = []
    for a in (th, w):
        cols += [v[P_RB1] * a[:, 0] - v[P_RB2] * a[:, 1], a[:, 1] - a[:, 2], a[:, 2] - a[:, 3],
                 a[:, 3] - a[:, 4], v[P_RB3] * a[:, 4] - v[P_RB4] * a[:, 5], a[:, 0]]
    return np.array(cols).T


def _assert_close(actual: np.ndarray, expected: np.ndarray, rtol: float = RTOL):
    scale = np.max(np.abs(expected), axis=0)
    err = np.max(np.abs(actual - expected), axis=0) / scale
    assert np.all(err <= rtol), f"relative errors per column: {err}"


@pytest.fixture(scope="module")
def runs():
    """The oracle trajectory of every case, computed once."""
    out = {}
    for name in CASES:
        p = _params(name)
        out[name] = _oracle(p, _start_state(p), START_PERIOD * N_PER_PERIOD, RUN_PERIODS * N_PER_PERIOD)
    return out


def _table(p: Parameters) -> np.ndarray:
    return excitation_table(N_PER_PERIOD, COMMON_PERIODS, MESH_RATIO, pack(p))


def _excitation_table(p: Parameters) -> K.ExcitationTable:
    """The kernels' excitation of the runs: the table from the start step on, at the runs' mesh frequencies."""
    omega_m1, omega_m2, _ = _grid(p)
    return K.ExcitationTable(_table(p), START_PERIOD * N_PER_PERIOD, omega_m1, omega_m2)


def test_excitation_table_equals_direct_evaluation():
    p = _params("displacement")
    v = pack(p)
    tab = _table(p)
    assert tab.shape == (2 * N_PER_PERIOD * COMMON_PERIODS, N_EXC)
    dpsi = math.pi / N_PER_PERIOD
    direct = np.array([
        [*excitation_12(dpsi * j, 1.0, v), *excitation_34(MESH_RATIO * dpsi * j, 1.0, v)]
        for j in range(tab.shape[0])
    ])
    _assert_close(tab, direct, rtol=1e-13)


@pytest.mark.parametrize("name", list(CASES))
def test_history_equals_straightforward_rk4(name, runs):
    p = _params(name)
    v = pack(p)
    omega_m1, omega_m2, h = _grid(p)
    states, excitations, zeros = runs[name]
    n_steps = len(states)
    x = _start_state(p)
    out = np.empty((n_steps, 12))
    code = K.integrate_history(x, v, _excitation_table(p), h_s=h, history=out)
    assert code == (START_PERIOD + RUN_PERIODS) % COMMON_PERIODS * N_PER_PERIOD
    np.testing.assert_array_equal(x, out[-1])
    _assert_close(_relative(out, v), _relative(states, v))

    # the run covers every branch of the nonlinearities
    q12 = np.array([v[P_RB1] * s[0] - v[P_RB2] * s[1] - e[0][1] for s, e in zip(states, excitations)])
    q34 = np.array([v[P_RB3] * s[4] - v[P_RB4] * s[5] - e[1][1] for s, e in zip(states, excitations)])
    for q, b in ((q12, v[P_B12]), (q34, v[P_B34])):
        assert np.any(q > b) and np.any(np.abs(q) <= b) and np.any(q < -b)
    windup, windup_rate = states[:, 2] - states[:, 3] - zeros, states[:, 8] - states[:, 9]
    law = p.clutch_law
    if law == "velocity":
        assert np.any(windup_rate > 0) and np.any(windup_rate <= 0)
    else:  # engaged and overrunning (locked: the spring pulls both ways)
        assert np.any(windup > 0) and np.any(windup <= 0 if law != "sprag" else zeros < 0)
    if law == "sprag":
        assert zeros[-1] < 0.0 and v[P_WINDUP_REF] == pytest.approx(zeros[-1], rel=RTOL)  # the ratchet moved


def _oracle_metrics(p: Parameters, states, excitations, zeros):
    v = pack(p)
    f1, f2 = [], []
    for s, (e1, e2), zero in zip(states, excitations, zeros):
        v[P_WINDUP_REF] = zero
        f12, f34, *_ = forces_py(s, e1, e2, v)
        f1.append(f12)
        f2.append(f34)
    f1, f2 = np.array(f1), np.array(f2)
    dte1 = v[P_RB1] * states[:, 0] - v[P_RB2] * states[:, 1]
    dte2 = v[P_RB3] * states[:, 4] - v[P_RB4] * states[:, 5]
    q12 = dte1 - np.array([e[0][1] for e in excitations])
    q34 = dte2 - np.array([e[1][1] for e in excitations])
    windup, windup_rate = states[:, 2] - states[:, 3] - zeros, states[:, 8] - states[:, 9]
    rule = ENGAGEMENT_RULES[int(v[P_ENGAGEMENT])]
    engaged = np.array([engaged_py(rule, d, dd) for d, dd in zip(windup, windup_rate)])
    static1, static2 = p.derived.static_force_N
    return {
        "rms_dte1_um": np.sqrt(np.mean(dte1**2)) * 1e6, "odte1_um": np.std(dte1) * 1e6,
        "rms_dte2_um": np.sqrt(np.mean(dte2**2)) * 1e6, "odte2_um": np.std(dte2) * 1e6,
        "rms_windup_mrad": np.sqrt(np.mean(windup**2)) * 1e3, "osc_windup_mrad": np.std(windup) * 1e3,
        "kv1": f1.max() / static1, "kv2": f2.max() / static2,
        "min_force1_N": f1.min(), "min_force2_N": f2.min(),
        "contact_loss1": np.mean(np.abs(q12) <= v[P_B12]), "contact_loss2": np.mean(np.abs(q34) <= v[P_B34]),
        "back_contact1": np.mean(q12 < -v[P_B12]), "back_contact2": np.mean(q34 < -v[P_B34]),
        "overrun": np.mean(~engaged),
    }


@pytest.mark.parametrize("name", list(CASES))
def test_point_statistics_equal_straightforward_rk4(name, runs):
    p = _params(name)
    v = pack(p)
    omega_m1, omega_m2, h = _grid(p)
    states, excitations, zeros = runs[name]
    n_skip = 4 * N_PER_PERIOD
    x = _start_state(p)
    stats = new_statistics()
    code = K.integrate_point(x, v, _excitation_table(p), steps=K.Steps(h, n_skip, len(states) - n_skip),
                             statistics=stats)
    assert code >= 0
    got = point_metrics(stats, p, OMEGA_H)
    expected = _oracle_metrics(p, states[n_skip:], excitations[n_skip:], zeros[n_skip:])
    for key, value in expected.items():
        assert got[key] == pytest.approx(value, rel=RTOL, abs=1e-12), key
    assert 0 < got["contact_loss1"] < 1 and got["back_contact1"] > 0


def test_blow_up_reports_the_step_and_its_state(runs):
    p = _params("displacement")
    v = pack(p)
    omega_m1, omega_m2, h = _grid(p)
    states, excitations, _ = runs["displacement"]
    q12 = np.abs([v[P_RB1] * s[0] - v[P_RB2] * s[1] - e[0][1] for s, e in zip(states, excitations)])
    v[P_BOUND12] = 0.5 * q12.max()
    failing = int(np.argmax(q12 > v[P_BOUND12]))
    x = _start_state(p)
    code = K.integrate_point(x, v, _excitation_table(p), steps=K.Steps(h, 0, len(states)),
                             statistics=new_statistics())
    assert code == -(1 + failing)
    _assert_close(_relative(x[None, :], v), _relative(states[failing:failing + 1], v))


TANGENT_STEPS = 3 * N_PER_PERIOD  # short: a finite difference across a switching event of a stage is no slope


@pytest.mark.parametrize("name", SHOOTING_CASES)
def test_shooting_map_is_the_oracle_and_its_tangent_the_finite_difference(name, runs):
    """chain_period (reduced coordinates) against the oracle, and its propagated Jacobian against central
    differences: perturbations of 1e-7 of each coordinate's range give a rounding error of about
    1e-16 / 1e-7 = 1e-9 of the Jacobian's scale, so 1e-5 leaves margin while any wrong slope (a missing
    exponent factor, a branch of a clutch law) is off by order one."""
    p = _params(name)
    v = pack(p)
    omega_m1, omega_m2, h = _grid(p)
    states, excitations, _ = runs[name]
    y0 = S.reduced_state(_start_state(p), v)
    y = y0.copy()
    table = _excitation_table(p)
    assert S.chain_period(y, v, table, h_s=h, n_steps=len(states), sens=np.empty((10, 0)), ncol=0) == 0
    reduced = np.array([S.reduced_state(x, v) for x in states])
    assert np.all(np.abs(y - reduced[-1]) <= RTOL * np.abs(reduced).max(axis=0))

    y = y0.copy()
    jac = np.eye(10)
    assert S.chain_period(y, v, table, h_s=h, n_steps=TANGENT_STEPS, sens=jac, ncol=10) == 0
    ranges = np.ptp(reduced[:TANGENT_STEPS], axis=0)
    fd = np.empty_like(jac)
    for col in range(10):
        e = np.zeros(10)
        e[col] = 1e-7 * ranges[col]
        ends = []
        for sign in (1.0, -1.0):
            ys = y0 + sign * e
            assert S.chain_period(ys, v, table, h_s=h, n_steps=TANGENT_STEPS, sens=np.empty((10, 0)), ncol=0) == 0
            ends.append(ys)
        fd[:, col] = (ends[0] - ends[1]) / (2 * e[col])
    scaled = lambda a: a * ranges[None, :] / ranges[:, None]  # noqa: E731
    assert np.max(np.abs(scaled(fd - jac))) < 1e-5 * np.max(np.abs(scaled(jac)))
    # the run crosses the switching surfaces whose slopes the tangent carries
    q12 = np.array([v[P_RB1] * s[0] - v[P_RB2] * s[1] - e[0][1] for s, e in zip(states[:TANGENT_STEPS],
                                                                              excitations[:TANGENT_STEPS])])
    assert np.any(np.abs(q12) > v[P_B12]) and np.any(np.abs(q12) <= v[P_B12])
    column = 7 if CASES[name]["clutch_law"] == "velocity" else 2
    switch = np.concatenate([[y0[column]], reduced[:TANGENT_STEPS, column]])
    assert CASES[name]["clutch_law"] == "locked" or (np.any(switch > 0) and np.any(switch <= 0))


_UNCOMPILED = """
import json, math, numpy as np
from twospeed import Parameters
from twospeed.core import kernels as K
from twospeed.core.excitation import excitation_table
from twospeed.model.equations import pack, static_state
from twospeed.core.metrics import new_statistics
p = Parameters(torque_drive_Nm=100.0, ste_amplitude_1_m=40e-6, ste_amplitude_2_m=40e-6, clutch_law={law!r})
v = pack(p)
x = static_state(p)
x[6:] += np.array([3.0, -4.0, 6.0, -6.0, 2.0, -3.0])
om = {omega_h} * p.derived.omega_n_rad_s
stats = new_statistics()
code = K.integrate_point(x, v, K.ExcitationTable(excitation_table(32, 16, 95 / 80, v), 160, om, om * 95 / 80),
                         steps=K.Steps(2 * math.pi / (32 * om), 64, 64), statistics=stats)
print(json.dumps([code, list(x), list(stats)]))
"""


@pytest.mark.parametrize("law", ["displacement", "velocity"])
def test_same_code_runs_uncompiled(law):
    """NUMBA_DISABLE_JIT=1 runs the kernels as plain Python; the results agree with the compiled ones."""
    script = _UNCOMPILED.format(law=law, omega_h=OMEGA_H)
    env = dict(os.environ, NUMBA_DISABLE_JIT="1")
    run = subprocess.run([sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True)
    code_py, x_py, stats_py = json.loads(run.stdout)
    scope: dict = {}
    exec(script.replace("print(json.dumps([code, list(x), list(stats)]))", ""), scope)
    assert code_py == scope["code"]
    v = pack(Parameters(clutch_law=law))
    _assert_close(_relative(np.array([x_py]), v), _relative(scope["x"][None, :], v), rtol=1e-12)
    np.testing.assert_allclose(stats_py, scope["stats"], rtol=1e-10, atol=1e-15)


_FIRST_CALLS = {
    "sweep kernel first": "",
    "coordinate kernels first": ("from twospeed.core import shooting as S\n"
                                 "S.absolute_state(S.reduced_state(x, v), v, 0.0, 0.0)\n"),
}


@pytest.mark.slow
def test_compiled_results_do_not_depend_on_which_kernel_compiled_first(tmp_path):
    """Two fresh numba caches, the shooting's coordinate kernels compiled before the sweep kernel or after:
    the sweep kernel's state and statistics agree bit for bit.

    numba compiles a helper that states no fastmath flags with those of the first caller that needs it, and
    caches that; the helpers the contracted loops call (:mod:`twospeed.core.kernels` docstring) state their own.
    The same code on the same input gives the same bits, so the comparison is exact.
    """
    body = _UNCOMPILED.format(law="displacement", omega_h=OMEGA_H)
    body = body.replace("stats = new_statistics()", "{first}stats = new_statistics()")
    body = body.replace("print(json.dumps([code, list(x), list(stats)]))",
                        "print(json.dumps([code, [float(a).hex() for a in x], [float(a).hex() for a in stats]]))")
    outputs = {}
    for name, first in _FIRST_CALLS.items():
        env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / name.split()[0]))
        run = subprocess.run([sys.executable, "-c", body.replace("{first}", first)], env=env, capture_output=True,
                             text=True, check=True)
        outputs[name] = json.loads(run.stdout)
    assert outputs["sweep kernel first"] == outputs["coordinate kernels first"]
