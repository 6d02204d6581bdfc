"""Properties of the element laws (twospeed.model.laws) and of the coordinates of the chain.

Hypothesis draws the inputs (derandomized: the suite stays deterministic).
The laws are called compiled, as every integrator calls them. Tolerances:

- slope = central finite difference with step delta = 1e-6 |x| (x the
  deflection or rate varied): truncation delta^2 |f'''| / 6 is below 1e-12
  of |f'| |x|^-0 for the power laws (f''' ~ f' / x^2), rounding is
  eps |f| / delta ~ 2.2e-10 |f| / |x|; so |fd - slope| <= 1e-6 (|slope| + |f| / |x|)
  is a bound with margin, while a wrong slope (a missing exponent factor, a
  wrong branch) is off by order one;
- monotonicity and continuity are exact inequalities up to one rounding of
  the larger value (4 ulp allowed).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from twospeed import Parameters
from twospeed.core import shooting as S
from twospeed.core.chain import _to_absolute, _to_relative
from twospeed.core.model_constants import mesh_constants, model_constants
from twospeed.model.dofs import N_STATES
from twospeed.model.equations import P_TD, P_TL, excitation_py, pack
from twospeed.model.laws import (
    ALWAYS,
    WINDUP,
    WINDUP_RATE,
    clutch_torque,
    dead_zone,
    mesh_excitation,
    mesh_force,
    shaft_torque,
)
from twospeed.model.parameters import N_HARMONICS

PROPERTY = settings(max_examples=150, deadline=None, derandomize=True)
ULP = 4 * np.finfo(float).eps
STANDARD = Parameters()
KC = STANDARD.clutch_stiffness_Nm_per_rad
CC = STANDARD.derived.clutch_damping_Nms_per_rad
K_MESH = STANDARD.derived.single_pair_stiffness_N_per_m[0]
C_MESH = STANDARD.derived.mesh_damping_Ns_per_m[0]
B_MESH = STANDARD.backlash_half_1_m
RULE_CODES = (WINDUP, WINDUP_RATE, ALWAYS)

laws = st.sampled_from(RULE_CODES)
exponents = st.tuples(st.floats(0.5, 2.0), st.floats(0.5, 2.0), st.floats(0.0, 1.5))
windups = st.floats(-0.02, 0.02)  # rad: the standard windup is about 6 mrad
windup_rates = st.floats(-20.0, 20.0)  # rad/s
deflections = st.floats(-5e-4, 5e-4)  # m: about ten times the half backlash
deflection_rates = st.floats(-2.0, 2.0)  # m/s


def _clutch(d, dd, law, abc):
    a, b, c = abc
    return clutch_torque(d, dd, law, KC, CC, None if (a, b, c) == (1.0, 1.0, 0.0) else (a, b, c))


def _close(fd, slope, value, x):
    return abs(fd - slope) <= 1e-6 * (abs(slope) + abs(value) / abs(x))


# ---- slopes ----

@PROPERTY
@given(q=deflections, dq=deflection_rates)
def test_mesh_force_slopes_are_finite_differences(q, dq):
    delta = 1e-6 * abs(q)
    assume(abs(abs(q) - B_MESH) > 2 * delta and abs(q) > 1e-9)  # not across the dead-zone edge
    f, kq, kdq = mesh_force(q, dq, K_MESH, B_MESH, C_MESH)
    fd = (mesh_force(q + delta, dq, K_MESH, B_MESH, C_MESH)[0] - mesh_force(q - delta, dq, K_MESH, B_MESH, C_MESH)[0])
    assert _close(fd / (2 * delta), kq, f, q)
    assert kq == (K_MESH if abs(q) > B_MESH else 0.0) and kdq == C_MESH


@PROPERTY
@given(d=windups, dd=windup_rates, law=laws, abc=exponents)
def test_clutch_slopes_are_finite_differences(d, dd, law, abc):
    assume(abs(d) > 1e-4 and abs(dd) > 1e-3)  # off the switching surfaces d = 0, d' = 0
    t, kd, kdd = _clutch(d, dd, law, abc)
    step_d, step_dd = 1e-6 * abs(d), 1e-6 * abs(dd)
    fd_d = (_clutch(d + step_d, dd, law, abc)[0] - _clutch(d - step_d, dd, law, abc)[0]) / (2 * step_d)
    fd_dd = (_clutch(d, dd + step_dd, law, abc)[0] - _clutch(d, dd - step_dd, law, abc)[0]) / (2 * step_dd)
    assert _close(fd_d, kd, t, d), (fd_d, kd)
    assert _close(fd_dd, kdd, t, dd), (fd_dd, kdd)


@PROPERTY
@given(s=windups, ds=windup_rates)
def test_shaft_torque_is_linear_with_its_constants_as_slopes(s, ds):
    k, c = STANDARD.derived.shaft_stiffness_Nm_per_rad[0], STANDARD.derived.shaft_damping_Nms_per_rad[0]
    assert shaft_torque(s, ds, k, c) == (k * s + c * ds, k, c)


@PROPERTY
@given(d=windups, dd=windup_rates, law=laws)
def test_linear_specialisation_equals_the_power_law_at_unit_exponents(d, dd, law):
    power_law = clutch_torque(d, dd, law, KC, CC, (1.0, 1.0, 0.0))
    assert clutch_torque(d, dd, law, KC, CC, None) == power_law


# ---- monotonicity ----

@PROPERTY
@given(q1=deflections, q2=deflections, dq=deflection_rates)
def test_dead_zone_and_mesh_force_are_monotone_and_lipschitz(q1, q2, dq):
    lo, hi = min(q1, q2), max(q1, q2)
    assert dead_zone(lo, B_MESH) <= dead_zone(hi, B_MESH)
    assert abs(dead_zone(hi, B_MESH) - dead_zone(lo, B_MESH)) <= (hi - lo) * (1 + ULP) + ULP * abs(hi)
    f_lo, f_hi = mesh_force(lo, dq, K_MESH, B_MESH, C_MESH)[0], mesh_force(hi, dq, K_MESH, B_MESH, C_MESH)[0]
    assert f_lo <= f_hi + ULP * max(abs(f_lo), abs(f_hi))
    assert f_hi - f_lo <= K_MESH * (hi - lo) * (1 + ULP) + ULP * max(abs(f_lo), abs(f_hi))


@PROPERTY
@given(d1=windups, d2=windups, law=laws, abc=exponents)
def test_clutch_spring_torque_is_monotone_in_windup(d1, d2, law, abc):
    lo, hi = min(d1, d2), max(d1, d2)
    t_lo, t_hi = _clutch(lo, 0.0, law, abc)[0], _clutch(hi, 0.0, law, abc)[0]
    assert t_lo <= t_hi + ULP * max(abs(t_lo), abs(t_hi))


@PROPERTY
@given(d=st.floats(1e-6, 0.02), dd1=windup_rates, dd2=windup_rates, law=laws, abc=exponents)
def test_engaged_clutch_torque_is_monotone_in_windup_rate(d, dd1, dd2, law, abc):
    lo, hi = min(dd1, dd2), max(dd1, dd2)
    t_lo, t_hi = _clutch(d, lo, law, abc)[0], _clutch(d, hi, law, abc)[0]
    assert t_lo <= t_hi + ULP * max(abs(t_lo), abs(t_hi))


# ---- continuity and the jumps the model has ----

@PROPERTY
@given(delta=st.floats(1e-12, 1e-6), law=st.sampled_from((WINDUP, ALWAYS)), abc=exponents)
def test_clutch_spring_is_continuous_through_zero_windup(delta, law, abc):
    """At d' = 0 the torque tends to 0 from both sides of d = 0: |T(delta) - T(-delta)| <= 2 K_c delta^a."""
    a = abc[0]
    jump = abs(_clutch(delta, 0.0, law, abc)[0] - _clutch(-delta, 0.0, law, abc)[0])
    assert jump <= 2 * KC * delta**a * (1 + ULP)


