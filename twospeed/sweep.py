"""Frequency sweeps of MODEL.md (the seed's acceleration / deceleration) and parameter studies.

A sweep steps the dimensionless mesh frequency omega_h = omega_m1 / omega_n
up or down at constant speed per point. Each point starts from the state the
previous one ended in and the mesh phases run on (phase-continuous), so
coexisting branches and jumps show; ``fresh=True`` starts every point from the
static state instead. The step grid is an integer number of RK4 steps per
pair-12 mesh period, n = max(64, ceil(32 w_max / omega_m1)).
"""

from __future__ import annotations

import math
import multiprocessing
import time
from collections.abc import Callable, Iterable, Mapping
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass
from fractions import Fraction
from pathlib import Path
from typing import Literal

import numpy as np

from . import _kernels as K
from .dofs import STATE_NAMES
from .eigen import highest_frequency_rad_s
from .equations import P_TD, P_TL, pack, static_state
from .metrics import new_statistics, point_metrics
from .parameters import Parameters
from .results import StudyResult, SweepResult

__all__ = [
    "Direction",
    "SweepSettings",
    "IntegrationError",
    "StepGrid",
    "sweep",
    "sweep_both",
    "study",
    "MODULE_STUDY_MM",
    "CLUTCH_STIFFNESS_FACTORS",
    "module_variants",
    "clutch_stiffness_variants",
]

Direction = Literal["up", "down"]

MODULE_STUDY_MM: tuple[float, ...] = (2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0)
CLUTCH_STIFFNESS_FACTORS: tuple[float, ...] = (0.1, 1.0, 5.0, 10.0)


@dataclass(frozen=True)
class SweepSettings:
    """Sweep procedure of MODEL.md; every default is its convention."""

    omega_h_start: float = 0.1
    omega_h_stop: float = 2.5
    omega_h_step: float = 0.01
    transient_periods: int = 100
    """Pair-12 mesh periods dropped at every point after the first."""
    first_transient_periods: int = 400
    record_periods: int = 50
    min_steps_per_period: int = 64
    steps_per_wmax_period: float = 32.0
    """n = max(min_steps_per_period, ceil(steps_per_wmax_period * w_max / omega_m1))."""
    step_refinement: int = 1
    """Multiplies n (2 = step halving), for convergence checks."""
    steps_per_period: int | None = None
    """Fixed n overriding the grid rule."""

    def __post_init__(self) -> None:
        for name in ("omega_h_start", "omega_h_stop", "omega_h_step", "steps_per_wmax_period"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} = {value} is out of range; allowed: finite and > 0")
        if self.omega_h_stop < self.omega_h_start:
            raise ValueError(
                f"omega_h_stop = {self.omega_h_stop} is out of range; allowed: >= omega_h_start = {self.omega_h_start}"
            )
        for name in ("transient_periods", "first_transient_periods"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name} = {getattr(self, name)} is out of range; allowed: >= 0")
        for name in ("record_periods", "min_steps_per_period", "step_refinement"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} = {getattr(self, name)} is out of range; allowed: >= 1")
        if self.steps_per_period is not None and self.steps_per_period < 4:
            raise ValueError(f"steps_per_period = {self.steps_per_period} is out of range; allowed: >= 4 or None")

    def grid(self, direction: Direction = "up") -> np.ndarray:
        """The omega_h points of a sweep in the given direction (from integer counts, no accumulation)."""
        count = int(round((self.omega_h_stop - self.omega_h_start) / self.omega_h_step)) + 1
        points = np.round(self.omega_h_start + self.omega_h_step * np.arange(count), 12)
        return points if direction == "up" else points[::-1].copy()


class IntegrationError(RuntimeError):
    """The integration blew up (non-finite state or a physical bound exceeded)."""

    def __init__(self, omega_h: float, time_s: float, state: np.ndarray, partial: SweepResult | None = None):
        self.omega_h = omega_h
        self.time_s = time_s
        self.state = np.array(state)
        self.partial = partial
        pairs = ", ".join(f"{n}={s:.6g}" for n, s in zip(STATE_NAMES, self.state))
        super().__init__(
            f"integration blew up at omega_h = {omega_h:.6g}, t = {time_s:.6g} s into the point; state: {pairs}"
        )


