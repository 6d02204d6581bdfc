"""Where each start of an ensemble settles at one parameter value: a stable periodic orbit, or a cloud.

The starts are integrated together by whole excitation periods (:meth:`.models.AtlasModel.advance`). At test points
(after ``transient_periods``, then 4x, 16x, ... up to the budget of ``settle_decays`` decay times of the
least damped linear mode) each start is tried against every
stable periodic orbit known so far by the *capture test*: with e_0 its scaled deviation from the orbit
(in the orbit's nearest phase) and M the orbit's monodromy matrix, the deviation m periods later must
equal M^(m/k) e_0 to ``prediction_tol`` |e_0|. The linearisation then holds along the whole test
horizon, which spans several periods of the slowest (drive-line) mode, and all multipliers lie inside the
unit circle, so the start converges to the orbit: it is decided without waiting the thousands of mesh
periods that mode needs to decay. At the first ``newton_checkpoints`` test points, starts not captured
get Newton on the k-period map (:func:`twospeed.analysis.continuation.solve_orbit`, exact Jacobians,
k in ``multiples``), until ``newton_misses`` starts in a row found nothing; a stable orbit found is
added to the known ones and tried at once.

A start still free after the budget is non-periodic: its next ``window_periods`` Poincare points are
its cloud. Clouds are grouped into attractors by their set distance, and each group is decided from its
first member: Newton once more (a periodic orbit whose transient outlasted the schedule); else the largest
Lyapunov exponent (:func:`twospeed.analysis.nonlinear.largest_lyapunov_map`, on the period map) gives
``chaotic`` (above the tolerance, half the least damped linear decay rate), ``quasi_periodic`` (zero
within it, and the cloud's second half spread as wide as its first: a torus, not a slow spiral) or
``unresolved`` with the reason. A member of a contracting group whose last half-window stays within
``near_tol`` of a stable orbit settles on that orbit: near a grazing orbit the linear prediction of the
capture test and Newton fail while the start still converges.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.spatial import cKDTree

from ..continuation import ContinuationSettings, OrbitPoint, ShootingError, solve_orbit
from ..nonlinear import find_period, largest_lyapunov_map
from .models import AtlasModel
from .settings import AttractorSettings

__all__ = ["PeriodicOrbit", "CloudGroup", "Settled", "Settling", "BLEW_UP", "LYAPUNOV_ALIGN_PERIODS", "NEWTON"]

BLEW_UP = "the integration blew up"
LYAPUNOV_ALIGN_PERIODS = 32
"""Periods the separation vector aligns with the most unstable direction before the exponent is averaged."""
LYAPUNOV_SEPARATION = 1e-7
"""Separation of the two trajectories of the exponent (scaled state norm)."""
NEWTON = ContinuationSettings(max_newton=8)
"""Newton of the attractor search: the continuation's tolerances, fewer iterations (a start far from any
orbit should fail fast)."""
LONG_PERIOD_MAX = 32
"""Longest period (excitation periods) Newton tries, beyond ``multiples``, on a cloud that nearly repeats."""
RECURRENCE_FRACTION = 0.1
"""A cloud's last half nearly repeats after k periods when its k clusters' radius is below this share of its
spread."""
SAME_PERIOD_TOL = 1e-6
"""An orbit of k periods is one of d | k periods when it repeats after d to this (scaled; Newton: 1e-9)."""


@dataclass
class PeriodicOrbit:
    """A stable periodic orbit at the parameter value, with what the capture test needs."""

    multiple: int
    point: OrbitPoint
    phases: np.ndarray
    """Scaled Poincare points at the starts of its excitation periods (multiple, dim); row 0 = point.y."""
    horizon: int
    """Periods of the capture test: test_periods rounded up to a multiple of ``multiple``."""
    propagator: np.ndarray
    """Scaled monodromy matrix to the power horizon / multiple."""


@dataclass
class CloudGroup:
    """Starts whose clouds lie on one non-periodic set, and how it was decided."""

    members: list[int]
    cloud: np.ndarray
    """Scaled Poincare points of the first member (window_periods + 1, dim)."""
    state: np.ndarray
    """The first member's state at the end of its cloud."""
    kind: str = "unresolved"
    reason: str = ""
    lyapunov: float = math.nan
    """Largest Lyapunov exponent (per model time unit; 1/s for the transmission)."""
    lyapunov_stderr: float = math.nan


def _max_abs(a: np.ndarray) -> np.ndarray:
    return np.max(np.abs(a), axis=-1)


def _spacing(cloud: np.ndarray) -> float:
    """Median distance from the cloud's second half to its first: how finely the cloud samples its set."""
    half = len(cloud) // 2
    return float(np.median(cKDTree(cloud[:half]).query(cloud[half:])[0]))


