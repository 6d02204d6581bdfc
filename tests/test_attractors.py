"""The attractor atlas at one parameter value and its tables: a system with a known answer, a symmetric one, the
transmission's coexisting responses, a point's two parts merged, families and the danger band (runs over omega_h:
tests/test_atlas_runs.py)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from twospeed.analysis.atlas import model_hooks
from twospeed.analysis.attractors import (
    PAIR34_COORDINATES,
    AtlasResult,
    AttractorSettings,
    OscillatorAtlas,
    TransmissionAtlas,
    atlas_point,
    box_part,
    danger_bands,
    default_seed_grid,
    design_chart,
    match_families,
    point_of,
)
from twospeed.analysis.continuation import BacklashOscillator, ContinuationSettings, continue_branch

# ---- a system with a known answer: the backlash oscillator between its two folds ----------------------

def test_oscillator_atlas_finds_the_two_stable_orbits_the_continuation_knows_and_none_extra():
    pb = BacklashOscillator()
    res = continue_branch(pb, np.array([1.1, 0.0]), 0.6, 1.3, settings=ContinuationSettings(), transient_periods=50)
    low, high = sorted(b.lam for b in res.bifurcations if b.kind == "fold")
    omega = 0.5 * (low + high)
    # the stable orbits at omega: Newton from the branch's stable points that bracket it
    branch = res.branches[0]
    known = []
    for a, b in zip(branch.points[:-1], branch.points[1:]):
        if (a.lam - omega) * (b.lam - omega) <= 0 and a.stable and b.stable:
            known.append(np.interp(omega, sorted([a.lam, b.lam]),
                                   [p.metrics["osc_x"] for p in sorted([a, b], key=lambda p: p.lam)]))
    assert len(known) == 2
    found = atlas_point(OscillatorAtlas(pb), omega, settings=AttractorSettings(states=64))
    assert [a.kind for a in found.attractors] == ["periodic", "periodic"]
    osc = sorted(a.metrics["osc_x"] for a in found.attractors)
    np.testing.assert_allclose(osc, sorted(known), rtol=0.02)
    assert all(a.period_multiple == 1 and a.max_multiplier < 1 for a in found.attractors)
    assert sum(a.box_count for a in found.attractors) == 64  # every start decided
    fractions = [found.basin(a) for a in found.attractors]
    assert all(lo <= f <= hi for f, lo, hi in fractions)


def test_extra_starts_join_the_box_attractors_or_add_their_own_and_leave_the_box_shares_alone():
    """A point is settled in two parts: rest and the box, then the extra starts knowing the box's orbits. An extra
    start on an orbit the box found joins it (named in reached_from, counted in no share); one on an orbit the
    box missed adds it with a zero share; the box's counts are those of the box settled alone."""
    pb = BacklashOscillator()
    res = continue_branch(pb, np.array([1.1, 0.0]), 0.6, 1.3, settings=ContinuationSettings(), transient_periods=50)
    low, high = sorted(b.lam for b in res.bifurcations if b.kind == "fold")
    omega = 0.5 * (low + high)
    model = OscillatorAtlas(pb)
    both = atlas_point(model, omega, settings=AttractorSettings(states=64))
    orbits = {round(a.metrics["osc_x"], 6): a.orbit.point.y for a in both.attractors}
    assert len(orbits) == 2
    narrow = AttractorSettings(states=16, amplitude=1e-3)  # every box start beside rest: one orbit only
    box = box_part(model, omega, settings=narrow)
    alone = point_of(model, omega, box, settings=narrow)
    assert len(alone.attractors) == 1 and alone.attractors[0].box_count == 16
    reached = alone.attractors[0].orbit.point.y
    missed = next(y for y in orbits.values() if np.max(np.abs(y - reached)) > 1e-3)
    merged = point_of(model, omega, box, [("sweep_up", reached + 1e-4), ("sweep_down", missed + 1e-4)],
                      settings=narrow)
    assert [(a.box_count, a.reached_from) for a in merged.attractors] == [(16, ("rest", "sweep_up")),
                                                                          (0, ("sweep_down",))]
    assert [merged.basin(a)[0] for a in merged.attractors] == [1.0, 0.0]
    assert merged.newton_calls > box.newton_calls  # the missed orbit was solved by the extra part
    with pytest.raises(ValueError, match=r"box is the box part of .* = .*; allowed: the box part of"):
        point_of(model, omega + 0.01, box, settings=narrow)  # another point's box part


