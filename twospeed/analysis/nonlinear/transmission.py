"""The transmission's response at constant speed: time histories, Poincare sections, the largest Lyapunov exponent,
the classification of a point and the bifurcation diagram of a sweep (rules in :mod:`twospeed.analysis.nonlinear`)."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence

import numpy as np

from ...model.dofs import N_STATES
from ...model.equations import static_state
from ...model.parameters import Parameters
from ..point_runner import Carry, ConstantSpeed, IntegrationError, StepGrid, SweepPoint, sweep_loop
from ..protocol import Direction, SweepSettings
from .elastic import ElasticNorm, least_damped_decay_rate_per_s
from .maps import Benettin, LyapunovEstimate, decide_kind, find_period
from .results import BifurcationResult, Classification, PoincareSection, Section, TimeHistory
from .settings import SectionSettings

__all__ = ["SectionSettings", "time_history", "poincare_section", "largest_lyapunov", "classify_response",
           "bifurcation_diagram"]


def _carry_for(p: Parameters, state: np.ndarray | None, period_index: int) -> Carry:
    if state is None:
        return Carry(state=static_state(p), period_index=int(period_index))
    x = np.array(state, dtype=float)
    if x.shape != (N_STATES,):
        raise ValueError(f"state has shape {x.shape}; allowed: ({N_STATES},)")
    return Carry(state=x, period_index=int(period_index))


def _grid(p: Parameters | None, settings: SweepSettings | None) -> StepGrid:
    return StepGrid(Parameters() if p is None else p, SweepSettings() if settings is None else settings)


def _classify(speed: ConstantSpeed, carry: Carry, norm: ElasticNorm, s: SectionSettings,
              tol_lyap: float) -> Classification:
    """Settle, sample and classify the response from carry (advanced in place)."""
    q = speed.q
    w = s.window_common_periods
    settle_periods = (q - carry.period_index) % q  # start the windows on a common-period boundary
    speed.advance(carry, settle_periods)
    rng = np.random.default_rng(s.seed)
    direction = norm.from_elastic(rng.standard_normal(10))
    pert = Carry(carry.state + direction * (s.separation_m / norm.norm(direction)), carry.period_index)
    bench = Benettin(s.separation_m, s.lyapunov_align_s)
    dist = norm.norms
    budget_s = s.max_settle_s
    while True:
        samples = np.empty((w * q, N_STATES))
        for c in range(w):
            if c < w - 1:
                samples[c * q:(c + 1) * q] = speed.section(carry, q)
            else:
                hist = speed.history(carry, q)
                samples[c * q:(c + 1) * q] = hist[speed.n - 1::speed.n]
                amplitude = float(np.sqrt(np.mean(dist(hist - hist.mean(axis=0)) ** 2)))
            speed.advance(pert, q)
            d = pert.state - carry.state
            factor = bench.add(norm.norm(d), q * speed.period_s)
            pert.state = carry.state + norm.from_elastic(norm.coordinates(d)) * factor
        settle_periods += w * q
        scale = max(amplitude, 1e-300)
        tol = s.rel_tol * scale
        elapsed = settle_periods * speed.period_s
        final = elapsed >= budget_s - 1e-12
        white = norm.whiten(samples)
        period_c, res_c, sep_c = find_period(white[q - 1::q], s.max_subharmonic, tol,
                                             min_separation=0.0 if final else s.min_separation)
        if final or (period_c is not None and 0.5 * bench.time >= s.lyapunov_min_s - 1e-12):
            break
    period_m, res_m, _ = find_period(white, q * s.max_subharmonic, tol)
    lyap = bench.estimate(0.5)
    section = PoincareSection(speed.omega_h, "mesh", samples, norm.coordinates(samples), speed.period_s, q, 1 % q)
    return Classification(
        omega_h=speed.omega_h,
        kind=decide_kind(period_c, lyap.exponent_per_s, tol_lyap),
        period_mesh=period_m,
        period_common=period_c,
        residual_mesh=float(res_m[period_m - 1] if period_m else res_m.min()) / scale,
        residual_common=float(res_c[period_c - 1] if period_c else res_c.min()) / scale,
        separation_common=float(sep_c[period_c - 1] if period_c else np.inf) / scale,
        lyapunov=lyap,
        lyapunov_tol_per_s=tol_lyap,
        amplitude_m=amplitude,
        settle_time_s=elapsed,
        steps_per_period=speed.n,
        common_periods=q,
        section=section,
        final_state=carry.state.copy(),
        mesh_period_s=speed.period_s,
        final_period_index=carry.period_index,
    )


def _lyap_tol(p: Parameters, s: SectionSettings) -> float:
    return s.lyapunov_tol_per_s if s.lyapunov_tol_per_s is not None else 0.5 * least_damped_decay_rate_per_s(p)


def time_history(
    p: Parameters | None,
    omega_h: float,
    *,
    state: np.ndarray | None = None,
    period_index: int = 0,
    periods: int = 16,
    transient_periods: int = 0,
    settings: SweepSettings | None = None,
) -> TimeHistory:
    """Every step's state over ``periods`` mesh periods at omega_h, after ``transient_periods``.

    Starts from ``state`` at ``period_index`` (default: the static state, both mesh phases 0),
    on the step grid of :class:`twospeed.analysis.sweep.StepGrid`.
    """
    p = Parameters() if p is None else p
    grid = _grid(p, settings)
    speed = grid.at(float(omega_h))
    carry = _carry_for(p, state, period_index)
    speed.advance(carry, transient_periods)
    start = carry.period_index
    hist = speed.history(carry, periods)
    t = speed.h * np.arange(1, len(hist) + 1)
    return TimeHistory(float(omega_h), t, hist, ElasticNorm(p).coordinates(hist), speed.n, start)


def poincare_section(
    p: Parameters | None,
    omega_h: float,
    *,
    state: np.ndarray | None = None,
    period_index: int = 0,
    points: int = 256,
    per: Section = "mesh",
    transient_periods: int = 400,
    settings: SweepSettings | None = None,
) -> PoincareSection:
    """``points`` section points at omega_h after ``transient_periods`` mesh periods.

    per = "mesh": one point per pair-12 mesh period; "common": one per common period,
    taken where both mesh phases are 0 (the transient is extended to the next common boundary).
    """
    if per not in ("mesh", "common"):
        raise ValueError(f"per = {per!r} is not allowed; allowed: mesh, common")
    if points < 1:
        raise ValueError(f"points = {points} is out of range; allowed: >= 1")
    p = Parameters() if p is None else p
    speed = _grid(p, settings).at(float(omega_h))
    carry = _carry_for(p, state, period_index)
    speed.advance(carry, transient_periods)
    stride = 1
    if per == "common":
        speed.advance(carry, (speed.q - carry.period_index) % speed.q)
        stride = speed.q
    first = (carry.period_index + stride) % speed.q
    x = speed.section(carry, points, stride=stride)
    return PoincareSection(float(omega_h), per, x, ElasticNorm(p).coordinates(x), speed.period_s * stride, speed.q,
                           first)


def largest_lyapunov(
    p: Parameters | None,
    omega_h: float,
    *,
    state: np.ndarray | None = None,
    period_index: int = 0,
    duration_s: float = 0.5,
    transient_periods: int = 400,
    align_s: float = 0.05,
    separation_m: float = 1e-10,
    interval_periods: int | None = None,
    seed: int = 12345,
    settings: SweepSettings | None = None,
) -> LyapunovEstimate:
    """Largest Lyapunov exponent (1/s) of the RK4 map at omega_h, by two trajectories and renormalization.

    The separation is measured in the elastic energy norm (rigid body excluded)
    and renormalized every ``interval_periods`` mesh periods (default: one
    common period); averaged over ``duration_s`` after ``align_s``.
    """
    p = Parameters() if p is None else p
    speed = _grid(p, settings).at(float(omega_h))
    norm = ElasticNorm(p)
    carry = _carry_for(p, state, period_index)
    speed.advance(carry, transient_periods)
    interval = speed.q if interval_periods is None else int(interval_periods)
    if interval < 1:
        raise ValueError(f"interval_periods = {interval_periods} is out of range; allowed: >= 1")
    direction = norm.from_elastic(np.random.default_rng(seed).standard_normal(10))
    pert = Carry(carry.state + direction * (separation_m / norm.norm(direction)), carry.period_index)
    bench = Benettin(separation_m, align_s)
    dt = interval * speed.period_s
    while bench.time < duration_s - 1e-12:
        speed.advance(carry, interval)
        speed.advance(pert, interval)
        d = pert.state - carry.state
        factor = bench.add(norm.norm(d), dt)
        pert.state = carry.state + norm.from_elastic(norm.coordinates(d)) * factor
    return bench.estimate()


def classify_response(
    p: Parameters | None,
    omega_h: float,
    *,
    state: np.ndarray | None = None,
    period_index: int = 0,
    transient_periods: int = 400,
    section: SectionSettings | None = None,
    settings: SweepSettings | None = None,
) -> Classification:
    """Period, kind and largest exponent of the response at omega_h (see the module doc for the rules).

    Starts from ``state`` (default: the static state, mesh phases 0), drops
    ``transient_periods`` mesh periods, then tests windows until the common
    section repeats or ``section.max_settle_s`` has passed.
    """
    p = Parameters() if p is None else p
    s = SectionSettings() if section is None else section
    speed = _grid(p, settings).at(float(omega_h))
    carry = _carry_for(p, state, period_index)
    speed.advance(carry, transient_periods)
    return _classify(speed, carry, ElasticNorm(p), s, _lyap_tol(p, s))


def bifurcation_diagram(
    p: Parameters | None = None,
    direction: Direction = "up",
    settings: SweepSettings | None = None,
    *,
    section: SectionSettings | None = None,
    omega_h: Sequence[float] | None = None,
    progress: bool = False,
    on_point: Callable[[Classification], None] | None = None,
) -> BifurcationResult:
    """Classify every point of a sweep, continuing the state point to point as
    :func:`twospeed.analysis.sweep.sweep` does.

    The points are ``settings.grid(direction)`` unless ``omega_h`` lists them
    (in the order run). Per point: the sweep's transient, then the windows of
    :func:`classify_response`, then ``settings.record_periods`` of sweep
    metrics; the state and period index carry on to the next point. On blow-up
    raises :class:`twospeed.analysis.sweep.IntegrationError` whose ``partial`` holds the finished points.
    """
    p = Parameters() if p is None else p
    settings = SweepSettings() if settings is None else settings
    s = SectionSettings() if section is None else section
    if direction not in ("up", "down"):
        raise ValueError(f"direction = {direction!r} is not allowed; allowed: up, down")
    t0 = time.perf_counter()
    grid = StepGrid(p, settings)
    norm = ElasticNorm(p)
    tol = _lyap_tol(p, s)
    points = settings.grid(direction) if omega_h is None else np.asarray(omega_h, dtype=float)
    result = BifurcationResult(p, settings, s, direction, [], [])
    from tqdm import tqdm

    def classify_point(point: SweepPoint) -> tuple[Classification, dict[str, float]]:
        point.speed.advance(point.carry, point.transient_periods)
        c = _classify(point.speed, point.carry, norm, s, tol)
        return c, point.speed.record(point.carry, point.record_periods)

    run = tqdm(points, desc=f"bifurcation {direction}", disable=not progress, leave=False)
    try:
        for c, row in sweep_loop(grid, run, classify_point):
            result.points.append(c)
            result.metrics.append(row)
            if on_point is not None:
                on_point(c)
    except IntegrationError as exc:
        result.wall_time_s = time.perf_counter() - t0
        exc.partial = result
        raise
    result.wall_time_s = time.perf_counter() - t0
    return result
