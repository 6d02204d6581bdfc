"""The constant-speed point runner and the sweep loop of docs/model.md: every library integration at one omega_h.

A *point* is one dimensionless mesh frequency omega_h = omega_m1 / omega_n run
on the step grid of the sweep procedure: an integer number n of RK4 steps per
pair-12 mesh period (:func:`steps_per_mesh_period`) and the excitation table of
:func:`twospeed.core.excitation.excitation_table`, which repeats after the *common
period* of both meshes (q pair-12 periods, z_3/z_2 = p/q in lowest terms).
A :class:`Carry` holds what one point hands the next: the absolute state and
the pair-12 periods elapsed modulo q, so the mesh phases run on.

:class:`ConstantSpeed` is the one place that calls the compiled kernels of the
constant-speed model: whole mesh periods of transient and of recorded
statistics (the sweep metrics), step-by-step time histories, and the
reduced-coordinate period map with its Jacobian for shooting, Poincare sections.
:func:`sweep_loop` runs a list of points phase-continuously and hands each to
a per-point hook, which decides what to do there: record the metrics
(:func:`twospeed.analysis.sweep.sweep`), keep the state (the continuation's seeds) or
sample sections and classify (:func:`twospeed.analysis.nonlinear.bifurcation_diagram`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from fractions import Fraction
from typing import TypeVar

import numpy as np

from ..core import kernels as K
from ..core import shooting as S
from ..core.ensemble import integrate_ensemble, section_count
from ..core.excitation import excitation_table
from ..core.metrics import new_statistics, point_metrics
from ..core.statistics import S_SIZE
from ..core.step_rule import steps_per_mesh_period
from ..model.dofs import N_STATES, STATE_NAMES
from ..model.eigen import highest_frequency_rad_s
from ..model.equations import P_TD, P_TL, pack, static_state
from ..model.parameters import CLUTCH_LAW, CLUTCH_LAW_REGISTRY, Parameters
from .protocol import SweepSettings

__all__ = [
    "IntegrationError",
    "StepGrid",
    "Carry",
    "ConstantSpeed",
    "EnsembleRun",
    "SweepPoint",
    "sweep_loop",
    "warm_kernels",
]

T = TypeVar("T")


class IntegrationError(RuntimeError):
    """The integration blew up (non-finite state or a physical bound exceeded)."""

    def __init__(self, omega_h: float, time_s: float, state: np.ndarray, partial: object | None = None):
        self.omega_h = omega_h
        self.time_s = time_s
        self.state = np.array(state)
        self.partial = partial
        """The finished part of the run (a result object), set by the caller that knows it."""
        pairs = ", ".join(f"{n}={s:.6g}" for n, s in zip(STATE_NAMES, self.state))
        super().__init__(
            f"integration blew up at omega_h = {omega_h:.6g}, t = {time_s:.6g} s into the point; state: {pairs}"
        )


class StepGrid:
    """Step counts, excitation tables and shooting matrices of one parameter set, cached per steps-per-period n."""

    def __init__(self, p: Parameters, settings: SweepSettings):
        if not CLUTCH_LAW[p.clutch_law].constant_speed:
            allowed = ", ".join(law.name for law in CLUTCH_LAW_REGISTRY if law.constant_speed)
            raise ValueError(f"clutch_law = {p.clutch_law!r} is not supported by constant-speed sweeps; allowed "
                             f"there: {allowed} (the torque-driven runs of the FMU take it)")
        self.params = p
        self.settings = settings
        self.vector = pack(p)
        self.omega_n = p.derived.omega_n_rad_s
        self.w_max = highest_frequency_rad_s(p)
        ratio = Fraction(p.teeth_3, p.teeth_2)
        self.mesh_ratio = float(ratio)
        self.common_periods = ratio.denominator
        """Pair-12 periods after which both excitations repeat (16 for z_3/z_2 = 95/80)."""
        self._tables: dict[int, np.ndarray] = {}

    def steps_per_period(self, omega_h: float) -> int:
        """n at omega_h: the settings' fixed count or the step rule, times the step refinement."""
        s = self.settings
        if s.steps_per_period is not None:
            n = s.steps_per_period
        else:
            n = steps_per_mesh_period(omega_h * self.omega_n, self.w_max, min_steps=s.min_steps_per_period,
                                      steps_per_wmax_period=s.steps_per_wmax_period)
        return n * s.step_refinement

    def table(self, n: int) -> np.ndarray:
        """The excitation table of n steps per pair-12 period over one common period."""
        if n not in self._tables:
            self._tables[n] = excitation_table(n, self.common_periods, self.mesh_ratio, self.vector)
        return self._tables[n]

    def at(self, omega_h: float, n: int | None = None) -> ConstantSpeed:
        """The runner at omega_h, on n steps per mesh period (default: :meth:`steps_per_period`)."""
        return ConstantSpeed(self, omega_h, self.steps_per_period(omega_h) if n is None else int(n))

    def initial_carry(self) -> Carry:
        """The static state with both mesh phases 0."""
        return Carry(state=static_state(self.params), period_index=0)


