"""The checks of docs/model.md: statics, eigenfrequencies vs free vibration, RK4 energy drift, step halving."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twospeed import Parameters, SweepSettings, modes, sweep
from twospeed.core import kernels as K
from twospeed.core.excitation import excitation_table
from twospeed.model.equations import energy_py, pack, static_state

UNEXCITED = dict(ste_amplitude_1_m=0.0, ste_amplitude_2_m=0.0, stiffness_variation=0.0)
UNDAMPED = dict(mesh_damping_ratio=0.0, clutch_damping_ratio=0.0, shaft_damping_ratio=0.0)


def _free_history(p: Parameters, x0: np.ndarray, h: float, n_steps: int) -> np.ndarray:
    """States after each of n_steps RK4 steps of size h (s), constant-stiffness model."""
    v = pack(p)
    excitation = K.ExcitationTable(excitation_table(64, 1, 1.0, v), 0, 1.0, 1.0)
    out = np.empty((n_steps, x0.size))
    code = K.integrate_history(x0.copy(), v, excitation, h_s=h, history=out)
    assert code >= 0
    return np.vstack([x0, out])


def _deflections(p: Parameters, states: np.ndarray) -> np.ndarray:
    """Element deflections: mesh 12 (m), shaft 1, clutch windup, shaft 2 (rad), mesh 34 (m)."""
    rb = p.derived.base_radius_m
    th = states[:, :6]
    return np.column_stack([
        rb[0] * th[:, 0] - rb[1] * th[:, 1], th[:, 1] - th[:, 2], th[:, 2] - th[:, 3],
        th[:, 3] - th[:, 4], rb[2] * th[:, 4] - rb[3] * th[:, 5],
    ])


def _perturbed(p: Parameters, seed: int = 3, scale_rad_s: float = 0.02) -> np.ndarray:
    x = static_state(p)
    x[6:] += np.random.default_rng(seed).normal(scale=scale_rad_s, size=6)
    return x


def test_static_deflections_and_windup_without_excitation():
    p = Parameters(**UNEXCITED)
    d = p.derived
    x0 = static_state(p)
    states = _free_history(p, x0, 2 * math.pi / (64 * modes(p).modes[-1].omega_rad_s), 2000)
    q = _deflections(p, states)
    expected_mesh = [p.backlash_half_1_m + d.static_force_N[0] / d.mean_stiffness_N_per_m[0],
                     p.backlash_half_2_m + d.static_force_N[1] / d.mean_stiffness_N_per_m[1]]
    np.testing.assert_allclose(q[:, 0], expected_mesh[0], rtol=1e-10)
    np.testing.assert_allclose(q[:, 4], expected_mesh[1], rtol=1e-10)
    np.testing.assert_allclose(q[:, 2], d.clutch_torque_static_Nm / p.clutch_stiffness_Nm_per_rad, rtol=1e-10)
    np.testing.assert_allclose(q[:, 1], d.clutch_torque_static_Nm / d.shaft_stiffness_Nm_per_rad[0], rtol=1e-10)
    assert np.max(np.abs(states[:, 6:])) < 1e-9  # nothing moves


def test_eigenfrequencies_match_free_vibration_spectrum():
    p = Parameters(**UNEXCITED, **UNDAMPED)
    m = modes(p)
    w_max = m.modes[-1].omega_rad_s
    h = 2 * math.pi / (64 * w_max)
    n = int(2.0 / h)
    states = _free_history(p, _perturbed(p), h, n)
    q = _deflections(p, states)
    assert np.all(q[:, 0] > p.backlash_half_1_m) and np.all(q[:, 4] > p.backlash_half_2_m) and np.all(q[:, 2] > 0)
    q = (q - q.mean(axis=0)) / q.std(axis=0)
    window = np.hanning(len(q))
    power = np.sum(np.abs(np.fft.rfft(q * window[:, None], axis=0)) ** 2, axis=1)
    freqs = np.fft.rfftfreq(len(q), d=h) * 2 * math.pi
    for mode in m.modes:
        band = np.flatnonzero(np.abs(freqs / mode.omega_rad_s - 1.0) < 0.03)
        k = band[np.argmax(power[band])]
        a, b, c = np.log(power[k - 1:k + 2])
        peak = freqs[k] + 0.5 * (a - c) / (a - 2 * b + c) * (freqs[1] - freqs[0])
        assert peak == pytest.approx(mode.omega_rad_s, rel=0.01), (mode, peak)


def _energy_drift(p: Parameters, steps_per_period: int) -> float:
    w_max = modes(p).modes[-1].omega_rad_s
    h = 2 * math.pi / (steps_per_period * w_max)
    x0 = _perturbed(p, scale_rad_s=0.05)
    states = _free_history(p, x0, h, int(round(0.25 / h)))
    v = pack(p)
    k1, k2 = p.derived.mean_stiffness_N_per_m
    energy = np.array([energy_py(x, v, k1, k2) for x in states[:: 50]])
    vibration = energy_py(x0, v, k1, k2) - energy_py(static_state(p), v, k1, k2)
    return float(np.max(np.abs(energy - energy[0])) / vibration)


def test_rk4_energy_drift_is_small_and_fifth_order():
    """RK4 on an undamped linear mode scales its energy by |R(i w h)|^2 = 1 - (w h)^6 / 72 + O((w h)^8) per
    step, so the drift over a fixed time is of order h^5; the next term shifts the measured order by about
    (w h)^2 = (2 pi / 128)^2 = 2.4e-3 at 128 steps per period of the highest mode, so 5 +- 0.05 holds with
    margin (the drift at 256 steps, ~3e-7 of the vibration energy, is far above rounding)."""
    p = Parameters(**UNEXCITED, **UNDAMPED)
    drift_128 = _energy_drift(p, 128)
    drift_256 = _energy_drift(p, 256)
    assert drift_128 < 1e-4
    assert math.log2(drift_128 / drift_256) == pytest.approx(5.0, abs=0.05)


def test_step_halving_changes_metrics_by_under_half_a_percent(standard):
    columns = ["rms_dte1_um", "odte1_um", "kv1", "rms_windup_mrad"]
    for start, stop, step in ((0.2, 0.8, 0.2), (1.2, 2.4, 0.4)):
        base = SweepSettings(omega_h_start=start, omega_h_stop=stop, omega_h_step=step)
        fine = SweepSettings(omega_h_start=start, omega_h_stop=stop, omega_h_step=step, step_refinement=2)
        a = sweep(standard, "up", settings=base).to_dataframe()
        b = sweep(standard, "up", settings=fine).to_dataframe()
        assert (b["steps_per_period"] == 2 * a["steps_per_period"]).all()
        change = ((b[columns] - a[columns]).abs() / a[columns].abs()).to_numpy()
        assert change.max() < 5e-3, change
