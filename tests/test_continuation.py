"""Periodic-orbit continuation: exact Jacobian, linear response, 1-DOF backlash folds, Floquet decay,
and the standard set's branches against its sweeps."""

from __future__ import annotations

import math

import numpy as np
import pytest

from twospeed import Parameters, SweepSettings
from twospeed.analysis.continuation import (
    BacklashOscillator,
    ContinuationSettings,
    TransmissionProblem,
    continue_branch,
    solve_orbit,
    to_absolute,
    to_reduced,
)
from twospeed.analysis.continuation.events import TRANSITION_KINDS
from twospeed.analysis.frequency_response import continue_response, sweep_states
from twospeed.model.eigen import linear_matrices
from twospeed.model.equations import pack

# ---- the discrete map and its Jacobian -------------------------------------------------------


@pytest.mark.slow
def test_period_map_equals_sweep_kernel_and_jacobian_matches_finite_differences(standard):
    """The reduced RK4 map is the sweep kernel's map (round-off), and its Jacobian is exact (central FD)."""
    pb = TransmissionProblem(standard)
    lam = 0.95
    key = pb.grid_key(lam)
    y = pb.initial_state(lam, transient_periods=5)
    y_end, jac = pb.evaluate(y, lam, key, True)
    # the sweep kernel on the absolute state, one common period from table index 0
    hist = pb.history(y, lam, key)
    v = pack(standard)
    assert np.allclose(to_reduced(hist[-1], v), y_end, rtol=1e-10, atol=1e-14 * np.abs(y_end).max())
    assert np.allclose(to_reduced(to_absolute(y, v), v), y)
    sigma = pb.scale()
    fd = np.empty_like(jac)
    for c in range(pb.dim):
        e = np.zeros(pb.dim)
        e[c] = 1e-4 * sigma[c]
        fd[:, c] = (pb.evaluate(y + e, lam, key, False)[0] - pb.evaluate(y - e, lam, key, False)[0]) / (2 * e[c])
    scaled = lambda a: a * sigma[None, :] / sigma[:, None]  # noqa: E731
    assert np.max(np.abs(scaled(fd - jac))) < 1e-6 * np.max(np.abs(scaled(jac)))


# ---- linear configuration against the analytic discrete response ------------------------------


def _linear_reference(p: Parameters, omega_h: float, n: int) -> np.ndarray:
    """Element deflections (5, steps) of the steady RK4 response of the linear model, from eigen.linear_matrices.

    Exact for the discrete map: with x' = A x + f(t), f harmonic, the RK4 step is x+ = R x + S(f at t, t+h/2,
    t+h); the steady response X e^{i w t} solves (e^{i w h} I - R) X = S(F, F e^{i w h/2}, F e^{i w h}).
    The mean is the static deflection K theta = T (balanced torques: the rigid mode carries nothing).
    """
    d = p.derived
    m, c, k = linear_matrices(p)
    rb = d.base_radius_m
    g = np.zeros((5, 6))
    g[0, 0], g[0, 1] = rb[0], -rb[1]
    g[1, 1], g[1, 2] = 1.0, -1.0
    g[2, 2], g[2, 3] = 1.0, -1.0
    g[3, 3], g[3, 4] = 1.0, -1.0
    g[4, 4], g[4, 5] = rb[2], -rb[3]
    minv = np.linalg.inv(m)
    a = np.block([[np.zeros((6, 6)), np.eye(6)], [-minv @ k, -minv @ c]])
    omega_m1 = omega_h * d.omega_n_rad_s
    h = 2.0 * np.pi / (n * omega_m1)

    def rk4(x, f0, f1, f2):
        k1 = a @ x + f0
        k2 = a @ (x + 0.5 * h * k1) + f1
        k3 = a @ (x + 0.5 * h * k2) + f1
        k4 = a @ (x + h * k3) + f2
        return x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)

    r = rk4(np.eye(12), 0.0, 0.0, 0.0)
    torque = np.zeros(6)
    torque[0], torque[5] = p.torque_drive_Nm, -d.torque_load_Nm
    theta_static = np.linalg.lstsq(k, torque, rcond=None)[0]
    steps = np.arange(1, 16 * n + 1)
    defl = np.repeat((g @ theta_static)[:, None], steps.size, axis=1)
    ratio = p.teeth_3 / p.teeth_2
    c_mesh = d.mesh_damping_Ns_per_m
    k_mesh = d.mean_stiffness_N_per_m
    pairs = ((omega_m1, p.ste_amplitude_1_m, 0), (ratio * omega_m1, p.ste_amplitude_2_m, 4))
    for pair, (w, ea, row) in enumerate(pairs):
        # generalized force g^T (k e + c e'), e = ea cos(w t) = Re(ea e^{iwt})
        amp = np.zeros(12, dtype=complex)
        amp[6:] = minv @ (g[row] * (k_mesh[pair] + 1j * w * c_mesh[pair]) * ea)
        z = np.exp(1j * w * h)
        s = rk4(np.zeros(12, dtype=complex), amp, amp * np.exp(0.5j * w * h), amp * z)
        x_amp = np.linalg.solve(z * np.eye(12) - r, s)
        defl += np.real((g @ x_amp[:6])[:, None] * np.exp(1j * w * h * steps)[None, :])
    return defl