# ---- a symmetric case: a parametrically forced double well, symmetric under x -> -x ------------------

class DoubleWell:
    """x'' + delta x' - x + x^3 = gamma x cos(omega t): odd in x at every phase, so P(-y) = -P(y).

    RK4 with its exact tangent (the variational equation stepped with the same stages)."""

    parameter = "omega"
    parameter_scale = 1.0
    dim = 2

    def __init__(self, *, delta: float = 0.4, gamma: float = 0.2, steps: int = 32, multiple: int = 1):
        self.delta, self.gamma, self.steps, self.multiple = delta, gamma, steps, multiple
        self.segments = multiple

    def scale(self):
        return np.ones(2)

    def grid_key(self, lam):
        return self.steps

    def _rhs(self, t, y, omega):
        x, v = y
        a = -self.delta * v + x - x**3 + self.gamma * x * math.cos(omega * t)
        jac = np.array([[0.0, 1.0], [1.0 - 3.0 * x * x + self.gamma * math.cos(omega * t), -self.delta]])
        return np.array([v, a]), jac

    def _period(self, y, omega, sens):
        h = 2.0 * math.pi / omega / self.steps
        t = 0.0
        for _ in range(self.steps):
            k1, j1 = self._rhs(t, y, omega)
            s1 = j1 @ sens
            k2, j2 = self._rhs(t + h / 2, y + h / 2 * k1, omega)
            s2 = j2 @ (sens + h / 2 * s1)
            k3, j3 = self._rhs(t + h / 2, y + h / 2 * k2, omega)
            s3 = j3 @ (sens + h / 2 * s2)
            k4, j4 = self._rhs(t + h, y + h * k3, omega)
            s4 = j4 @ (sens + h * s3)
            y = y + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            sens = sens + h / 6 * (s1 + 2 * s2 + 2 * s3 + s4)
            t += h
        return y, sens

    def evaluate(self, y, lam, key, jacobian):
        y, sens = np.array(y, dtype=float), np.eye(2)
        for _ in range(self.multiple):
            y, sens = self._period(y, lam, sens)
            if not np.isfinite(y).all():
                from twospeed.analysis.continuation import ShootingError

                raise ShootingError("blew up", parameter=lam, iterations=0, residual=math.inf)
        return y, (sens if jacobian else None)

    def evaluate_segments(self, ys, lam, key, jacobian):
        one = self.with_multiple(1)
        ends = [one.evaluate(y, lam, key, True) for y in ys]
        return np.array([e[0] for e in ends]), (np.array([e[1] for e in ends]) if jacobian else None)

    def segment_starts(self, y, lam, key):
        out, cur = np.empty((self.multiple, 2)), np.array(y, dtype=float)
        for k in range(self.multiple):
            out[k] = cur
            cur, _ = self.with_multiple(1).evaluate(cur, lam, key, False)
        return out

    def metrics(self, y, lam, key):
        return {"omega": float(lam), "x_mean": float(self.segment_starts(y, lam, key)[:, 0].mean())}

    def with_multiple(self, multiple):
        return DoubleWell(delta=self.delta, gamma=self.gamma, steps=self.steps, multiple=multiple)