@dataclass
class Carry:
    """What one point hands the next: the absolute state (12,) and the pair-12 periods elapsed modulo q."""

    state: np.ndarray
    period_index: int


class ConstantSpeed:
    """One omega_h on a step grid: advances a :class:`Carry` by whole pair-12 mesh periods (in place).

    Raises :class:`IntegrationError` (time into the call, state after the failed step) on blow-up.
    """

    def __init__(self, grid: StepGrid, omega_h: float, n: int):
        self.grid = grid
        self.omega_h = omega_h
        self.n = n
        """RK4 steps per pair-12 mesh period."""
        self.q = grid.common_periods
        self.omega_m1 = omega_h * grid.omega_n
        """Pair-12 mesh frequency (rad/s)."""
        self.omega_m2 = self.omega_m1 * grid.mesh_ratio
        """Pair-34 mesh frequency (rad/s)."""
        self.h = 2.0 * math.pi / (n * self.omega_m1)
        """RK4 step (s)."""
        self.period_s = 2.0 * math.pi / self.omega_m1
        """Pair-12 mesh period (s)."""
        self.table = grid.table(n)
        self._scratch = new_statistics()

    def excitation(self, first_step: int = 0) -> K.ExcitationTable:
        """The kernels' excitation at this speed from table step first_step on (it wraps)."""
        return K.ExcitationTable(self.table, first_step, self.omega_m1, self.omega_m2)

    def _integrate(self, carry: Carry, skip_periods: int, record_periods: int, stats: np.ndarray) -> None:
        code = K.integrate_point(carry.state, self.grid.vector, self.excitation(carry.period_index * self.n),
                                 steps=K.Steps(self.h, skip_periods * self.n, record_periods * self.n),
                                 statistics=stats)
        self._check(code, carry)
        carry.period_index = (carry.period_index + skip_periods + record_periods) % self.q

    def advance(self, carry: Carry, periods: int) -> None:
        """Integrate ``periods`` mesh periods (none when <= 0) without statistics."""
        if periods <= 0:
            return
        self._scratch.fill(0.0)
        self._integrate(carry, periods, 0, self._scratch)

    def record(self, carry: Carry, periods: int, *, skip_periods: int = 0) -> dict[str, float]:
        """``skip_periods`` of transient then ``periods`` recorded, in one kernel run; the point's metrics row."""
        stats = new_statistics()
        self._integrate(carry, skip_periods, periods, stats)
        row = point_metrics(stats, self.grid.params, self.omega_h)
        row["steps_per_period"] = self.n
        return row

    def to_common_boundary(self, carry: Carry) -> int:
        """Advance to the next start of a common period (both mesh phases 0); returns the periods integrated."""
        rest = (self.q - carry.period_index) % self.q
        self.advance(carry, rest)
        return rest

    def section(self, carry: Carry, points: int, *, stride: int = 1) -> np.ndarray:
        """Poincare section: the state after every ``stride`` mesh periods, ``points`` times, (points, 12)."""
        out = np.empty((points, N_STATES))
        for i in range(points):
            self.advance(carry, stride)
            out[i] = carry.state
        return out

    def history(self, carry: Carry, periods: int) -> np.ndarray:
        """Integrate whole mesh periods; returns the state after every step, (periods n, 12)."""
        out = np.empty((periods * self.n, N_STATES))
        code = K.integrate_history(carry.state, self.grid.vector, self.excitation(carry.period_index * self.n),
                                   h_s=self.h, history=out)
        self._check(code, carry)
        carry.period_index = (carry.period_index + periods) % self.q
        return out

    def reduced_map(self, y: np.ndarray, steps: int, sens: np.ndarray, *, start_step: int = 0) -> int:
        """Advance the reduced state y (10,) in place by ``steps`` RK4 steps from table step ``start_step``.

        sens (10, ncol): the sensitivity of the first ncol columns is propagated in place (ncol = 0 skips it).
        Returns 0, or -(1 + i) if step i blew up (the caller reports it in its own terms).
        """
        return S.chain_period(y, self.grid.vector, self.excitation(start_step), h_s=self.h, n_steps=steps,
                              sens=sens, ncol=sens.shape[1])

    def reduced_segments(self, ys: np.ndarray, steps_per_segment: int, sens: np.ndarray) -> int:
        """Advance every row ys[k] over its own segment k of an orbit (multiple shooting); as :meth:`reduced_map`."""
        return S.chain_segments(ys, self.grid.vector, self.excitation(), h_s=self.h,
                                steps_per_segment=steps_per_segment, sens=sens, ncol=sens.shape[2])

    def advance_ensemble(self, states: np.ndarray, periods: int, *, period_index: int = 0,
                         record_periods: int = 0, sections: bool = False) -> EnsembleRun:
        """Integrate every row of ``states`` over ``periods`` pair-12 mesh periods in one compiled call.

        The ensemble kernel (:mod:`twospeed.core.ensemble`) steps all members
        on this point's step grid and excitation table, with the one physics of
        :meth:`advance`. states: (members, 12) float64 absolute states (rad,
        rad/s; :data:`twospeed.model.dofs.STATE_NAMES`) or (members, 10) reduced
        coordinates (those of :meth:`reduced_map`), advanced in place; all
        members start at ``period_index`` (pair-12 periods into the common
        period, as :attr:`Carry.period_index`). The last ``record_periods`` of
        the ``periods`` are accumulated into per-member statistics (the metric
        rows of :meth:`EnsembleRun.metrics`); with ``sections`` every member's
        state is kept at each excitation-period boundary crossed (both mesh
        phases 0: the Poincare section of the map over the common period).

        A member that blows up does not stop the others and raises nothing:
        its code in :attr:`EnsembleRun.codes` says at which step (see
        :attr:`EnsembleRun.blow_up_time_s`), its row holds the state after that
        step.
        """
        if states.ndim != 2 or states.shape[1] not in (N_STATES, S.N_REDUCED):
            raise ValueError(f"states must have the shape (members, {N_STATES}) or (members, {S.N_REDUCED}), "
                             f"got {states.shape}")
        if periods < 0:
            raise ValueError(f"periods = {periods} is out of range: it must be >= 0")
        if not 0 <= record_periods <= periods:
            raise ValueError(f"record_periods = {record_periods} is out of range: allowed 0 .. periods = {periods}")
        if not 0 <= period_index < self.q:
            raise ValueError(f"period_index = {period_index} is out of range: allowed 0 .. {self.q - 1}")
        v = self.grid.vector
        n_steps = periods * self.n
        j_start = period_index * self.n
        stats = np.zeros((states.shape[0], S_SIZE)) if record_periods > 0 else None
        kept = (np.empty((section_count(j_start, n_steps, self.q * self.n), *states.shape)) if sections else None)
        _, codes = integrate_ensemble(states, self.table, j_start, self.h, self.omega_m1, self.omega_m2,
                                      n_steps - record_periods * self.n, record_periods * self.n, v[P_TD], v[P_TL],
                                      v, stats=stats, sections=kept)
        return EnsembleRun(speed=self, codes=codes, statistics=stats, sections=kept,
                           period_index=(period_index + periods) % self.q)

    def _check(self, code: int, carry: Carry) -> None:
        if code < 0:
            raise IntegrationError(self.omega_h, (-code) * self.h, carry.state)


