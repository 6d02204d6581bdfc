"""The compiled stage against its plain-Python twin; the stiffness series against its wave.

``_kernels.rhs`` evaluates the stage every integrator steps (element laws of
``_laws``, chain accelerations of ``_kernels._stage``) at an absolute state;
the oracle ``equations.rhs_py`` is written independently in absolute
coordinates. They agree to rounding (bounds derived at the assertions).
"""

from __future__ import annotations

import numpy as np
import pytest

from twospeed import Parameters
from twospeed.core.chain import clutch_state, rhs
from twospeed.core.excitation import excitation_12, excitation_34
from twospeed.model.dofs import N_STATES
from twospeed.model.equations import (
    P_B12,
    P_B34,
    P_RB1,
    P_RB2,
    P_RB3,
    P_RB4,
    P_WINDUP_REF,
    pack,
    pair_excitation_py,
    rhs_py,
    static_state,
)
from twospeed.model.parameters import stiffness_harmonics

LAWS = ("displacement", "velocity", "locked", "sprag")


def _random_states(p: Parameters, rng: np.random.Generator, count: int) -> np.ndarray:
    """Static state plus perturbations spanning every backlash branch and both clutch states."""
    base = static_state(p)
    v = pack(p)
    states = []
    for _ in range(count):
        x = base.copy()
        x[:6] += rng.normal(scale=2e-4, size=6)
        x[6:] = rng.normal(scale=2.0, size=6)
        # move mesh 12 / 34 into a chosen branch: drive, dead zone, back flank
        for rb_a, rb_b, ia, ib, b in ((P_RB1, P_RB2, 0, 1, P_B12), (P_RB3, P_RB4, 4, 5, P_B34)):
            target = rng.choice([2.0, 0.3, -2.0]) * v[b] + rng.normal(scale=5e-6)
            x[ib] = (v[rb_a] * x[ia] - target) / v[rb_b]
        x[3] = x[2] - rng.normal(scale=6e-3)  # windup of either sign: engaged and overrunning
        states.append(x)
    return np.array(states)


@pytest.mark.parametrize("law", LAWS)
@pytest.mark.parametrize("exponents", [(1.0, 1.0, 0.0), (1.3, 0.7, 0.5)])
def test_compiled_rhs_equals_python_twin(law, exponents):
    a, b, c = exponents
    p = Parameters(clutch_law=law, clutch_exponent_a=a, clutch_exponent_b=b, clutch_exponent_c=c)
    v = pack(p)
    rng = np.random.default_rng(7)
    if law == "sprag":
        v[P_WINDUP_REF] = -0.01  # a ratchet that has moved: the spring's zero 10 mrad below the raw windup
    out = np.empty(N_STATES)
    seen_branches = set()
    for x in _random_states(p, rng, 300):
        psi1, psi2, wm = rng.uniform(0, 2 * np.pi, 3)
        e1 = excitation_12(psi1, wm * 1e3, v)
        e2 = excitation_34(psi2, wm * 1e3, v)
        ref1 = pair_excitation_py(v, 0, psi1, wm * 1e3)
        np.testing.assert_allclose(e1, ref1, rtol=1e-12, atol=0)
        rhs(x, (*e1, *e2), (1000.0, 1425.0), v, out)
        ref = rhs_py(x, e1, e2, v, 1000.0, 1425.0)
        # body rates and accelerations come back from the element coordinates by summation along the chain:
        # each a sum of terms up to the largest of the state's rates (accelerations), rounded at 1 ulp
        # (2.2e-16) in about ten operations
        for half in (slice(0, N_STATES // 2), slice(N_STATES // 2, N_STATES)):
            assert np.max(np.abs(out[half] - ref[half])) <= 1e-13 * np.max(np.abs(ref[half]))
        q12 = v[P_RB1] * x[0] - v[P_RB2] * x[1] - e1[1]
        q34 = v[P_RB3] * x[4] - v[P_RB4] * x[5] - e2[1]
        seen_branches.add(("12", int(np.sign(q12)) * (abs(q12) > v[P_B12])))
        seen_branches.add(("34", int(np.sign(q34)) * (abs(q34) > v[P_B34])))
        seen_branches.add(("clutch", bool(clutch_state(x[2] - x[3] - v[P_WINDUP_REF], x[8] - x[9], v)[1])))
    assert len(seen_branches) == 6 + (2 if law != "locked" else 1)


def _rectangular_wave(psi: np.ndarray, eps: float) -> np.ndarray:
    """Two pairs in contact for a fraction eps - 1 of each mesh period (from phase 0), one otherwise."""
    return 1.0 + (np.mod(psi, 2 * np.pi) < 2 * np.pi * (eps - 1.0))


@pytest.mark.parametrize("pair", [0, 1])
def test_stiffness_series_is_the_truncated_fourier_series_of_the_contact_wave(standard, pair):
    eps = standard.derived.contact_ratio[pair]
    ktp = standard.derived.single_pair_stiffness_N_per_m[pair]
    v = pack(standard)
    kernel = excitation_12 if pair == 0 else excitation_34
    n = 1 << 16
    psi = 2 * np.pi * np.arange(n) / n
    series = np.array([kernel(s, 1.0, v)[0] for s in psi[:: 64]])
    # Fourier coefficients of the exact rectangular wave, first five harmonics, by FFT on a fine grid
    spectrum = np.fft.rfft(_rectangular_wave(psi, eps)) / n
    truncated = np.full(psi.shape, spectrum[0].real)
    for i in range(1, 6):
        truncated += 2 * (spectrum[i].real * np.cos(i * psi) - spectrum[i].imag * np.sin(i * psi))
    np.testing.assert_allclose(series, ktp * truncated[:: 64], rtol=2e-4)
    # the series approximates the wave: mean-square error below that of the mean alone, and shrinking
    wave = ktp * _rectangular_wave(psi[:: 64], eps)
    assert np.mean((series - wave) ** 2) < 0.2 * np.mean((wave - wave.mean()) ** 2)
    # its mean is exactly eps k_tp: the harmonics integrate to zero over a period
    assert np.mean(series) == pytest.approx(eps * ktp, rel=1e-13)
    amp, phase = stiffness_harmonics(eps)
    assert amp.shape == (5,) and np.all(amp > 0)