class DoubleWellAtlas(OscillatorAtlas):
    """The double well in the atlas: the box |x|, |x'| <= amplitude about the origin (symmetric)."""

    state_names = ("x", "v")

    def __init__(self):
        self.oscillator = DoubleWell()
        self._problems = {1: self.oscillator}

    def decay_rate(self):
        return 0.5 * self.oscillator.delta

    def describe(self):
        return {"model": "double well"}


SYMMETRIC = AttractorSettings(states=64, amplitude=1.5, transient_periods=16, max_periods=64, test_periods=8,
                              window_periods=64, lyapunov_periods=64, metric_periods=4)


@pytest.mark.slow
def test_basin_fractions_of_a_symmetric_case_match_its_symmetry():
    found = atlas_point(DoubleWellAtlas(), 1.7, settings=SYMMETRIC)
    periodic = [a for a in found.attractors if a.kind == "periodic"]
    assert len(periodic) == 2
    left, right = sorted(periodic, key=lambda a: a.metrics["x_mean"])
    assert left.metrics["x_mean"] == pytest.approx(-right.metrics["x_mean"], rel=1e-6)  # mirror images
    assert left.box_count + right.box_count == 64
    # the start from rest is the saddle x = 0, which the symmetry holds: an orbit, but not an attractor
    others = [a for a in found.attractors if a.kind != "periodic"]
    assert [(a.kind, a.box_count, a.reached_from) for a in others] == [("unresolved", 0, ("rest",))]
    f_left, lo_left, hi_left = found.basin(left)
    f_right, lo_right, hi_right = found.basin(right)
    assert lo_left <= 0.5 <= hi_left and lo_right <= 0.5 <= hi_right
    # mirrored starts land on mirrored attractors: the same start set mirrored gives the counts swapped
    model = DoubleWellAtlas()
    from twospeed.analysis.attractors.settle import Settling

    starts = np.random.default_rng(7).uniform(-1.5, 1.5, size=(24, 2))
    plus = Settling(model, 1.7, SYMMETRIC)
    labels_plus = plus.run(starts)
    minus = Settling(model, 1.7, SYMMETRIC)
    labels_minus = minus.run(-starts)
    side_plus = [np.sign(plus.orbits[i].phases[0, 0]) for i in labels_plus]
    side_minus = [np.sign(minus.orbits[i].phases[0, 0]) for i in labels_minus]
    assert side_plus == [-x for x in side_minus]


# ---- the transmission ------------------------------------------------------------------------------

SMALL_ODTE1_MAX_UM = 6.0


def test_transmission_at_1_5_small_and_large_responses_coexist(standard):
    found = atlas_point(TransmissionAtlas(standard), 1.5, settings=AttractorSettings(states=8))
    periodic = [a for a in found.attractors if a.kind == "periodic"]
    assert len(periodic) == len(found.attractors)
    odte1 = sorted(a.metrics["odte1_um"] for a in periodic)
    assert odte1[0] < SMALL_ODTE1_MAX_UM < 2 * SMALL_ODTE1_MAX_UM < odte1[-1]
    rest = [a for a in periodic if "rest" in a.reached_from]
    assert len(rest) == 1 and rest[0].metrics["odte1_um"] < SMALL_ODTE1_MAX_UM  # rest lands on the small one
    assert all(a.max_multiplier < 1 for a in periodic)
    assert sum(a.box_count for a in found.attractors) == 8
    ys = [a.orbit.phases[0] for a in periodic]
    for i in range(len(ys)):  # deduplicated
        for j in range(i):
            assert np.max(np.abs(ys[i] - ys[j])) > 1e-3


@pytest.mark.slow
def test_transmission_at_1_9_is_chaotic_with_the_settled_kv1(standard):
    """The large response at 1.90 is chaotic (Kv1 about 3.76, ODTE1 about 10.5 um, as measured from outside)."""
    found = atlas_point(TransmissionAtlas(standard), 1.9, settings=AttractorSettings(states=6))
    chaotic = [a for a in found.attractors if a.kind == "chaotic"]
    assert chaotic and all(a.lyapunov > 50.0 for a in chaotic)
    assert max(a.metrics["kv1"] for a in chaotic) == pytest.approx(3.76, abs=0.05)
    assert max(a.metrics["odte1_um"] for a in chaotic) == pytest.approx(10.5, abs=0.3)