@dataclass
class EnsembleRun:
    """What :meth:`ConstantSpeed.advance_ensemble` returns for its members (the states were advanced in place)."""

    speed: ConstantSpeed
    codes: np.ndarray
    """(members,) int64: 0 for a member that finished, -(1 + i) for one whose step i of the call blew up."""
    statistics: np.ndarray | None
    """(members, S_SIZE) running statistics of the recorded periods (row k: :func:`point_metrics` input), or
    None when nothing was recorded."""
    sections: np.ndarray | None
    """(boundaries, members, 12 or 10) states at the excitation-period boundaries crossed (in the coordinates of
    the states given), NaN for a member after it blew up; None unless asked for."""
    period_index: int
    """Pair-12 periods into the common period at the end (the start of the next call)."""

    @property
    def blown_up(self) -> np.ndarray:
        """(members,) bool: the members that blew up."""
        return self.codes < 0

    @property
    def blow_up_time_s(self) -> np.ndarray:
        """(members,) time into the call (s) at the end of the step that blew up; NaN for the others."""
        return np.where(self.codes < 0, -self.codes * self.speed.h, np.nan)

    def metrics(self, member: int) -> dict[str, float]:
        """The metrics row of one member (the columns of a sweep point, :meth:`ConstantSpeed.record`)."""
        if self.statistics is None:
            raise ValueError("no statistics: advance_ensemble ran with record_periods = 0")
        if self.codes[member] < 0:
            raise ValueError(f"member {member} blew up {self.blow_up_time_s[member]:.6g} s into the run: no metrics")
        row = point_metrics(self.statistics[member], self.speed.grid.params, self.speed.omega_h)
        row["steps_per_period"] = self.speed.n
        return row


