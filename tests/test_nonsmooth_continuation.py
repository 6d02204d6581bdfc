"""Non-smooth continuation: event signatures along an orbit, transitions between orbits, grazing located at an
analytic parameter, and the standard set's isola past its transitions (and the windows that its step-end
signature misses)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from twospeed.analysis.attractors import attractor_seeds
from twospeed.analysis.continuation import (
    BacklashOscillator,
    ContinuationSettings,
    TransmissionProblem,
    continue_branch,
    solve_orbit,
)
from twospeed.analysis.continuation.events import SwitchingSamples, event_signature, transitions

# ---- event signatures along an orbit -------------------------------------------------------------


def test_intervals_of_a_periodic_sequence_join_across_the_period_end():
    """A run through the last step and the first is one interval; counts, lengths and fractions follow."""
    g = np.array([1.0, 1.0, -1.0, -1.0, 2.0, -1.0, -1.0, 0.5])  # active at 7, 0, 1 (one run) and at 4
    sig = event_signature(SwitchingSamples(steps=8, step_s=0.1, values={("mesh", "contact_loss"): g},
                                           units={("mesh", "contact_loss"): "m"}))
    runs = sorted((iv.start, iv.length) for iv in sig.of("mesh", "contact_loss"))
    assert runs == [(4, 1), (7, 3)]
    assert sig.count("mesh", "contact_loss") == 2
    assert sig.fraction("mesh", "contact_loss") == pytest.approx(4 / 8)


@pytest.mark.parametrize("law, omega_h", [("displacement", 0.95), ("displacement", 1.5), ("velocity", 1.5)])
def test_event_signature_fractions_are_the_kernel_metrics(standard, law, omega_h):
    """The signature's step-end regimes are those the sweep kernel counts: its fractions equal the metrics
    contact_loss1/2, back_contact1/2 and overrun of the same orbit (same steps, same comparisons)."""
    pb = TransmissionProblem(standard.replace(clutch_law=law))
    y = pb.initial_state(omega_h, transient_periods=30)
    sig = event_signature(pb.switching(y, omega_h))
    row = pb.metrics(y, omega_h, pb.grid_key(omega_h))
    assert sig.steps == pb.steps_per_orbit(pb.grid_key(omega_h))
    pairs = {("mesh12", "contact_loss"): "contact_loss1", ("mesh34", "contact_loss"): "contact_loss2",
             ("mesh12", "back_contact"): "back_contact1", ("mesh34", "back_contact"): "back_contact2",
             ("clutch", "overrun"): "overrun"}
    for key, column in pairs.items():
        assert sig.fraction(*key) == pytest.approx(row[column], abs=1.0 / sig.steps), (key, column)
    assert sig.count("mesh12", "contact_loss") > 0  # the comparison is not between zeros only


def test_transitions_name_the_extremum_that_crossed_the_switching_surface():
    """Between two oscillator orbits, one in contact throughout and one that loses it once per period, the one
    transition is the contact-loss onset at the orbit's lowest point, with the refined minimum depths."""
    pb = BacklashOscillator(force_mean=0.1, force_amplitude=0.02)
    orbits = []
    for omega in (0.85, 0.95):
        y = np.array([1.1, 0.0])
        for _ in range(100):
            y, _ = pb.evaluate(y, omega, pb.grid_key(omega), False)
        orbits.append(event_signature(pb.switching(y, omega)))
    before, after = orbits
    assert before.count("mesh", "contact_loss") == 0 and after.count("mesh", "contact_loss") == 1
    (t,) = transitions(before, after)
    assert (t.kind, t.element, t.regime, t.change) == ("grazing", "mesh", "contact_loss", "onset")
    assert t.value_before < 0.0 <= t.value_after
    assert t.value_after == pytest.approx(after.margins[("mesh", "contact_loss")])
    assert transitions(after, before)[0].change == "end"


