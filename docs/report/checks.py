"""Section 7.3 (and the modes of section 1): the checks of docs/model.md with measured numbers."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd

from twospeed import Parameters, modes, plotting
from twospeed.core import kernels as K
from twospeed.core.excitation import excitation_table
from twospeed.model.equations import energy_py, pack, static_state

from .common import DATA, P, log, note, rel, savefig, write_table


def run() -> None:
    """The checks of docs/model.md with measured numbers (the same procedures as tests/test_physics.py)."""
    log("checks of docs/model.md")
    d = P.derived
    note("contact_ratio_12", round(d.contact_ratio[0], 5))
    note("contact_ratio_34", round(d.contact_ratio[1], 5))
    unexc = dict(ste_amplitude_1_m=0.0, ste_amplitude_2_m=0.0, stiffness_variation=0.0)
    undamped = dict(mesh_damping_ratio=0.0, clutch_damping_ratio=0.0, shaft_damping_ratio=0.0)

    def history(p, x0, h, n):
        v = pack(p)
        excitation = K.ExcitationTable(excitation_table(64, 1, 1.0, v), 0, 1.0, 1.0)
        out = np.empty((n, x0.size))
        code = K.integrate_history(x0.copy(), v, excitation, h_s=h, history=out)
        assert code >= 0
        return np.vstack([x0, out])

    def deflections(p, s):
        rb = p.derived.base_radius_m
        th = s[:, :6]
        return np.column_stack(
            [
                rb[0] * th[:, 0] - rb[1] * th[:, 1],
                th[:, 1] - th[:, 2],
                th[:, 2] - th[:, 3],
                th[:, 3] - th[:, 4],
                rb[2] * th[:, 4] - rb[3] * th[:, 5],
            ]
        )

    # statics
    p = Parameters(**unexc)
    dd = p.derived
    wmax = modes(p).modes[-1].omega_rad_s
    s = history(p, static_state(p), 2 * math.pi / (64 * wmax), 2000)
    q = deflections(p, s)
    expected = [
        p.backlash_half_1_m + dd.static_force_N[0] / dd.mean_stiffness_N_per_m[0],
        dd.clutch_torque_static_Nm / p.clutch_stiffness_Nm_per_rad,
        p.backlash_half_2_m + dd.static_force_N[1] / dd.mean_stiffness_N_per_m[1],
    ]
    err = max(np.max(rel(q[:, 0], expected[0])), np.max(rel(q[:, 2], expected[1])), np.max(rel(q[:, 4], expected[2])))
    note("statics_max_rel_error", float(f"{err:.2e}"))
    note("statics_max_rate_rad_s", float(f"{np.max(np.abs(s[:, 6:])):.2e}"))
    note("static_windup_mrad", round(expected[1] * 1e3, 4))

    # eigen vs free-vibration spectrum
    p = Parameters(**unexc, **undamped)
    m = modes(p)
    wmax = m.modes[-1].omega_rad_s
    h = 2 * math.pi / (64 * wmax)
    x0 = static_state(p)
    x0[6:] += np.random.default_rng(3).normal(scale=0.02, size=6)
    q = deflections(p, history(p, x0, h, int(2.0 / h)))
    q = (q - q.mean(axis=0)) / q.std(axis=0)
    win = np.hanning(len(q))
    power = np.sum(np.abs(np.fft.rfft(q * win[:, None], axis=0)) ** 2, axis=1)
    freqs = np.fft.rfftfreq(len(q), d=h) * 2 * math.pi
    rows = []
    for i, mode in enumerate(m.modes, 1):
        band = np.flatnonzero(np.abs(freqs / mode.omega_rad_s - 1.0) < 0.03)
        k = band[np.argmax(power[band])]
        a, b, c = np.log(power[k - 1 : k + 2])
        peak = freqs[k] + 0.5 * (a - c) / (a - 2 * b + c) * (freqs[1] - freqs[0])
        rows.append(
            {
                "mode": i,
                "eigen_rad_s": mode.omega_rad_s,
                "fft_rad_s": peak,
                "rel_diff": peak / mode.omega_rad_s - 1,
                "resolution_rad_s": freqs[1] - freqs[0],
            }
        )
    eig = pd.DataFrame(rows)
    write_table(eig, "check_eigen_vs_fft.csv", digits=8)
    note("eigen_fft_max_rel_diff", float(f"{eig.rel_diff.abs().max():.2e}"))
    note("fft_resolution_rad_s", round(float(freqs[1] - freqs[0]), 3))

    # energy drift
    v = pack(p)
    k1, k2 = p.derived.mean_stiffness_N_per_m
    drifts = {}
    for spp in (64, 128, 256):
        h = 2 * math.pi / (spp * wmax)
        x0 = static_state(p)
        x0[6:] += np.random.default_rng(3).normal(scale=0.05, size=6)
        st = history(p, x0, h, int(round(0.25 / h)))
        e = np.array([energy_py(x, v, k1, k2) for x in st[::50]])
        vib = energy_py(x0, v, k1, k2) - energy_py(static_state(p), v, k1, k2)
        drifts[spp] = float(np.max(np.abs(e - e[0])) / vib)
        note(f"energy_drift_{spp}", float(f"{drifts[spp]:.3e}"))
    note("energy_drift_ratio_128_256", round(drifts[128] / drifts[256], 2))
    note("energy_drift_ratio_64_128", round(drifts[64] / drifts[128], 2))

    # linear modes table
    tab = pd.DataFrame(modes(P).table())
    tab.to_csv(DATA / "modes.csv", index=False, float_format="%.6g")
    print(
        tab[
            ["mode", "omega_rad_s", "frequency_hz", "omega_over_omega_n", "damping_ratio", "dominant_element"]
        ].to_string(index=False)
    )
    fig = plotting.plot_campbell(P)
    savefig(fig, "campbell.png")