@dataclass
class SweepPoint:
    """One point of a sweep as the loop hands it to the hook: run it, then the carry goes on to the next point."""

    index: int
    """Position in the order run."""
    speed: ConstantSpeed
    carry: Carry
    transient_periods: int
    """Mesh periods to drop here (the settings' first_transient_periods at a start from the static state)."""
    record_periods: int

    @property
    def omega_h(self) -> float:
        return self.speed.omega_h

    def record(self) -> dict[str, float]:
        """The sweep's point: the transient then the recorded periods (one kernel run); the metrics row."""
        return self.speed.record(self.carry, self.record_periods, skip_periods=self.transient_periods)


def sweep_loop(grid: StepGrid, points: Iterable[float], hook: Callable[[SweepPoint], T], *,
               fresh: bool = False) -> Iterator[T]:
    """Run the points in order, phase-continuously (each from the carry the previous one left), yielding hook's value.

    The first point (every point with ``fresh``) starts from the static state with both mesh phases 0 and
    drops ``first_transient_periods``, later ones ``transient_periods`` (``grid.settings``). The hook does
    the integration of its point (``point.record()`` for the sweep metrics) and may go on integrating the
    carry (sections, classification) before the next point starts from it.
    """
    s = grid.settings
    carry = grid.initial_carry()
    for i, omega_h in enumerate(points):
        if fresh:
            carry = grid.initial_carry()
        first = fresh or i == 0
        yield hook(SweepPoint(index=i, speed=grid.at(float(omega_h)), carry=carry,
                              transient_periods=s.first_transient_periods if first else s.transient_periods,
                              record_periods=s.record_periods))


def warm_kernels(p: Parameters, settings: SweepSettings) -> None:
    """One mesh period of 4 RK4 steps, so that the constant-speed kernel is compiled (or loaded from the cache)."""
    grid = StepGrid(p, settings)
    grid.at(1.0, n=4).record(grid.initial_carry(), 1)