def test_backlash_oscillator_grazing_is_located_at_the_analytic_parameter():
    """x'' + 0.1 x' + f(x; 1) = 0.1 + 0.02 cos(W t) stays in contact while its linear response does: the
    response b + F_m + Re(H e^(i W t)), H = F_a / (1 - W^2 + 2 i zeta W), grazes the backlash edge where
    |H| = F_m, (1 - W^2)^2 + 4 zeta^2 W^2 = (F_a / F_m)^2: at W = 0.906489 (contact loss begins on the way up)
    and W = 1.080869 (it ends past the resonance). The continuation names both events and places them there.

    Located by regula falsi (4 solves) they agree to 1e-5 (measured 9e-7: the RK4 map's O(h^4) response at 128
    steps and the sampled minimum's refinement); interpolated between the orbits around them (the default
    where the stability does not change), to 1e-3 (measured 3e-4 and 7e-4 with steps of 0.01 in W).
    A sign or interpolation error would put them off by the step (1e-2) or miss them.
    """
    zeta, f_mean, f_amp = 0.05, 0.1, 0.02
    analytic = np.sort(np.sqrt(np.roots([1.0, 4.0 * zeta**2 - 2.0, 1.0 - (f_amp / f_mean) ** 2])))
    pb = BacklashOscillator(zeta=zeta, backlash_half=1.0, force_mean=f_mean, force_amplitude=f_amp,
                            steps_per_period=128)
    for settings, tol in ((ContinuationSettings(interpolate_events=False, event_solves=4), 1e-5),
                          (ContinuationSettings(), 1e-3)):
        res = continue_branch(pb, np.array([1.1, 0.0]), 0.6, 1.3, settings=settings, transient_periods=50)
        grazings = sorted((b for b in res.bifurcations if b.kind == "grazing"), key=lambda b: b.lam)
        assert [b.detail for b in grazings] == ["mesh contact loss begins with increasing omega",
                                                "mesh contact loss ends with increasing omega"]
        np.testing.assert_allclose([b.lam for b in grazings], analytic, rtol=0.0, atol=tol)
        assert all(not b.changes_stability for b in grazings)


def _stable_odte1_at(branches, omega_h: float) -> list[float]:
    """ODTE1 (um) interpolated at omega_h on every step of the branches whose two orbits are stable."""
    out = []
    for b in branches:
        for p0, p1 in zip(b.points[:-1], b.points[1:]):
            if p0.stable and p1.stable and min(p0.lam, p1.lam) <= omega_h <= max(p0.lam, p1.lam) and p0.lam != p1.lam:
                frac = (omega_h - p0.lam) / (p1.lam - p0.lam)
                out.append(p0.metrics["odte1_um"] + frac * (p1.metrics["odte1_um"] - p0.metrics["odte1_um"]))
    return out


@pytest.mark.slow
def test_isola_goes_on_past_its_transitions_onto_the_stable_orbits_beside_it(standard):
    """The large-response isola of the standard set: where a real multiplier passes +1 without a fold the
    continuation names the transition and follows the branches born there, which carry the stable orbits that
    a time integration settles on beside the unstable isola (issue 19: ODTE1 about 12.05 um at 1.81 and
    9.77 um at 1.96, where the isola's own orbits are unstable).

    - 1.804: the isola's 2-mesh-period pattern doubles smoothly (a pitchfork of the period map: the multiplier
      is 1 to 1e-3 where it is located, and no switching event is near);
    - 1.980: the multiplier jumps across +1 (to 1.5) just past the grazing at 1.9794 where every mesh-12
      contact-loss interval splits (a brief contact in each): a grazing transition.
    - Time integration from the isola orbit (3000 periods) settles on a stable orbit that a continued branch
      marked stable reproduces to 0.3 % in ODTE1, at 1.81 and 1.96 and also at 1.825 and 1.95, where the
      branches born at the 4- and 8-mesh-period doublings carry it.
    """
    problem = TransmissionProblem(standard)
    large = max((pt for pb, pt in attractor_seeds(problem, [1.75]) if pb.multiple == 1),
                key=lambda pt: pt.metrics["odte1_um"])
    res = continue_branch(problem, large, 1.74, 2.06)
    isola = res.branches[0]
    on_isola = [b for b in res.bifurcations if b.branch == 0 and b.changes_stability and b.kind != "fold"]
    assert [(b.kind, round(b.lam, 3)) for b in on_isola] == [("subharmonic_doubling", 1.804), ("grazing", 1.98)]
    pitchfork, graze = on_isola
    assert abs(pitchfork.critical_multiplier) == pytest.approx(1.0, abs=1e-3)
    assert abs(graze.critical_multiplier) > 1.1 and "mesh12 contact loss splits" in graze.detail
    assert pitchfork.child_branch is not None and graze.child_branch is not None
    for omega_h, odte1 in ((1.81, 12.05), (1.825, None), (1.95, None), (1.96, 9.77)):
        near = min(isola.points, key=lambda p: abs(p.lam - omega_h) if p.metrics["odte1_um"] > 5 else 9.0)
        y = near.y.copy()
        for _ in range(3000):
            y, _ = problem.evaluate(y, omega_h, problem.grid_key(omega_h), False)
        settled = solve_orbit(problem, y, omega_h)
        assert settled.stable
        if odte1 is not None:
            assert not near.stable
            assert settled.metrics["odte1_um"] == pytest.approx(odte1, rel=0.003)
        continued = _stable_odte1_at(res.branches[1:], omega_h)
        assert any(v == pytest.approx(settled.metrics["odte1_um"], rel=0.003) for v in continued), (omega_h, continued)