@pytest.mark.slow
def test_a_slow_start_onto_a_period_9_orbit_is_periodic_not_unresolved(standard):
    """At omega_h 1.58 with 500 N m of drive torque every start contracts onto one of two stable period-9 orbits
    (beyond the multiples 1-4 Newton tries): their clouds nearly repeat after 9 periods, so Newton tries 9."""
    found = atlas_point(TransmissionAtlas(standard.replace(torque_drive_Nm=500.0)), 1.58,
                        settings=AttractorSettings(states=4))
    assert [(a.kind, a.period_multiple) for a in found.attractors] == [("periodic", 9), ("periodic", 9)]
    assert sum(a.box_count for a in found.attractors) == 4 and all(a.max_multiplier < 1 for a in found.attractors)


@pytest.mark.slow
def test_the_large_response_at_1_5_comes_as_phase_copies_one_mesh_period_apart(standard):
    """Two stable large orbits with basins of their own, the same pair-12 motion one pair-12 mesh period
    apart: distinct attractors, one response (one family, its copies counted, basins summed)."""
    model = TransmissionAtlas(standard)
    found = atlas_point(model, 1.5, settings=AttractorSettings(states=32))
    result = AtlasResult(table=pd.DataFrame(found.rows()), **model_hooks(model))
    table = result.table
    large = table[table.odte1_um > 2 * SMALL_ODTE1_MAX_UM]
    small = table[table.odte1_um < SMALL_ODTE1_MAX_UM]
    assert len(large) == 2 and len(small) == 1
    assert (large.box_count > 0).all()  # each copy has a basin: distinct attractors
    a, b = (np.array([r[f"poincare_{n}"] for n in model.state_names]) / model.base.scale()
            for _, r in large.iterrows())
    assert np.max(np.abs(a - b)) > 0.1  # different states at the same excitation phase
    shifted = model.phase_states(a * model.base.scale(), 1.5, 1)
    keep = [i for i in range(len(a)) if i not in PAIR34_COORDINATES]
    gaps = np.max(np.abs(shifted - b[keep]), axis=1)
    assert gaps.min() < 0.01 < gaps[0] and int(np.argmin(gaps)) % 2 == 1  # an odd number of mesh periods on
    assert set(large.copy_of) == {int(large.attractor.iloc[0])} and (large.copies == 2).all()
    assert small.copies.item() == 1 and small.copy_of.item() == small.attractor.item()
    assert large.response_basin_fraction.iloc[0] == pytest.approx(large.basin_fraction.sum())
    assert large.kv1.max() / large.kv1.min() - 1 < 1e-4  # the same pair-12 response
    assert len(set(large.family)) == 1 and result.families[large.family.iloc[0]].copies == 2


# ---- families and the danger band on a constructed table -------------------------------------------

def _row(w, i, kind, k, frac, kv1, c, *, reached="", mu_plus=math.nan, mu_minus=math.nan):
    return {"omega_h": w, "attractor": i, "kind": kind, "period_multiple": k, "basin_fraction": frac,
            "basin_fraction_low": 0.0, "basin_fraction_high": 1.0, "kv1": kv1, "kv2": 2.0, "odte1_um": 3 * kv1,
            "odte2_um": 1.0, "osc_windup_mrad": 0.1, "reached_from": reached, "mu_plus": mu_plus,
            "mu_minus": mu_minus, "centroid_x": c, "centroid_v": 0.0}