@pytest.mark.slow
def test_linear_configuration_matches_analytic_discrete_response():
    """Backlash 0, clutch locked, constant stiffness, STE on: the continued curve is the analytic RK4 response.

    The comparison is against the steady response of the same discrete RK4 map (n steps per mesh period as on
    the sweep grid), so the tolerance 1e-6 (max deflection error over the orbit / oscillation amplitude) tests
    the shooting, not the step size. Every orbit is stable.
    """
    p = Parameters(backlash_half_1_m=0.0, backlash_half_2_m=0.0, clutch_law="locked", stiffness_variation=0.0)
    pb = TransmissionProblem(p)
    settings = ContinuationSettings(newton_tol=1e-11, ds_max=0.05, dlam_max=0.05)
    res = continue_branch(pb, pb.initial_state(0.6), 0.6, 1.3, settings=settings)
    branch = res.branches[0]
    assert branch.stop_reason.startswith("reached")
    assert all(pt.stable for pt in branch.points)
    assert not [b for b in res.bifurcations if b.kind == "fold"]
    v = pack(p)
    worst = 0.0
    for pt in branch.points[:: max(1, len(branch.points) // 8)] + [branch.points[-1]]:
        ref = _linear_reference(p, pt.lam, int(pt.key))
        hist = pb.history(pt.y, pt.lam, pt.key)
        got = np.array([to_reduced(x, v)[:5] for x in hist]).T
        osc = ref - ref.mean(axis=1, keepdims=True)
        err = np.max(np.abs(got - ref), axis=1) / np.max(np.abs(osc), axis=1)
        worst = max(worst, float(err[[0, 4]].max()))
        odte_ref = np.sqrt(np.mean(osc[0] ** 2)) * 1e6
        assert pt.metrics["odte1_um"] == pytest.approx(odte_ref, rel=1e-6)
    assert worst < 1e-6, worst


# ---- single-degree-of-freedom backlash oscillator -------------------------------------------------


def _oscillator_sweep(pb: BacklashOscillator, omegas: np.ndarray, y0: np.ndarray, periods: int = 150):
    """Up or down sweep of the oscillator's RK4 map: each point continues from the previous one's end state."""
    y = np.array(y0, dtype=float)
    out = []
    for w in omegas:
        for _ in range(periods):
            y, _ = pb.evaluate(y, w, pb.grid_key(w), False)
        out.append(pb.metrics(y, w, pb.grid_key(w))["osc_x"])
    return np.array(out)


def test_backlash_oscillator_samples_are_fourth_order_steps_of_the_linear_response():
    """In contact throughout (|x| > b), the samples converge to the exact forced response at order 4.

    x'' + 2 zeta x' + (x - b) = F_m + F_a cos(W t) has the periodic solution x_p = b + F_m + Re(H e^(i W t)),
    H = F_a / (1 - W^2 + 2 i zeta W). From x_p's state at t = 0, sample i (x after step i) is compared with
    x_p((i + 1) h). RK4's global error is C h^4 (1 + O(h)): halving h divides it by 16 up to O(h), measured
    16 +- 0.05 at 32 -> 64 steps; 16 +- 1 leaves a wide margin and fails for any other order or a
    sample taken at the wrong time (an error of one step is O(h), ratio 2).
    """
    zeta, b, f_mean, f_amp, omega = 0.05, 1.0, 0.1, 0.02, 0.5
    response = f_amp / (1.0 - omega**2 + 2j * zeta * omega)

    def exact(t):
        return b + f_mean + (response * np.exp(1j * omega * t)).real

    y0 = np.array([exact(0.0), (1j * omega * response).real])
    errors = []
    for n in (64, 128):
        pb = BacklashOscillator(zeta=zeta, backlash_half=b, force_mean=f_mean, force_amplitude=f_amp,
                                steps_per_period=n)
        xs = pb.samples(y0, omega, n)
        assert xs.min() > b  # linear throughout
        assert xs[-1] == pb.evaluate(y0, omega, n, False)[0][0]  # the map's own steps
        errors.append(np.max(np.abs(xs - exact(2.0 * math.pi / (omega * n) * np.arange(1, n + 1)))))
    assert errors[0] / errors[1] == pytest.approx(16.0, abs=1.0), errors


def test_backlash_oscillator_jacobian_matches_finite_differences():
    """The exact tangent of the oscillator's map over a period with contact loss equals central differences.

    Central differences at eps = 1e-5 carry a truncation error ~eps^2 times the map's third derivative
    (~1e-10 of |J| here) and round-off ~1e-16 / eps; 1e-7 of |J| is far above both and far below the
    error of a wrong slope (order 1).
    """
    pb = BacklashOscillator()
    lam = 0.9
    key = pb.grid_key(lam)
    y = np.array([1.1, 0.0])
    for _ in range(50):
        y, _ = pb.evaluate(y, lam, key, False)
    assert pb.metrics(y, lam, key)["contact_loss"] > 0.1  # the dead zone's slope switch is exercised
    _, jac = pb.evaluate(y, lam, key, True)
    eps = 1e-5
    fd = np.column_stack([(pb.evaluate(y + eps * e, lam, key, False)[0] - pb.evaluate(y - eps * e, lam, key, False)[0])
                          / (2.0 * eps) for e in np.eye(2)])
    np.testing.assert_allclose(jac, fd, rtol=0.0, atol=1e-7 * np.abs(jac).max())


def _jumps(omegas: np.ndarray, values: np.ndarray, rel: float = 0.25) -> list[tuple[float, float]]:
    change = np.abs(np.diff(values)) / np.maximum(np.abs(values[1:]), np.abs(values[:-1]))
    return [(float(omegas[i]), float(omegas[i + 1])) for i in np.flatnonzero(change > rel)]


def test_backlash_oscillator_softening_folds_bracket_sweep_jumps():
    """x'' + 0.1 x' + f(x; 1) = 0.1 + 0.02 cos(W t): two folds, unstable between them, sweeps jump at the folds."""
    pb = BacklashOscillator(zeta=0.05, backlash_half=1.0, force_mean=0.1, force_amplitude=0.02, steps_per_period=128)
    res = continue_branch(pb, np.array([1.1, 0.0]), 0.6, 1.3, settings=ContinuationSettings(), transient_periods=50)
    branch = res.branches[0]
    folds = sorted(b.lam for b in res.bifurcations if b.kind == "fold")
    assert len(folds) == 2
    low, high = folds
    # the softening fold pair: the upper branch reaches down to `low`, the lower branch up to `high`
    assert 0.7 < low < high < 1.0
    idx = [i for i, b in enumerate(branch.points) if b.tangent_lam < 0.0]
    assert idx, "no backward-running (middle) part"
    assert all(not branch.points[i].stable for i in idx)
    assert all(pt.stable for i, pt in enumerate(branch.points) if i not in idx and not (low < pt.lam < high))
    segments = branch.stable_segments()  # the branch's stable parts below and above the middle branch
    assert len(segments) == 2 and segments[0].stop <= min(idx) and max(idx) < segments[1].start
    assert [i for s in segments for i in range(len(branch.points))[s]] == [
        i for i, pt in enumerate(branch.points) if pt.stable]
    step = 0.005
    up = np.round(np.arange(0.6, 1.3 + 1e-9, step), 6)
    jumps_up = _jumps(up, _oscillator_sweep(pb, up, [1.1, 0.0]))
    down = up[::-1]
    jumps_down = _jumps(down, _oscillator_sweep(pb, down, [1.1, 0.0]))
    assert len(jumps_up) == 1 and len(jumps_down) == 1
    a, b = jumps_up[0]
    assert a <= high <= b, (jumps_up, high)
    a, b = jumps_down[0]
    assert b <= low <= a, (jumps_down, low)


# ---- Floquet multipliers against a perturbed time integration -----------------------------------


@pytest.mark.slow
def test_floquet_multiplier_predicts_perturbation_decay(standard):
    """A stable orbit of the standard set (contact loss on): ln|mu_1| is the decay rate per period within 5 %."""
    pb = TransmissionProblem(standard)
    lam = 0.8
    orbit = solve_orbit(pb, pb.initial_state(lam, transient_periods=20), lam)
    assert orbit.stable and orbit.metrics["contact_loss1"] > 0.1
    predicted = math.log(abs(orbit.multipliers[0]))
    sigma = pb.scale()
    rng = np.random.default_rng(6)
    y_start = orbit.y + 1e-3 * sigma * rng.standard_normal(pb.dim)
    y = y_start
    periods = 400
    dev = []
    for _ in range(periods):
        y, _ = pb.evaluate(y, lam, orbit.key, False)
        dev.append(np.linalg.norm((y - orbit.y) / sigma))
    k = np.arange(1, periods + 1)
    sel = k >= 40
    measured = np.polyfit(k[sel], np.log(dev)[sel], 1)[0]
    assert measured == pytest.approx(predicted, rel=0.05), (measured, predicted)
    # the absolute 12-state sweep kernel shows the same decay: from the same start, its deviation after every
    # period is the reduced map's (one RK4 map in two coordinate sets). Round-off of ~1e-14 of the state over
    # deviations that stay above 1e-5 of the scale leaves ~1e-9 relative; rtol 1e-6 keeps a margin.
    check = 40
    hist = pb.history(y_start, lam, orbit.key, periods=check)
    steps = hist.shape[0] // check
    v = pack(standard)
    dev_abs = [np.linalg.norm((to_reduced(hist[(k + 1) * steps - 1], v) - orbit.y) / sigma) for k in range(check)]
    np.testing.assert_allclose(dev_abs, dev[:check], rtol=1e-6)
    # and it decayed: at least at half the rate ln|mu_1| per period the multiplier predicts
    assert dev_abs[-1] < dev_abs[0] * math.exp(0.5 * predicted * (check - 1)), (dev_abs[0], dev_abs[-1], predicted)


# ---- the standard set against its sweeps ----------------------------------------------------------


@pytest.fixture(scope="module")
def standard_response():
    p = Parameters()
    lo, hi = 0.8, 1.1
    res = continue_response(p, omega_h_start=lo, omega_h_stop=hi)
    grid = SweepSettings(omega_h_start=lo, omega_h_stop=hi, omega_h_step=0.01)
    sweeps = {d: sweep_states(p, d, settings=grid) for d in ("up", "down")}
    return p, res, sweeps


@pytest.mark.slow
def test_standard_stable_branches_coincide_with_sweeps(standard_response):
    """At every sweep point that is periodic (1, 2 or 4 excitation periods), a stable orbit found by continuation
    reproduces the sweep's metrics within 1 %."""
    p, res, sweeps = standard_response
    metrics = ("rms_dte1_um", "odte1_um", "kv1", "rms_dte2_um", "odte2_um", "kv2")
    compared = 0
    for direction, states in sweeps.items():
        for st in states:
            if st.period_multiple is None:
                continue
            best = math.inf
            for branch in res.branches:
                if st.period_multiple % branch.multiple:
                    continue
                pts = branch.points
                for a, b in zip(pts[:-1], pts[1:]):
                    if not (a.stable or b.stable) or not min(a.lam, b.lam) <= st.omega_h <= max(a.lam, b.lam):
                        continue
                    frac = 0.0 if b.lam == a.lam else (st.omega_h - a.lam) / (b.lam - a.lam)
                    # Newton from the orbit interpolated between two neighbours of the branch must converge
                    # (a ShootingError fails the test: the branch would not be resolved where a sweep runs)
                    pb = res.problem.with_multiple(branch.multiple)
                    orbit = solve_orbit(pb, a.y + frac * (b.y - a.y), st.omega_h)
                    if not orbit.stable:
                        continue
                    diff = max(abs(orbit.metrics[m] - st.row[m]) / abs(st.row[m]) for m in metrics)
                    best = min(best, diff)
            assert best < 0.01, (direction, st.omega_h, st.period_multiple, best)
            compared += 1
    assert compared >= 30


@pytest.mark.slow
def test_standard_sweep_jumps_lie_at_bifurcations(standard_response):
    """Every jump of the up and down sweeps (ODTE of either pair changes by > 15 % between points) lies within
    0.005 in omega_h (half a sweep step) of a fold or other bifurcation found by continuation; and the jump that
    closes the hysteresis loop in this window - the up sweep leaving its branch for the down sweep's - is
    there, at a fold."""
    p, res, sweeps = standard_response
    # switching events that change no stability are not where a sweep can jump (there are hundreds)
    places = np.array([b.lam for b in res.bifurcations if b.kind not in TRANSITION_KINDS or b.changes_stability])
    folds = np.array([b.lam for b in res.bifurcations if b.kind == "fold"])
    kinds = {b.kind for b in res.bifurcations}
    assert "fold" in kinds and "period_doubling" in kinds

    def distance(lo: float, hi: float, where: np.ndarray) -> float:
        return float(np.min(np.maximum(np.maximum(lo - where, where - hi), 0.0)))

    up_jumps = set()
    for direction, states in sweeps.items():
        omegas = np.array([s.omega_h for s in states])
        for metric in ("odte1_um", "odte2_um"):
            values = np.array([s.row[metric] for s in states])
            for a, b in _jumps(omegas, values, rel=0.15):
                assert distance(min(a, b), max(a, b), places) <= 0.005, (direction, metric, a, b, sorted(places))
                if direction == "up":
                    up_jumps.add((a, b))
    down = {round(s.omega_h, 6): s.row["odte2_um"] for s in sweeps["down"]}
    up = {round(s.omega_h, 6): s.row["odte2_um"] for s in sweeps["up"]}
    gap = {w: abs(up[w] - down[w]) / down[w] for w in up}
    closing = [(a, b) for a, b in up_jumps if gap[round(a, 6)] > 0.15 and gap[round(b, 6)] < 0.01]
    assert len(closing) == 1, (sorted(up_jumps), gap)
    assert distance(*closing[0], folds) <= 0.005, (closing, sorted(folds))


# ---- continuation in a parameter other than omega_h ------------------------------------------------


@pytest.mark.slow
def test_continuation_in_torque_matches_direct_shooting_and_time_integration(standard):
    """Continuation in torque_drive_Nm at omega_h = 0.8 with the default settings (steps relative to the start
    torque): at a few torques its orbit is the one direct shooting finds from the static state of that
    parameter set, and the stability it reports is what a time integration of a perturbed orbit shows (the
    perturbation shrinks by about max|mu| per period)."""
    omega_h = 0.8
    pb = TransmissionProblem(standard, parameter="torque_drive_Nm", omega_h=omega_h)
    assert pb.parameter_scale == standard.torque_drive_Nm
    lo, hi = standard.torque_drive_Nm, 1.6 * standard.torque_drive_Nm
    res = continue_branch(pb, pb.initial_state(lo, transient_periods=20), lo, hi)
    branch = res.branches[0]
    assert branch.stop_reason.startswith("reached"), branch.stop_reason
    # the default dlam_max (0.01) is relative to the start torque: at least 60 steps over +60 %
    assert len(branch.points) > 60
    assert np.max(np.abs(np.diff(branch.lam))) <= 0.0101 * lo
    assert branch.lam.max() == pytest.approx(hi)
    sigma = pb.scale()
    picks = [branch.points[0], branch.points[len(branch.points) // 2], branch.points[-1]]
    rng = np.random.default_rng(4)
    for pt in picks:
        direct = TransmissionProblem(standard.replace(torque_drive_Nm=pt.lam))
        assert direct.grid_key(omega_h) == pt.key
        orbit = solve_orbit(direct, direct.initial_state(omega_h, transient_periods=40), omega_h)
        assert np.max(np.abs((orbit.y - pt.y) / sigma)) < 1e-6
        assert orbit.metrics["odte1_um"] == pytest.approx(pt.metrics["odte1_um"], rel=1e-6)
        # stability by time integration of a perturbed orbit
        y = pt.y + 1e-4 * sigma * rng.standard_normal(pb.dim)
        periods = 300
        dev = []
        for _ in range(periods):
            y, _ = direct.evaluate(y, omega_h, pt.key, False)
            dev.append(np.linalg.norm((y - pt.y) / sigma))
        k = np.arange(1, periods + 1)
        rate = np.polyfit(k[k >= 60], np.log(dev)[k >= 60], 1)[0]
        assert (rate < 0.0) == pt.stable, (pt.lam, rate, pt.max_multiplier)
        assert rate == pytest.approx(math.log(pt.max_multiplier), rel=0.05, abs=1e-4)


# ---- multiple shooting ------------------------------------------------------------------------


def test_multiple_shooting_finds_the_single_shooting_orbit(standard):
    """16 segments (one per mesh period) and single shooting give the same orbit and multipliers."""
    lam = 0.88
    single = TransmissionProblem(standard, segments_per_period=1)
    multi = TransmissionProblem(standard)
    assert (single.segments, multi.segments) == (1, 16)
    y0 = single.initial_state(lam, transient_periods=30)
    a = solve_orbit(single, y0, lam)
    b = solve_orbit(multi, y0, lam)
    sigma = single.scale()
    assert np.max(np.abs((a.y - b.y) / sigma)) < 1e-8
    assert np.allclose(a.multipliers, b.multipliers, atol=1e-7)
    # the segment starts are the orbit's states after each mesh period
    assert np.max(np.abs((b.states - multi.segment_starts(b.y, lam, b.key)) / sigma)) < 1e-8
    with pytest.raises(ValueError, match="segments_per_period = 3"):
        TransmissionProblem(standard, segments_per_period=3)


@pytest.mark.slow
def test_unstable_middle_branch_of_the_main_resonance_joins_both_folds(standard):
    """From the up sweep's small orbit at 0.50 the branch turns at the fold near 0.72, runs back along the
    unstable middle branch (multipliers far beyond single shooting's reach) to the fold near 0.55 and up the
    large branch, which is the down sweep's: the jumps of both sweeps (0.71 -> 0.72 up, 0.55 -> 0.54 down)
    are at its ends."""
    states = {d: {round(s.omega_h, 6): s for s in sweep_states(standard, d)} for d in ("up", "down")}
    pb = TransmissionProblem(standard)
    start = solve_orbit(pb, states["up"][0.5].y, 0.5)
    assert start.stable
    res = continue_branch(pb, start, 0.5, 0.75, settings=ContinuationSettings(follow_period_doubling=False))
    branch = res.branches[0]
    assert branch.stop_reason.startswith("reached"), branch.stop_reason
    folds = sorted(b.lam for b in res.bifurcations if b.kind == "fold")
    assert folds[0] == pytest.approx(0.549, abs=0.002) and folds[-1] == pytest.approx(0.720, abs=0.002)
    inner = folds[1:-1]  # the large branch has a tiny S near 0.6975 (two folds 2e-4 apart)
    assert len(inner) % 2 == 0 and all(b - a < 1e-3 for a, b in zip(inner[::2], inner[1::2]))
    # the small branch loses stability at the upper fold; the large one gains it just above the lower fold
    # (where a multiplier comes in through -1: the period-2 orbits of the down sweep's end)
    gains = [b for b in res.bifurcations if b.changes_stability and abs(b.lam - folds[0]) < 0.002]
    assert [b.kind for b in gains] == ["period_doubling"]
    middle = [pt for pt in branch.points if not pt.stable]
    assert len(middle) > 10 and max(pt.max_multiplier for pt in middle) > 1e4
    # the large branch is the down sweep's at 0.6 (ODTE1 within 1 %)
    orbit = solve_orbit(pb, states["down"][0.6].y, 0.6)
    assert orbit.stable and orbit.metrics["odte1_um"] > 15.0
    large = [(pt.lam, pt.metrics["odte1_um"]) for pt in branch.points if pt.stable and pt.metrics["odte1_um"] > 15.0]
    lam, odte = np.array(large).T
    assert lam.min() < 0.6 < lam.max()
    order = np.argsort(lam)
    assert np.interp(0.6, lam[order], odte[order]) == pytest.approx(orbit.metrics["odte1_um"], rel=0.01)


@pytest.mark.parametrize(
    ("field", "value", "message"),
    [
        ("stagnation_ratio", 1.5, "stagnation_ratio = 1.5 is out of range; allowed: 0 < r < 1"),
        ("max_turn_deg", 0.0, "max_turn_deg = 0.0 is out of range; allowed: 0 < angle <= 180"),
        ("turn_ds_min", -1.0, "turn_ds_min = -1.0 is out of range; allowed: finite and > 0"),
        ("ds_min", 1.0, "ds_min = 1.0 is out of range; allowed: <= ds_max"),
    ],
)
def test_settings_reject_nonsense_naming_field_value_and_range(field, value, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(").replace(")", r"\)")):
        ContinuationSettings(**{field: value})
