"""The torque-driven kernels of twospeed.core.drive against the plain-Python oracle (no FMU involved).

The oracle steps the equations of twospeed.model.equations (rhs_py, forces_py, the
excitation from cos((i + 1) psi - phi_i)) with a straightforward RK4 in
absolute angles, ratchets the sprag clutch's spring zero after every step and
takes the samples of the window statistics from every step's end. The
compiled loop agrees with it to rounding (fused multiply-add, the
angle-addition harmonics): 1e-9 relative is the tested bound, counts exactly.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from twospeed import Parameters
from twospeed.core import drive as D
from twospeed.core import statistics as ST
from twospeed.core.excitation import ROTATION_SERIES_MAX_RAD
from twospeed.core.model_constants import mesh_array
from twospeed.core.statistics import rms_oscillating_mean
from twospeed.core.step_rule import step_size_s
from twospeed.model.eigen import highest_frequency_rad_s
from twospeed.model.equations import (
    P_B12,
    P_B34,
    P_BOUND12,
    P_BOUND34,
    P_BOUND_WINDUP,
    P_ENGAGEMENT,
    P_RATCHET,
    P_RB1,
    P_RB2,
    P_RB3,
    P_RB4,
    P_WINDUP_REF,
    P_Z1,
    P_Z3,
    engaged_py,
    forces_py,
    pack,
    pair_excitation_py,
    rhs_py,
    static_state,
)
from twospeed.model.parameters import CLUTCH_LAWS, ENGAGEMENT_RULES

N_BODIES_PER_HALF = 6  # the state is six angles, then six speeds


def _excitations_py(x, v):
    z1, z3 = v[P_Z1], v[P_Z3]
    return pair_excitation_py(v, 0, z1 * x[0], z1 * x[6]), pair_excitation_py(v, 1, z3 * x[4], z3 * x[10])


def _rhs_absolute_py(x, v, td, tl):
    exc1, exc2 = _excitations_py(x, v)
    return rhs_py(x, exc1, exc2, v, td, tl)


def _rk4_py(x, h, v, td, tl):
    k1 = _rhs_absolute_py(x, v, td, tl)
    k2 = _rhs_absolute_py(x + 0.5 * h * k1, v, td, tl)
    k3 = _rhs_absolute_py(x + 0.5 * h * k2, v, td, tl)
    k4 = _rhs_absolute_py(x + h * k3, v, td, tl)
    return x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)


def _sample_py(x, v):
    """Mesh forces, deflections, DTEs, windup and clutch engagement at the end of a step."""
    exc1, exc2 = _excitations_py(x, v)
    f12, f34, _, _, _ = forces_py(x, exc1, exc2, v)
    dte1 = v[P_RB1] * x[0] - v[P_RB2] * x[1]
    dte2 = v[P_RB3] * x[4] - v[P_RB4] * x[5]
    windup = x[2] - x[3] - v[P_WINDUP_REF]
    engaged = engaged_py(ENGAGEMENT_RULES[int(v[P_ENGAGEMENT])], windup, x[8] - x[9])
    return {"f1": f12, "f2": f34, "q1": dte1 - exc1[1], "q2": dte2 - exc2[1], "dte1": dte1, "dte2": dte2,
            "windup": windup, "engaged": engaged}


def _run_py(x, h, n, v, td, tl):
    """The oracle: n RK4 steps with the sprag ratchet; (state, v, samples, failing step or None)."""
    x, v = x.copy(), v.copy()
    samples = []
    for i in range(n):
        x = _rk4_py(x, h, v, td, tl)
        if v[P_RATCHET] and x[2] - x[3] < v[P_WINDUP_REF]:
            v[P_WINDUP_REF] = x[2] - x[3]
        s = _sample_py(x, v)
        if not (abs(s["q1"]) <= v[P_BOUND12] and abs(s["q2"]) <= v[P_BOUND34] and s["windup"] <= v[P_BOUND_WINDUP]
                and np.isfinite(x).all()):
            return x, v, samples, i
        samples.append(s)
    return x, v, samples, None


def _communication_step(x, h, n, td, tl, v, acc, out, window):
    """One compiled communication step as the FMU calls it: (code, model, buffers); the model of v."""
    model, buffers = D.drive_model(v), (np.zeros(D.BACKUP_SIZE), acc, out)
    code = D.communication_step(x, np.array([td, tl]), window, model, buffers, h, n)
    return code, model, buffers


def _fresh_buffers():
    return {"statistics": np.zeros(D.S_SIZE), "instant": np.zeros(D.O_SIZE)}


def _start(p, v, omega_h, offset=0.3):
    x = static_state(p)
    x[6:] = D.rigid_speeds(v, omega_h * p.derived.omega_n_rad_s / p.teeth_1)
    x[:6] += offset * D.speed_ratios(v)
    return x


@pytest.fixture(scope="module")
def model():
    p = Parameters()
    v = pack(p)
    x = static_state(p)
    x[6:] = D.rigid_speeds(v, 150.0)
    x[:6] += 0.3 * D.speed_ratios(v)  # rigid rotation to phases away from 0
    return p, v, x


def test_advance_matches_the_python_oracle(model):
    p, v, x0 = model
    h = 1e-5
    x = x0.copy()
    ref = x0.copy()
    acc = np.zeros(D.S_SIZE)
    out = np.zeros(D.O_SIZE)
    assert D.advance(x, v, (1100.0, 1400.0), h_s=h, n_steps=5, statistics=acc, instant=out) == 0
    for _ in range(5):
        ref = _rk4_py(ref, h, v, 1100.0, 1400.0)
    np.testing.assert_allclose(x, ref, rtol=1e-12, atol=1e-15)
    assert acc[ST.S_COUNT] == 5
    assert out[D.O_DTE12] == pytest.approx(v[0] * x[0] - v[1] * x[1], rel=1e-12)


def test_rigid_speed_obeys_the_torque_imbalance_exactly(model):
    p, v, x0 = model
    x = x0.copy()
    w = D.mean_speed_weights(v)
    i_eff = D.effective_inertia_kgm2(v)
    r4 = D.speed_ratios(v)[5]
    acc, out = np.zeros(D.S_SIZE), np.zeros(D.O_SIZE)
    start = D.mean_speed_rad_s(x, w)
    h, n = 1e-5, 2000
    assert D.advance(x, v, (1200.0, 1300.0), h_s=h, n_steps=n, statistics=acc, instant=out) == 0
    expected = start + (1200.0 - r4 * 1300.0) / i_eff * h * n
    assert D.mean_speed_rad_s(x, w) == pytest.approx(expected, rel=1e-12)


def test_step_size_follows_model_md_and_is_capped_at_low_speed():
    p = Parameters()
    w_max = highest_frequency_rad_s(p)
    omega_n = p.derived.omega_n_rad_s
    for omega_h in (0.1, 0.5, 1.0, 2.5):
        om = omega_h * omega_n
        n = max(64, math.ceil(32 * w_max / om - 1e-9))
        assert step_size_s(om, w_max) == pytest.approx(2 * math.pi / (n * om), rel=1e-15)
    cap = 2 * math.pi / (32 * w_max)
    assert step_size_s(0.0, w_max) == cap and step_size_s(1e-3, w_max) <= cap
    assert step_size_s(-500.0, w_max) == step_size_s(500.0, w_max)


def test_blow_up_returns_the_failing_step(model):
    p, v, x0 = model
    x = x0.copy()
    out = np.full(D.O_SIZE, 7.0)
    code = D.advance(x, v, (1e10, 0.0), h_s=1e-5, n_steps=100, statistics=np.zeros(D.S_SIZE), instant=out)
    assert code < 0 and (out == 7.0).all()


# power loss (negative driving torque: overrun, contact loss, back-flank contact) and a resonant case, every law
LAW_CASES = [
    *[pytest.param(dict(clutch_law=law), -3000.0, 0.0, 1.0, 300, id=f"{law}-power-loss") for law in CLUTCH_LAWS],
    *[pytest.param(dict(clutch_law=law, stiffness_variation=1.0, ste_amplitude_1_m=3e-5, ste_amplitude_2_m=3e-5),
                   200.0, 0.2, 0.9, 150, id=f"{law}-resonant") for law in CLUTCH_LAWS],
    pytest.param(dict(clutch_law="sprag", clutch_exponent_a=1.5, clutch_exponent_b=0.7, clutch_exponent_c=0.5),
                 -10000.0, 0.0, 1.0, 300, id="sprag-power-law"),
    pytest.param(dict(clutch_law="velocity", clutch_exponent_c=1.0), 200.0, 0.5, 1.0, 150, id="velocity-power-law"),
]


@pytest.mark.parametrize(("changes", "torque_drive", "load_fraction", "omega_h", "n"), LAW_CASES)
def test_advance_and_window_statistics_match_the_oracle(changes, torque_drive, load_fraction, omega_h, n):
    p = Parameters(**changes)
    v = pack(p)
    x0 = _start(p, v, omega_h)
    h = step_size_s(p.teeth_1 * x0[6], highest_frequency_rad_s(p))
    tl = load_fraction * p.derived.torque_load_Nm
    ref, v_ref, samples, failed = _run_py(x0, h, n, v, torque_drive, tl)
    assert failed is None
    x, vk = x0.copy(), v.copy()
    acc, out = np.zeros(D.S_SIZE), np.zeros(D.O_SIZE)
    assert D.advance(x, vk, (torque_drive, tl), h_s=h, n_steps=n, statistics=acc, instant=out) == 0
    scale = np.abs(np.concatenate([x0, ref])).reshape(2, -1).max(axis=0)
    np.testing.assert_allclose(x, ref, rtol=0, atol=1e-9 * scale.max())
    np.testing.assert_allclose(x[6:], ref[6:], rtol=1e-9)
    assert vk[P_WINDUP_REF] == pytest.approx(v_ref[P_WINDUP_REF], rel=1e-9, abs=1e-15)
    if changes["clutch_law"] == "sprag" and torque_drive < 0:
        assert vk[P_WINDUP_REF] < 0.0  # the ratchet moved
    # counts exactly, statistics to rounding
    assert acc[ST.S_COUNT] == n
    assert acc[ST.S_LOSS12] == sum(abs(s["q1"]) <= v[P_B12] for s in samples)
    assert acc[ST.S_LOSS34] == sum(abs(s["q2"]) <= v[P_B34] for s in samples)
    assert acc[ST.S_BACK12] == sum(s["q1"] < -v[P_B12] for s in samples)
    assert acc[ST.S_BACK34] == sum(s["q2"] < -v[P_B34] for s in samples)
    assert acc[ST.S_OVERRUN] == sum(not s["engaged"] for s in samples)
    col = {k: np.array([s[k] for s in samples]) for k in samples[0]}
    for a_max, a_min, k in ((ST.S_MAX_F12, ST.S_MIN_F12, "f1"), (ST.S_MAX_F34, ST.S_MIN_F34, "f2")):
        tol = 1e-9 * np.abs(col[k]).max()
        assert acc[a_max] == pytest.approx(col[k].max(), abs=tol)
        assert acc[a_min] == pytest.approx(col[k].min(), abs=tol)
    window = np.zeros(D.C_SIZE)
    xc, vc = x0.copy(), v.copy()
    code, _, _ = _communication_step(xc, h, n, torque_drive, tl, vc, np.zeros(D.S_SIZE), np.zeros(D.O_SIZE), window)
    assert code == 0 and (xc == x).all() and vc[P_WINDUP_REF] == vk[P_WINDUP_REF]
    assert window[D.C_STEP_SIZE] == h and window[D.C_STEPS] == n
    for k, i_rms, i_mean in (("dte1", D.C_DTE12_RMS, D.C_DTE12_MEAN), ("dte2", D.C_DTE34_RMS, D.C_DTE34_MEAN),
                             ("windup", D.C_WINDUP_RMS, D.C_WINDUP_MEAN)):
        tol = 1e-9 * np.abs(col[k]).max()
        assert window[i_rms] == pytest.approx(math.sqrt(np.mean(col[k] ** 2)), abs=tol)
        assert window[i_mean] == pytest.approx(np.mean(col[k]), abs=tol)
    assert window[D.C_LOSS_FRACTION12] == acc[ST.S_LOSS12] / n
    assert window[D.C_BACK_FRACTION12] == acc[ST.S_BACK12] / n and window[D.C_BACK_FRACTION34] == acc[ST.S_BACK34] / n
    assert window[D.C_OVERRUN_FRACTION] == acc[ST.S_OVERRUN] / n
    last = samples[-1]
    assert out[D.O_F12] == pytest.approx(last["f1"], abs=1e-9 * np.abs(col["f1"]).max())
    assert out[D.O_ENGAGED] == float(last["engaged"])


def test_power_loss_cases_reach_back_flank_contact_and_overrun():
    """The power-loss cases above do exercise what they are for (a check of the oracle's trajectories)."""
    p = Parameters(clutch_law="sprag")
    v = pack(p)
    x0 = _start(p, v, 1.0)
    h = step_size_s(p.teeth_1 * x0[6], highest_frequency_rad_s(p))
    _, v_end, samples, _ = _run_py(x0, h, 300, v, -3000.0, 0.0)
    assert any(s["q1"] < -v[P_B12] or s["q2"] < -v[P_B34] for s in samples)  # back flank
    assert any(abs(s["q1"]) <= v[P_B12] for s in samples)  # contact loss
    assert any(not s["engaged"] for s in samples) and v_end[P_WINDUP_REF] < 0.0


@pytest.mark.parametrize("law", CLUTCH_LAWS)
def test_blow_up_reports_the_oracles_failing_step_and_state(law):
    p = Parameters(clutch_law=law)
    v = pack(p)
    x0 = _start(p, v, 1.0)
    td = -3e6 if law == "sprag" else 3e6
    ref, v_ref, samples, failed = _run_py(x0, 1e-5, 100, v, td, 0.0)
    assert failed is not None and failed > 0
    x, vk = x0.copy(), v.copy()
    acc, out = np.zeros(D.S_SIZE), np.full(D.O_SIZE, 7.0)
    assert D.advance(x, vk, (td, 0.0), h_s=1e-5, n_steps=100, statistics=acc, instant=out) == -(1 + failed)
    np.testing.assert_allclose(x, ref, rtol=1e-9)
    assert acc[ST.S_COUNT] == failed and (out == 7.0).all()
    assert vk[P_WINDUP_REF] == pytest.approx(v_ref[P_WINDUP_REF], rel=1e-9, abs=1e-15)
    window = np.full(D.C_SIZE, 5.0)
    x, vk = x0.copy(), v.copy()
    code, kept, buffers = _communication_step(x, 1e-5, 100, td, 0.0, vk, acc, out, window)
    assert code == -(1 + failed) and (window == 5.0).all()
    np.testing.assert_allclose(x, ref, rtol=1e-9)  # the failing state, for the FMU's message
    D.roll_back(x, kept, buffers)
    assert (x == x0).all() and vk[P_WINDUP_REF] == v[P_WINDUP_REF]  # and back to the step's start


def test_communication_step_without_steps_gives_the_state_as_one_sample(model):
    p, v, x0 = model
    out = np.zeros(D.O_SIZE)
    D.drive_outputs(x0, v, mesh_array(v), out)
    weights = D.mean_speed_weights(v)
    window = np.zeros(D.C_SIZE)
    x = x0.copy()
    assert _communication_step(x, 0.0, 0, 0.0, 0.0, v.copy(), np.zeros(D.S_SIZE), np.zeros(D.O_SIZE), window)[0] == 0
    assert (x == x0).all() and window[D.C_STEPS] == 0
    assert window[D.C_F12] == window[D.C_F12_MAX] == window[D.C_F12_MIN] == out[D.O_F12]
    assert window[D.C_DTE12_RMS] == abs(out[D.O_DTE12]) and window[D.C_DTE12_MEAN] == out[D.O_DTE12]
    assert window[D.C_OVERRUN_FRACTION] == 1.0 - out[D.O_ENGAGED]
    assert window[D.C_OMEGA1] == x0[6] and window[D.C_THETA4] == x0[5]
    assert window[D.C_MESH_FREQUENCY12] == p.teeth_1 * x0[6]
    # the rigid-body speed: the Python helper's value, bit for bit (it sets the FMU's next internal step)
    assert window[D.C_OMEGA_RIGID] == D.mean_speed_rad_s(x0, weights)
    assert window[D.C_OMEGA_RIGID] == pytest.approx(float(weights @ x0[6:]), rel=1e-14)


def test_window_rms_and_mean_are_those_of_the_statistics(model):
    p, v, x0 = model
    acc, window = np.zeros(D.S_SIZE), np.zeros(D.C_SIZE)
    x = x0.copy()
    assert _communication_step(x, 1e-5, 300, 1100.0, 1400.0, v.copy(), acc, np.zeros(D.O_SIZE), window)[0] == 0
    for shift, total, squares, i_rms, i_mean in (
            (ST.S_SHIFT_DTE12, ST.S_SUM_DTE12, ST.S_SQ_DTE12, D.C_DTE12_RMS, D.C_DTE12_MEAN),
            (ST.S_SHIFT_DTE34, ST.S_SUM_DTE34, ST.S_SQ_DTE34, D.C_DTE34_RMS, D.C_DTE34_MEAN),
            (ST.S_SHIFT_WINDUP, ST.S_SUM_WINDUP, ST.S_SQ_WINDUP, D.C_WINDUP_RMS, D.C_WINDUP_MEAN)):
        rms, _, mean = rms_oscillating_mean(acc[ST.S_COUNT], acc[shift], acc[total], acc[squares])
        assert window[i_rms] == pytest.approx(rms, rel=1e-15) and window[i_mean] == pytest.approx(mean, rel=1e-15)
    assert window[D.C_OMEGA_RIGID] == D.mean_speed_rad_s(x, D.mean_speed_weights(v))


def test_phases_rotated_through_the_steps_stay_those_of_the_angles(model):
    """The loop rotates the mesh phases from step to step and takes them afresh from the angles every
    PHASE_RESYNC_STEPS steps and at every call: splitting a run into calls changes it by rounding only.
    Over 1000 steps (15 fresh starts) the state agrees with the oracle's to the 1e-9 of the module."""
    p, v, x0 = model
    h, n, td, tl = 1e-5, 1000, 1100.0, 1400.0
    ref = x0.copy()
    for _ in range(n):
        ref = _rk4_py(ref, h, v, td, tl)
    whole = x0.copy()
    assert D.advance(whole, v.copy(), (td, tl), h_s=h, n_steps=n, **_fresh_buffers()) == 0
    parts, vp = x0.copy(), v.copy()
    for _ in range(n // 40):  # 40 steps per call: never reaches the resync inside a call
        assert D.advance(parts, vp, (td, tl), h_s=h, n_steps=40, **_fresh_buffers()) == 0
    scale = np.abs(ref).reshape(2, -1).max(axis=1).repeat(N_BODIES_PER_HALF)
    np.testing.assert_allclose(whole, ref, rtol=0, atol=1e-9 * scale.max())
    # the two runs differ by the rounding of the phases only: far below the oracle's tolerance
    assert (np.abs(parts - whole) <= 1e-12 * scale).all(), np.abs(parts - whole) / scale


def test_a_step_beyond_the_rotation_series_takes_its_phases_from_libm(model):
    """An internal step long enough that a phase moves more than ROTATION_SERIES_MAX_RAD per step (the FMU's
    fixed internal_step_s allows it) agrees with the oracle as well."""
    p, v, x0 = model
    h = 1.5 * ROTATION_SERIES_MAX_RAD / (v[P_Z1] * x0[6])
    ref = x0.copy()
    for _ in range(20):
        ref = _rk4_py(ref, h, v, 1100.0, 1400.0)
    x = x0.copy()
    assert D.advance(x, v.copy(), (1100.0, 1400.0), h_s=h, n_steps=20, **_fresh_buffers()) == 0
    np.testing.assert_allclose(x, ref, rtol=1e-9, atol=1e-15)