def test_families_match_by_centroid_and_name_their_transitions():
    rows = []
    for j, w in enumerate([1.0, 1.01, 1.02, 1.03]):
        rows.append(_row(w, 0, "periodic", 1, 0.5, 2.0, 0.01 * j, reached="sweep_up"))
        if j <= 1:  # a large orbit that folds away after 1.01
            rows.append(_row(w, 1, "periodic", 1, 0.5, 4.0, 2.0 + 0.01 * j, mu_plus=0.97 if j == 1 else 0.5))
        if j == 2:  # doubles at 1.02 ...
            rows.append(_row(w, 1, "periodic", 2, 0.5, 4.2, 2.02))
        if j == 3:  # ... and turns chaotic
            rows.append(_row(w, 1, "chaotic", math.nan, 0.5, 4.4, 2.03))
    table = pd.DataFrame(rows)
    labels, families = match_families(table)
    main = families[labels[0]]
    assert (main.start, main.stop, main.birth, main.death) == (1.0, 1.03, "range_end", "range_end")
    large = families[labels[1]]
    assert (large.stop, large.death) == (1.01, "period_doubling")  # the period-2 orbit beside it takes over
    doubled = next(f for f in families if f.period_multiple == 2)
    assert (doubled.birth, doubled.death) == ("period_doubling", "crisis")
    # without the period-2 orbit, the end is named from its multiplier: a fold
    labels, families = match_families(table[table.period_multiple != 2].reset_index(drop=True))
    assert families[labels[1]].death == "fold"


def test_phase_copies_are_one_family_whichever_copy_leads():
    """Two copies (the same two-phase orbit, started one phase apart) at three omega_h, the one with the
    larger basin changing; a third orbit that is no copy. The copies are one family, counted twice. Two
    chaotic clouds with the same pair-12 metrics are copies, a third with another Kv1 is not."""
    orbit = {0: np.array([[0.0, 0.0], [1.0, 0.5]]), 1: np.array([[1.0, 0.5], [0.0, 0.0]]),
             2: np.array([[3.0, 0.0], [3.2, 0.1]])}
    rows = []
    for j, w in enumerate([1.0, 1.01, 1.02]):
        first = 0.25 if j == 1 else 0.5  # the other copy leads at 1.01
        rows += [_row(w, 0, "periodic", 1, first, 4.0, 0.2 + 0.01 * j), _row(w, 1, "periodic", 1, 0.75 - first,
                                                                             4.0, 0.8 + 0.01 * j),
                 _row(w, 2, "periodic", 1, 0.25, 2.0, 3.1, reached="sweep_up")]
    table = pd.DataFrame(rows)
    table["box_count"] = (table.basin_fraction * 64).astype(int)
    result = AtlasResult(table=table, phase_states=lambda r: orbit[int(r["attractor"])])
    t = result.table
    assert list(t.copies) == [2, 2, 1] * 3
    clouds = pd.DataFrame([_row(1.0, 0, "chaotic", math.nan, 0.3, 5.0, 1.0), _row(1.0, 1, "chaotic", math.nan, 0.2,
                                                                                5.01, 1.6),
                           _row(1.0, 2, "chaotic", math.nan, 0.1, 5.2, 2.2)]).assign(box_count=[19, 13, 6])
    assert list(AtlasResult(table=clouds, phase_states=lambda r: None).table.copies) == [2, 2, 1]
    assert list(t.copy_of) == [0, 0, 2, 1, 1, 2, 0, 0, 2]  # the copy with the larger basin leads
    assert list(t.response_basin_fraction) == [0.75, 0.75, 0.25] * 3
    copies = t[t.attractor < 2]
    assert copies.family.nunique() == 1 and t[t.attractor == 2].family.nunique() == 1
    families = {f.family: f for f in result.families}
    assert len(families) == 2 and families[copies.family.iloc[0]].copies == 2
    assert families[copies.family.iloc[0]].max_basin_fraction == 0.75
    assert result.chart.responses.tolist() == [2, 2, 2]


