"""Frequency sweeps (docs/model.md section 7: the acceleration / deceleration runs) and parameter studies.

A sweep steps the dimensionless mesh frequency omega_h = omega_m1 / omega_n
up or down at constant speed per point. Each point starts from the state the
previous one ended in and the mesh phases run on (phase-continuous), so
coexisting branches and jumps show; ``fresh=True`` starts every point from the
static state instead. The step grid is an integer number of RK4 steps per
pair-12 mesh period, n = max(64, ceil(32 w_max / omega_m1)).
"""

from __future__ import annotations

import multiprocessing
import time
from collections.abc import Callable, Iterable, Mapping
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

from ..model.parameters import Parameters
from .point_runner import Carry, IntegrationError, StepGrid, SweepPoint, sweep_loop, warm_kernels
from .protocol import Direction, SweepSettings
from .results import StudyResult, SweepResult

__all__ = [
    "sweep",
    "sweep_both",
    "study",
    "MODULE_STUDY_MM",
    "CLUTCH_STIFFNESS_FACTORS",
    "module_variants",
    "clutch_stiffness_variants",
]

MODULE_STUDY_MM: tuple[float, ...] = (2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 8.0)
CLUTCH_STIFFNESS_FACTORS: tuple[float, ...] = (0.1, 1.0, 5.0, 10.0)


def sweep(
    p: Parameters | None = None,
    direction: Direction = "up",
    *,
    settings: SweepSettings | None = None,
    fresh: bool = False,
    csv_path: str | Path | None = None,
    progress: bool = False,
    on_point: Callable[[dict[str, float]], None] | None = None,
    settled: bool = False,
) -> SweepResult:
    """Run one sweep; returns its table. With csv_path, each finished point is appended and flushed at once.

    With ``settled``, each row also gets the metrics of the settled response
    (:mod:`twospeed.analysis.settled`: the periodic orbit by Newton, or band statistics), beside the protocol's.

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
    last: list[Carry] = [grid.initial_carry()]

    settler = None
    if settled:
        from .settled import Settler

        settler = Settler(grid)

    def run(point: SweepPoint) -> dict[str, float]:
        last[0] = point.carry
        row = point.record()
        if settler is not None:
            row.update(settler.settle(point.omega_h, point.carry))
        return row

    try:
        for row in sweep_loop(grid, points, run, fresh=fresh):
            result.rows.append(row)
            if writer is not None:
                writer(row)
            if on_point is not None:
                on_point(row)
            bar.update(1)
    except IntegrationError as exc:
        exc.partial = result
        raise
    finally:
        bar.close()
        result.final_state = last[0].state.copy()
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
    """The module study of docs/model.md section 7.7: one parameter set per module (mm)."""
    base = Parameters() if base is None else base
    return {f"m = {m:g} mm": base.replace(module_m=m * 1e-3) for m in modules_mm}


def clutch_stiffness_variants(
    base: Parameters | None = None, factors: Iterable[float] = CLUTCH_STIFFNESS_FACTORS
) -> dict[str, Parameters]:
    """The clutch-stiffness study of docs/model.md section 7.7: K_c times each factor."""
    base = Parameters() if base is None else base
    return {f"K_c x {f:g}": base.scaled(clutch_stiffness_Nm_per_rad=f) for f in factors}


def _study_job(label: str, p: Parameters, direction: Direction, settings: SweepSettings, fresh: bool,
               settled: bool = False):
    try:
        return label, direction, sweep(p, direction, settings=settings, fresh=fresh, settled=settled), None
    except IntegrationError as exc:
        return label, direction, exc.partial, str(exc)


def study(
    variants: Mapping[str, Parameters],
    *,
    name: str = "study",
    directions: Iterable[Direction] = ("up", "down"),
    settings: SweepSettings | None = None,
    fresh: bool = False,
    workers: int | None = None,
    progress: bool = False,
    settled: bool = False,
) -> StudyResult:
    """One sweep per variant and direction, in parallel worker processes (workers=1: in this process).

    ``settled``: every sweep also gives the settled-response columns (see :func:`sweep`)."""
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
                result.add(*_study_job(label, p, d, settings, fresh, settled))
                bar.update(1)
        else:
            start = "fork" if "fork" in multiprocessing.get_all_start_methods() else "spawn"
            if start == "fork":  # compile (or load) the kernels once here: forked workers inherit them
                warm_kernels(jobs[0][1], settings)
            ctx = multiprocessing.get_context(start)
            with ProcessPoolExecutor(max_workers=workers, mp_context=ctx) as pool:
                futures = [pool.submit(_study_job, label, p, d, settings, fresh, settled) for label, p, d in jobs]
                for fut in as_completed(futures):
                    result.add(*fut.result())
                    bar.set_postfix_str(f"last done: {result.last_label}")
                    bar.update(1)
    finally:
        bar.close()
    result.wall_time_s = time.perf_counter() - t0
    return result