@pytest.mark.slow
def test_isola_window_at_1_78_changes_stability_without_a_step_end_event(standard):
    """The limitation of docs/validation.md 5.8: on the isola's large orbit a real multiplier passes +1 smoothly
    at 1.7808 and the orbit is stable again at 1.7870, where RK4 stages (not step ends) cross pair 12's backlash
    edge - and the step-end event signature does not change anywhere in between, so a continuation step over the
    window sees two stable orbits with one signature."""
    problem = TransmissionProblem(standard)
    orbit = max((pt for pb, pt in attractor_seeds(problem, [1.75]) if pb.multiple == 1),
                key=lambda pt: pt.metrics["odte1_um"])
    path = np.r_[np.arange(1.752, 1.7795, 0.002), np.arange(1.7800, 1.7860, 0.0005), np.arange(1.7860, 1.78725, 1e-4)]
    orbits = {}
    for omega_h in np.round(path, 5):
        orbit = solve_orbit(problem, orbit.y, float(omega_h))  # natural continuation: Newton from the last orbit
        orbits[float(omega_h)] = orbit
    assert orbits[1.78].stable and orbits[1.7869].max_multiplier > 1.0 and orbits[1.7872].stable
    unstable = [w for w, pt in orbits.items() if not pt.stable]
    assert min(unstable) == pytest.approx(1.781, abs=6e-4) and max(unstable) == pytest.approx(1.7869, abs=1.5e-4)
    assert all(pt.multipliers[0].real > 1.0 for w, pt in orbits.items() if w in unstable)  # real, through +1
    first = event_signature(problem.switching(orbits[1.78].y, 1.78))
    for omega_h in (1.7805, 1.782, 1.785, 1.7868, 1.7872):
        assert transitions(first, event_signature(problem.switching(orbits[omega_h].y, omega_h))) == []


def test_stable_window_at_1_20_changes_stability_without_a_step_end_event(standard):
    """docs/validation.md 5.1, family 6: the atlas's stable large period-1 orbit at omega_h 1.20 (one box start)
    is stable down to 1.19996 and unstable from 1.19994 (largest multiplier 1.22), by natural continuation
    from it, while the step-end event signature stays the same: the continuation's branch steps over the
    window with no transition to stop at."""
    atlas = pd.read_csv(Path(__file__).resolve().parents[1] / "docs" / "data" / "atlas" / "attractors.csv")
    row = atlas[(atlas.omega_h.round(3) == 1.2) & (atlas.kind == "periodic") & (atlas.kv1 > 4.5)].iloc[0]
    problem = TransmissionProblem(standard)
    orbit = solve_orbit(problem, row[[c for c in atlas.columns if c.startswith("poincare_")]].to_numpy(float), 1.2)
    assert orbit.stable and orbit.metrics["kv1"] == pytest.approx(4.9857, abs=1e-3)
    signature = event_signature(problem.switching(orbit.y, 1.2))
    orbits = {}
    for omega_h in (1.19998, 1.19996, 1.19994, 1.19992):
        orbit = solve_orbit(problem, orbit.y, omega_h)
        orbits[omega_h] = orbit
        assert transitions(signature, event_signature(problem.switching(orbit.y, omega_h))) == []
    assert orbits[1.19998].stable and orbits[1.19996].stable
    assert not orbits[1.19994].stable and orbits[1.19994].max_multiplier > 1.1
    assert orbits[1.19994].metrics["kv1"] == pytest.approx(orbits[1.19996].metrics["kv1"], rel=1e-4)  # one orbit