def _cloud_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Symmetric median nearest-neighbour distance between two point clouds."""
    return max(float(np.median(cKDTree(b).query(a)[0])), float(np.median(cKDTree(a).query(b)[0])))


def _spread(points: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum((points - points.mean(axis=0)) ** 2, axis=1))))


@dataclass
class Settled:
    """Where a set of starts settled: their origins and labels, and the orbits and groups the labels index.

    A point's box (with rest) and its extra starts are settled apart, the extra ones knowing the box's orbits
    and groups (``Settling(known=...)``), so the box can run before the extra starts are known; a box start
    left in a group is then tried on the orbits the extra starts found (:meth:`Settling.join`)."""

    lam: float
    """The parameter value the starts were settled at."""
    origins: tuple[str, ...]
    labels: list[int | str]
    """As :attr:`Settling.run` returns them: an orbit index, -1 - group index, or BLEW_UP."""
    orbits: list[PeriodicOrbit]
    groups: list[CloudGroup]
    newton_calls: int
    tails: dict[int, np.ndarray] = field(default_factory=dict)
    """The scaled last half-window of each start left in a group (its cloud's end: what :meth:`Settling.join`
    tries on orbits found later)."""


class Settling:
    """The starts of one parameter value and where they settle (``labels``), with the orbits and clouds found.

    labels[i] >= 0: orbit index in ``orbits``; -1 - g: cloud group g in ``groups``; BLEW_UP in ``failed``.
    """

    def __init__(self, model: AtlasModel, lam: float, settings: AttractorSettings,
                 newton: ContinuationSettings = NEWTON, *, known: Settled | None = None):
        self.model = model
        self.lam = float(lam)
        self.s = settings
        self.newton = newton
        self.one = model.problem(1)
        self.key = self.one.grid_key(self.lam)
        self.sigma = np.asarray(self.one.scale(), dtype=float)
        self.orbits: list[PeriodicOrbit] = [] if known is None else list(known.orbits)
        self.groups: list[CloudGroup] = [] if known is None else [replace(g, members=[]) for g in known.groups]
        self.known_groups = len(self.groups)
        """Groups decided by the earlier settling (``known``): joined by this run's clouds, never decided again."""
        self.newton_calls = 0
        self.tails: dict[int, np.ndarray] = {}
        decays = settings.settle_decays / (model.decay_rate() * model.period(self.lam))
        self.budget = int(min(max(math.ceil(decays), settings.transient_periods), settings.max_periods))
        """Periods after which a start not captured is non-periodic."""

    # -- periodic orbits
    def _shortest_period(self, pt: OrbitPoint, multiple: int) -> tuple[OrbitPoint, int]:
        """The orbit on its own period: Newton over k periods also converges to orbits of a divisor of k."""
        for d in range(1, multiple):
            if multiple % d:
                continue
            y, _ = self.model.problem(d).evaluate(pt.y, self.lam, self.key, False)
            if float(np.max(np.abs(y - pt.y) / self.sigma)) < SAME_PERIOD_TOL:
                return solve_orbit(self.model.problem(d), pt.y, self.lam, settings=self.newton, metrics=False), d
        return pt, multiple

    def _orbit_index(self, pt: OrbitPoint, multiple: int) -> int:
        """Index of the orbit among the known ones (added when new)."""
        u = pt.y / self.sigma
        for i, orbit in enumerate(self.orbits):
            if orbit.multiple == multiple and np.min(_max_abs(orbit.phases - u)) <= self.s.duplicate_tol:
                return i
        problem = self.model.problem(multiple)
        starts = pt.states if pt.states is not None else problem.segment_starts(pt.y, self.lam, self.key)
        per_period = starts.shape[0] // multiple
        phases = starts[::per_period][:multiple] / self.sigma
        horizon = multiple * math.ceil(self.s.test_periods / multiple)
        mono = pt.monodromy / self.sigma[:, None] * self.sigma[None, :]
        self.orbits.append(PeriodicOrbit(multiple=multiple, point=pt, phases=phases, horizon=horizon,
                                         propagator=np.linalg.matrix_power(mono, horizon // multiple)))
        return len(self.orbits) - 1

    def _newton(self, y: np.ndarray, longer: int | None = None) -> int | None:
        """Index of the stable orbit Newton finds from y (shortest multiple first, then ``longer``), or None."""
        for k in self.s.multiples + ((longer,) if longer else ()):
            self.newton_calls += 1
            try:
                pt = solve_orbit(self.model.problem(k), y, self.lam, settings=self.newton, metrics=False)
                if not pt.stable:
                    continue
                pt, k_own = self._shortest_period(pt, k)
            except ShootingError:
                continue
            return self._orbit_index(pt, k_own)
        return None

    def captured(self, orbit: PeriodicOrbit, path: np.ndarray) -> bool:
        """The capture test on a start's scaled states at consecutive periods (rows of path)."""
        k = orbit.multiple
        if len(path) < k + orbit.horizon:
            return False
        d = _max_abs(path[:k] - orbit.phases[0])
        j = int(np.argmin(d))
        if not d[j] <= self.s.capture_radius:
            return False
        e0 = path[j] - orbit.phases[0]
        err = np.max(np.abs(path[j + orbit.horizon] - orbit.phases[0] - orbit.propagator @ e0))
        return bool(err <= self.s.prediction_tol * d[j] + 1e-9)

    def _capture(self, path: np.ndarray) -> int | None:
        for i, orbit in enumerate(self.orbits):
            if self.captured(orbit, path):
                return i
        return None

    # -- the run
    def _path(self, states: np.ndarray, alive: np.ndarray, periods: int) -> np.ndarray:
        """Scaled states now and after each of ``periods`` periods, (periods + 1, members, dim); the alive rows
        of ``states`` are advanced to the last (dead ones nan, and marked in ``alive``)."""
        now = states.copy()
        return np.concatenate([now[None], self.model.advance(states, self.lam, self.key, alive, periods,
                                                             sections=True)]) / self.sigma

    def _test_points(self) -> list[int]:
        s = self.s
        points, t = [], s.transient_periods
        while t < self.budget:
            points.append(t)
            t *= 4
        return points + [self.budget]

    def settled(self, origins: Sequence[str], starts: np.ndarray) -> Settled:
        """Settle the starts (rows, unscaled states; ``origins`` names each): their labels, every orbit and group."""
        labels = self.run(starts) if len(starts) else []
        return Settled(lam=self.lam, origins=tuple(origins), labels=labels, orbits=list(self.orbits),
                       groups=list(self.groups), newton_calls=self.newton_calls, tails=self.tails)

    def run(self, starts: np.ndarray) -> list[int | str]:
        """Settle every start (rows, unscaled states); returns their labels."""
        s = self.s
        states = np.array(starts, dtype=float)
        m = states.shape[0]
        alive = np.isfinite(states).all(axis=1)
        labels: list[int | str | None] = [None] * m
        path_periods = s.test_periods + 2 * max(s.multiples)
        done = 0
        for n_test, t in enumerate(self._test_points()):
            free = np.array([labels[i] is None for i in range(m)]) & alive
            if t > done:
                self.model.advance(states, self.lam, self.key, free, t - done)
            paths = self._path(states, free, path_periods)
            alive &= free | np.array([labels[i] is not None for i in range(m)])
            done = t + path_periods
            misses_left = s.newton_misses if n_test < s.newton_checkpoints else 0
            for i in np.flatnonzero(free):
                labels[i] = self._capture(paths[:, i])
                if labels[i] is None and misses_left > 0:
                    index = self._newton(paths[0, i] * self.sigma)
                    if index is not None and self.captured(self.orbits[index], paths[:, i]):
                        labels[i] = index
                        misses_left = s.newton_misses
                    else:
                        misses_left -= 1
        self._settle_clouds(states, alive, labels)
        return [BLEW_UP if lab is None else lab for lab in labels]

    # -- non-periodic starts
    def _settle_clouds(self, states: np.ndarray, alive: np.ndarray, labels: list) -> None:
        free = np.array([lab is None for lab in labels]) & alive
        if not free.any():
            return
        clouds = self._path(states, free, self.s.window_periods)
        for i in np.flatnonzero(free):
            cloud = clouds[:, i]
            group = next((g for g, grp in enumerate(self.groups) if self._same_set(cloud, grp.cloud)), None)
            if group is None:
                self.groups.append(CloudGroup(members=[], cloud=cloud, state=states[i].copy()))
                group = len(self.groups) - 1
            self.groups[group].members.append(i)
            labels[i] = -1 - group
        for grp in self.groups[self.known_groups:]:  # every orbit first: a group may sit beside an orbit another
            self._newton(grp.state, self._recurrence(grp.cloud))  # group's Newton finds
        tail, half = self._capture_periods(), clouds.shape[0] // 2
        for g, grp in enumerate(self.groups):
            for i in grp.members:
                index = self._capture(clouds[-tail - 1:, i])
                if index is not None:
                    labels[i] = index
            grp.members = [i for i in grp.members if labels[i] == -1 - g]
            if not grp.members:
                continue
            if g >= self.known_groups:
                grp.cloud, grp.state = clouds[:, grp.members[0]], states[grp.members[0]].copy()
                self._decide(grp)
            if self._contracting(grp):
                for i in grp.members:
                    index = self._near(clouds[half:, i], range(len(self.orbits)))
                    if index is not None:
                        labels[i] = index
                grp.members = [i for i in grp.members if labels[i] == -1 - g]
        self.tails = {i: clouds[half:, i] for grp in self.groups for i in grp.members}

    def join(self, box: Settled) -> list[int | str]:
        """The labels of ``box`` (settled before, the ``known`` of this settling), its starts left in groups tried
        on the orbits found since - the capture test, then in a still-contracting group the near test - as one
        ensemble of all the starts would have tried them."""
        labels = list(box.labels)
        new = range(len(box.orbits), len(self.orbits))
        tail = self._capture_periods()
        for i, cloud in box.tails.items():
            index = next((j for j in new if self.captured(self.orbits[j], cloud[-tail - 1:])), None)
            if index is None and new and self._contracting(self.groups[-1 - int(labels[i])]):
                index = self._near(cloud, new)
            if index is not None:
                labels[i] = index
        return labels

    def _capture_periods(self) -> int:
        """Periods at a cloud's end the capture test needs: a whole test path, or a long orbit's own horizon."""
        return max([self.s.test_periods + 2 * max(self.s.multiples)] + [o.multiple + o.horizon for o in self.orbits])

    def _contracting(self, grp: CloudGroup) -> bool:
        return grp.kind == "unresolved" and grp.lyapunov < -0.5 * self.model.decay_rate()

    def _recurrence(self, cloud: np.ndarray) -> int | None:
        """The shortest period beyond ``multiples`` (at most LONG_PERIOD_MAX) after which the cloud's last half
        nearly repeats, or None: a start converging slowly onto a long orbit (9 periods at omega_h 1.58 with
        500 N m of drive torque, where every start was unresolved before)."""
        half = cloud[len(cloud) // 2:]
        _, radius, _ = find_period(half, min(LONG_PERIOD_MAX, len(half) // 2), 0.0)
        near = np.flatnonzero(radius <= RECURRENCE_FRACTION * _spread(half)) + 1
        return int(near[0]) if near.size and near[0] not in self.s.multiples else None

    def _near(self, tail: np.ndarray, orbits: Sequence[int]) -> int | None:
        """The orbit (of the indices ``orbits``) a contracting start's last half-window ``tail`` stays within
        near_tol of, the nearest, or None."""
        gaps = {j: float(np.max(np.min(_max_abs(tail[:, None, :] - self.orbits[j].phases[None]), axis=1)))
                for j in orbits}
        j = min(gaps, key=gaps.__getitem__, default=None)
        return j if j is not None and gaps[j] <= self.s.near_tol else None

    def _same_set(self, a: np.ndarray, b: np.ndarray) -> bool:
        spacing = max(_spacing(a), _spacing(b), 1e-6)
        return _cloud_distance(a, b) <= self.s.cloud_tol * spacing

    def _decide(self, grp: CloudGroup) -> None:
        """Kind of a cloud group from its first member's largest Lyapunov exponent and its spread.

        A cloud that repeats exactly is an orbit that is not an attractor (an unstable one the start was
        placed on, e.g. a state held by a symmetry, or one Newton could not converge): ``unresolved``."""
        sigma = self.sigma
        period, _, _ = find_period(grp.cloud, max(self.s.multiples), self.s.duplicate_tol)
        if period is not None:
            grp.kind = "unresolved"
            grp.reason = (f"stays on an orbit of {period} periods that is no stable orbit Newton finds (unstable, "
                          f"or a corner of the map)")
            return

        def period_map(y: np.ndarray) -> np.ndarray:
            return self.one.evaluate(y, self.lam, self.key, False)[0]

        try:
            est = largest_lyapunov_map(period_map, grp.state, self.s.lyapunov_periods,
                                       separation=LYAPUNOV_SEPARATION, align=LYAPUNOV_ALIGN_PERIODS,
                                       dt=self.model.period(self.lam),
                                       norm=lambda d: float(np.linalg.norm(d / sigma)))
        except (ShootingError, FloatingPointError):
            grp.kind, grp.reason = "unresolved", BLEW_UP
            return
        grp.lyapunov, grp.lyapunov_stderr = est.exponent_per_s, est.stderr_per_s
        tol = 0.5 * self.model.decay_rate()
        half = len(grp.cloud) // 2
        contracting = _spread(grp.cloud[half:]) < 0.5 * _spread(grp.cloud[:half])
        if est.exponent_per_s > tol:
            grp.kind = "chaotic"
        elif est.exponent_per_s >= -tol and not contracting:
            grp.kind = "quasi_periodic"
        else:
            grp.kind = "unresolved"
            grp.reason = (f"still contracting after {self.budget + self.s.window_periods} periods "
                          f"(largest Lyapunov exponent {est.exponent_per_s:.3g}, zero within {tol:.3g}); no "
                          f"stable orbit of {', '.join(map(str, self.s.multiples))} periods found by Newton")