class StepGrid:
    """Step sizes and excitation tables of one parameter set, cached per steps-per-period n."""

    def __init__(self, p: Parameters, settings: SweepSettings):
        if p.clutch_law == "sprag":
            raise ValueError("clutch_law = 'sprag' is not supported by constant-speed sweeps; allowed there: "
                             "displacement, velocity, locked (the sprag ratchet is for torque-driven runs: the FMU)")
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
        s = self.settings
        if s.steps_per_period is not None:
            n = s.steps_per_period
        else:
            omega_m1 = omega_h * self.omega_n
            n = max(s.min_steps_per_period, math.ceil(s.steps_per_wmax_period * self.w_max / omega_m1 - 1e-9))
        return n * s.step_refinement

    def table(self, n: int) -> np.ndarray:
        if n not in self._tables:
            self._tables[n] = K.excitation_table(n, self.common_periods, self.mesh_ratio, self.vector)
        return self._tables[n]


@dataclass
class _Carry:
    """What one point hands the next: the state and the pair-12 periods elapsed modulo the common period."""

    state: np.ndarray
    period_index: int


def _run_point(grid: StepGrid, omega_h: float, carry: _Carry, transient_periods: int) -> dict[str, float]:
    s = grid.settings
    n = grid.steps_per_period(omega_h)
    omega_m1 = omega_h * grid.omega_n
    h = 2.0 * math.pi / (n * omega_m1)
    stats = new_statistics()
    v = grid.vector
    code = K.integrate_point(
        carry.state, grid.table(n), carry.period_index * n, h, omega_m1, omega_m1 * grid.mesh_ratio,
        transient_periods * n, s.record_periods * n, v[P_TD], v[P_TL], v, stats,
    )
    if code < 0:
        failed_step = -code - 1  # carry.state holds the state right after that step
        raise IntegrationError(omega_h, (failed_step + 1) * h, carry.state)
    carry.period_index = (carry.period_index + transient_periods + s.record_periods) % grid.common_periods
    row = point_metrics(stats, grid.params, omega_h)
    row["steps_per_period"] = n
    return row


def _initial_carry(p: Parameters) -> _Carry:
    return _Carry(state=static_state(p), period_index=0)


def sweep(
    p: Parameters | None = None,
    direction: Direction = "up",
    *,
    settings: SweepSettings | None = None,
    fresh: bool = False,
    csv_path: str | Path | None = None,
    progress: bool = False,
    on_point: Callable[[dict[str, float]], None] | None = None,
) -> SweepResult:
    """Run one sweep; returns its table. With csv_path, each finished point is appended and flushed at once.

    On blow-up raises :class:`IntegrationError` whose ``partial`` holds the finished points.
    """
    p = Parameters() if p is None else p
    settings = SweepSettings() if settings is None else settings
    if direction not in ("up", "down"):
        raise ValueError(f"direction = {direction!r} is not allowed; allowed: up, down")
    t0 = time.perf_counter()
    grid = StepGrid(p, settings)
    points = settings.grid(direction)
    result = SweepResult(params=p, settings=settings, direction=direction, fresh=fresh, rows=[])
    writer = result.open_incremental_csv(csv_path) if csv_path is not None else None
    bar = _progress(len(points), f"sweep {direction}", progress)
    carry = _initial_carry(p)
    try:
        for i, omega_h in enumerate(points):
            if fresh:
                carry = _initial_carry(p)
            first = fresh or i == 0
            periods = settings.first_transient_periods if first else settings.transient_periods
            try:
                row = _run_point(grid, float(omega_h), carry, periods)
            except IntegrationError as exc:
                result.wall_time_s = time.perf_counter() - t0
                exc.partial = result
                raise
            result.rows.append(row)
            if writer is not None:
                writer(row)
            if on_point is not None:
                on_point(row)
            bar.update(1)
    finally:
        bar.close()
        result.final_state = carry.state.copy()
        result.wall_time_s = time.perf_counter() - t0
        if csv_path is not None:
            result.write_sidecar(Path(csv_path))
    return result