def test_danger_band_edges_and_worst_values():
    rows = []
    for j, w in enumerate(np.round(np.arange(1.0, 1.1, 0.01), 2)):
        rows.append(_row(w, 0, "periodic", 1, 0.9, 2.0, 0.0, reached="sweep_up;rest"))
        if 3 <= j <= 6:
            rows.append(_row(w, 1, "chaotic", math.nan, 0.1, 3.0 + j / 10, 2.0))
        if j == 8:  # clearly higher but below the basin threshold and reached by no sweep: not attainable
            rows.append(_row(w, 1, "periodic", 1, 0.005, 5.0, 2.0))
    chart = design_chart(pd.DataFrame(rows), threshold=0.01)
    bands = danger_bands(chart)
    assert len(bands) == 1
    band = bands[0]
    assert (band.omega_h_low, band.omega_h_high, band.points) == (1.03, 1.06, 4)
    assert band.worst_kv1 == pytest.approx(3.6) and band.worst_kv1_at == pytest.approx(1.06)
    assert band.main_kv1_there == pytest.approx(2.0)
    assert chart.loc[chart.omega_h == 1.08, "worst_kv1"].item() == pytest.approx(2.0)


def test_default_seed_grid_is_every_tenth_inside_the_range():
    assert default_seed_grid(0.1, 2.5) == pytest.approx(np.arange(2, 25) / 10)
    assert default_seed_grid(1.25, 1.75) == pytest.approx([1.3, 1.4, 1.5, 1.6, 1.7])


def test_bad_settings_name_the_field():
    with pytest.raises(ValueError, match="states"):
        AttractorSettings(states=0)
    with pytest.raises(ValueError, match="amplitude"):
        AttractorSettings(amplitude=float("nan"))
    with pytest.raises(ValueError, match="multiples"):
        AttractorSettings(multiples=(2, 1))


@pytest.mark.slow
def test_families_of_the_oscillator_name_its_fold_and_its_grazing_point():
    """Between its folds the backlash oscillator's small orbit, in contact throughout, grazes the backlash
    edge where the linear response amplitude F_a / |1 - Omega^2 + 2 i zeta Omega| reaches x_static - b = 0.1:
    Omega^2 = (1.99 - sqrt(0.1201)) / 2 (F_a = 0.02, zeta = 0.05), 0.90655; it folds 0.003 above."""
    from twospeed.analysis.continuation.events import event_signature

    pb = BacklashOscillator()
    model = OscillatorAtlas(pb)
    grid = np.round(np.arange(0.78, 0.9301, 0.005), 4)
    table = pd.DataFrame([r for w in grid for r in atlas_point(model, w, settings=AttractorSettings(states=48)).rows()])

    def signature(row):
        y = np.array([row["poincare_x"], row["poincare_v"]])
        return event_signature(model.problem(int(row["period_multiple"])).switching(y, float(row["omega"])))

    grazing = math.sqrt((1.99 - math.sqrt(0.1201)) / 2)
    labels, families = match_families(table, parameter="omega", signature=signature)
    assert len(families) == 2
    small = next(f for f in families if f.start == 0.78)
    assert (small.stop, small.death) == (0.905, "grazing")
    assert small.death_at == pytest.approx(grazing, abs=1e-3)
    # with the continuation's bifurcations the death is its fold, the grazing named on the way
    res = continue_branch(pb, np.array([1.1, 0.0]), 0.6, 1.3, settings=ContinuationSettings(), transient_periods=50)
    folds = sorted(b.lam for b in res.bifurcations if b.kind == "fold")
    _, families = match_families(table, parameter="omega", signature=signature,
                                 bifurcations=[b.row("omega") for b in res.bifurcations])
    small = next(f for f in families if f.start == 0.78)
    large = next(f for f in families if f.start != 0.78)
    assert (small.death, small.death_at) == ("fold", pytest.approx(folds[1]))
    assert small.death_events.startswith("grazing (mesh) at 0.906")
    assert (large.start, large.birth, large.birth_at) == (0.8, "fold", pytest.approx(folds[0]))