@PROPERTY
@given(d=st.floats(1e-4, 0.02), delta=st.floats(1e-12, 1e-9), abc=exponents)
def test_velocity_law_jumps_by_the_spring_torque_at_zero_rate(d, delta, abc):
    """The printed reading (engaged while d' > 0) switches the whole spring torque K_c d^a on at d' = 0
    (plus the damper's C_c delta^b d^c on the engaged side), and nothing else."""
    a, b, c = abc
    jump = _clutch(d, delta, WINDUP_RATE, abc)[0] - _clutch(d, -delta, WINDUP_RATE, abc)[0]
    assert jump == pytest.approx(KC * d**a + CC * delta**b * d**c, rel=1e-12)


@PROPERTY
@given(psi=st.floats(-1e3, 1e3))
def test_mesh_excitation_is_the_fourier_series_of_docs_model(psi):
    v = pack(STANDARD)
    m = mesh_constants(v, 0)
    d = STANDARD.derived
    amp, phase = np.asarray(d.harmonic_amplitude[0]) * STANDARD.stiffness_variation, d.harmonic_phase_rad[0]
    ref = excitation_py(psi, 1.0, d.single_pair_stiffness_N_per_m[0], d.contact_ratio[0], amp, phase,
                        STANDARD.ste_amplitude_1_m, STANDARD.ste_phase_1_rad)
    got = mesh_excitation(psi, m)
    # the angle-addition recurrence loses about one ulp of the phase per harmonic: 1e-15 |psi| N_HARMONICS
    tol = 1e-14 * (1 + abs(psi)) * N_HARMONICS
    assert got[0] == pytest.approx(ref[0], rel=tol)
    assert got[1] == pytest.approx(ref[1], abs=tol * STANDARD.ste_amplitude_1_m)
    assert got[2] == pytest.approx(ref[2], abs=tol * STANDARD.ste_amplitude_1_m)


# ---- the chain's coordinates: state round trip ----

angles = st.floats(-1e4, 1e4)
rates = st.floats(-3e3, 3e3)


@PROPERTY
@given(th=st.lists(angles, min_size=6, max_size=6), om=st.lists(rates, min_size=6, max_size=6),
       wref=st.floats(-1.0, 0.0))
def test_absolute_relative_absolute_round_trip(th, om, wref):
    """G and its inverse along the chain: back to the state within a few ulp of its largest angle / rate."""
    v = pack(STANDARD)
    c = model_constants(v, v[P_TD], v[P_TL])
    x = np.array(th + om)
    p, w = _to_relative(x, wref, c)
    back = np.empty(N_STATES)
    _to_absolute(p, w, wref, c, back)
    # ten operations along the chain, each rounding at one ulp of a value up to the largest |x| (times r4 ~ 1.4)
    for half in (slice(0, 6), slice(6, 12)):
        assert np.max(np.abs(back[half] - x[half])) <= 40 * np.finfo(float).eps * np.max(np.abs(x[half])) + 1e-300
    y = S.reduced_state(x, v)
    assert y[2] == pytest.approx(x[2] - x[3], abs=ULP * max(abs(x[2]), abs(x[3])))
    x2 = S.absolute_state(y, v, x[0], x[6])
    assert np.max(np.abs(x2 - x)) <= 40 * np.finfo(float).eps * np.max(np.abs(x))