def sweep_both(p: Parameters | None = None, **kwargs) -> tuple[SweepResult, SweepResult]:
    """An up sweep and a down sweep, each started from the static state."""
    return sweep(p, "up", **kwargs), sweep(p, "down", **kwargs)


def _progress(total: int, label: str, enabled: bool, *, unit: str = "point"):
    """A progress bar counting ``unit`` (points of a sweep, sweeps of a study), with elapsed time and estimate."""
    from tqdm import tqdm

    return tqdm(total=total, desc=label, disable=not enabled, leave=False, unit=f" {unit}s", unit_scale=False,
                bar_format="{desc}: {n_fmt}/{total_fmt}{unit} [{elapsed} elapsed, {remaining} left]{postfix}")


def module_variants(
    base: Parameters | None = None, modules_mm: Iterable[float] = MODULE_STUDY_MM
) -> dict[str, Parameters]:
    """The seed's module study: one parameter set per module (mm)."""
    base = Parameters() if base is None else base
    return {f"m = {m:g} mm": base.replace(module_m=m * 1e-3) for m in modules_mm}


def clutch_stiffness_variants(
    base: Parameters | None = None, factors: Iterable[float] = CLUTCH_STIFFNESS_FACTORS
) -> dict[str, Parameters]:
    """The seed's clutch-stiffness study: K_c times each factor."""
    base = Parameters() if base is None else base
    return {f"K_c x {f:g}": base.scaled(clutch_stiffness_Nm_per_rad=f) for f in factors}


def _study_job(label: str, p: Parameters, direction: Direction, settings: SweepSettings, fresh: bool):
    try:
        return label, direction, sweep(p, direction, settings=settings, fresh=fresh), None
    except IntegrationError as exc:
        return label, direction, exc.partial, str(exc)


def _warm_kernels(p: Parameters) -> None:
    """One RK4 step of the sweep kernel, so that the kernels are compiled (or loaded from the cache)."""
    grid = StepGrid(p, SweepSettings(steps_per_period=4))
    v = grid.vector
    K.integrate_point(static_state(p), grid.table(4), 0, 1e-6, 1.0, 1.0, 0, 1, v[P_TD], v[P_TL], v,
                      new_statistics())


def study(
    variants: Mapping[str, Parameters],
    *,
    name: str = "study",
    directions: Iterable[Direction] = ("up", "down"),
    settings: SweepSettings | None = None,
    fresh: bool = False,
    workers: int | None = None,
    progress: bool = False,
) -> StudyResult:
    """One sweep per variant and direction, in parallel worker processes (workers=1: in this process)."""
    settings = SweepSettings() if settings is None else settings
    directions = tuple(directions)
    jobs = [(label, p, d) for label, p in variants.items() for d in directions]
    workers = min(len(jobs), workers or multiprocessing.cpu_count())
    t0 = time.perf_counter()
    result = StudyResult(name=name, variants=dict(variants), settings=settings)
    bar = _progress(len(jobs), name.replace("_", " "), progress, unit="sweep")
    try:
        if workers <= 1:
            for label, p, d in jobs:
                result.add(*_study_job(label, p, d, settings, fresh))
                bar.update(1)
        else:
            start = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
            if start == "fork":  # compile (or load) the kernels once here: forked workers inherit them
                _warm_kernels(jobs[0][1])
            ctx = multiprocessing.get_context(start)
            with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
                futures = [pool.submit(_study_job, label, p, d, settings, fresh) for label, p, d in jobs]
                for fut in as_completed(futures):
                    result.add(*fut.result())
                    bar.set_postfix_str(f"last done: {result.last_label}")
                    bar.update(1)
    finally:
        bar.close()
    result.wall_time_s = time.perf_counter() - t0
    return result

