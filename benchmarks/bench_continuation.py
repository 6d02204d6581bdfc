"""Benchmark: continue the whole standard range 0.1 <= omega_h <= 2.5 (target: under 60 s on 2 cores).

Prints the wall time (after a JIT warm-up), the period-map evaluations, the branches, the bifurcations and
the coverage of the range: the union of the omega_h intervals between consecutive orbits of every branch,
by stable orbits (both ends stable), by unstable ones, in all, and the gaps no branch covers.
With ``--compare-single`` the same range is continued by single shooting too (one segment per excitation
period, the method before multiple shooting) and the ratios are printed. With ``--compare-smooth`` it is
continued once more without the switching events and without branch switching at +1 crossings (the
continuation before it handled non-smooth transitions), first, and the ratios are printed.
The BLAS thread setting is printed first: the bordered shooting systems are small (161 unknowns), and
on a loaded machine OpenBLAS threads can make their solves 20-30x slower (``OPENBLAS_NUM_THREADS=1`` avoids it).
Run: ``python benchmarks/bench_continuation.py [START STOP] [--compare-single] [--compare-smooth]``.
"""

from __future__ import annotations

import os
import sys
import time

from twospeed import Parameters
from twospeed.analysis.continuation import ContinuationSettings
from twospeed.analysis.continuation.events import TRANSITION_KINDS
from twospeed.analysis.frequency_response import continue_response


def _union(intervals: list[tuple[float, float]]) -> list[tuple[float, float]]:
    out: list[list[float]] = []
    for a, b in sorted(intervals):
        if out and a <= out[-1][1] + 1e-9:
            out[-1][1] = max(out[-1][1], b)
        else:
            out.append([a, b])
    return [(a, b) for a, b in out]


def coverage(res, start: float, stop: float) -> dict[str, list[tuple[float, float]]]:
    """Intervals of [start, stop] covered by stable / unstable / any orbits, and the uncovered gaps."""
    parts: dict[str, list[tuple[float, float]]] = {"stable": [], "unstable": [], "all": []}
    for b in res.branches:
        for p0, p1 in zip(b.points[:-1], b.points[1:]):
            iv = (min(p0.lam, p1.lam), max(p0.lam, p1.lam))
            parts["all"].append(iv)
            parts["stable" if (p0.stable and p1.stable) else "unstable"].append(iv)
    out = {k: _union(v) for k, v in parts.items()}
    gaps, at = [], start
    for a, b in out["all"]:
        if a > at + 1e-9:
            gaps.append((at, min(a, stop)))
        at = max(at, b)
    if at < stop - 1e-9:
        gaps.append((at, stop))
    out["gaps"] = gaps
    return out


def timed(p: Parameters, start: float, stop: float, **options):
    """continue_response over [start, stop] and the CPU time it took (s; on a shared machine the wall time
    grows with the load, the CPU time much less)."""
    t0 = time.process_time()
    res = continue_response(p, omega_h_start=start, omega_h_stop=stop, **options)
    return res, time.process_time() - t0


def report(res, cpu_s: float, start: float, stop: float, *, details: bool = True) -> dict[str, float]:
    """Print branches, coverage and (with details) bifurcations; return the coverage totals."""
    print(f"continuation {start} <= omega_h <= {stop}, {res.problem.segments_per_period} shooting segment(s) per "
          f"period: {res.wall_time_s:.2f} s wall, {cpu_s:.2f} s CPU, {res.evaluations} period-map evaluations, "
          f"{len(res.branches)} branches, {len(res.bifurcations)} bifurcations "
          f"({sum(b.changes_stability for b in res.bifurcations)} where an orbit gains or loses stability)")
    for b in res.branches:
        print(f"  branch {b.index:>2} x{b.multiple}: {len(b.points):>4} orbits, "
              f"omega_h {b.lam.min():.4f}..{b.lam.max():.4f}, {int(b.stable.sum())} stable; {b.stop_reason}")
    cov = coverage(res, start, stop)
    totals = {}
    for name in ("stable", "unstable", "all", "gaps"):
        totals[name] = sum(b - a for a, b in cov[name])
        print(f"  coverage {name:<8} {totals[name]:.4f} of {stop - start:.4f} in {len(cov[name])} intervals"
              + (": " + ", ".join(f"{a:.4f}-{b:.4f}" for a, b in cov[name]) if name == "gaps" else ""))
    for line in res.summary():
        print(f"  {line}")
    if details:
        for bif in res.bifurcations:
            if bif.kind in TRANSITION_KINDS and not bif.changes_stability:
                continue  # the switching events without a stability change are in the bifurcation table
            m = bif.point.metrics
            print(f"  {bif.kind:<16} branch {bif.branch:>2} omega_h = {bif.lam:.5f}  ODTE1 {m['odte1_um']:.3f} um"
                  f"  ODTE2 {m['odte2_um']:.3f} um  |mu| {abs(bif.critical_multiplier):.4f}"
                  f"{'' if bif.changes_stability else '  (between unstable orbits)'}  {bif.detail}")
    return totals


def main() -> None:
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    start, stop = (float(args[0]), float(args[1])) if len(args) == 2 else (0.1, 2.5)
    p = Parameters()
    print(f"OPENBLAS_NUM_THREADS = {os.environ.get('OPENBLAS_NUM_THREADS', 'unset (OpenBLAS default)')}")
    t0 = time.perf_counter()
    continue_response(p, omega_h_start=0.8, omega_h_stop=0.82, seed_from_sweeps=False)  # JIT warm-up
    print(f"warm-up (JIT, cache) {time.perf_counter() - t0:.2f} s")
    smooth = None
    if "--compare-smooth" in sys.argv:
        smooth, smooth_cpu = timed(p, start, stop,
                                   settings=ContinuationSettings(locate_events=False, switch_branches=False))
        print("without switching events and branch switching:")
        plain = report(smooth, smooth_cpu, start, stop, details=False)
    res, cpu = timed(p, start, stop)
    multi = report(res, cpu, start, stop)
    if smooth is not None:
        print(f"with / without switching events and branch switching in this run: wall time "
              f"{res.wall_time_s / smooth.wall_time_s:.2f}x, CPU time {cpu / smooth_cpu:.2f}x, period-map evaluations "
              f"{res.evaluations / smooth.evaluations:.2f}x, branches {len(res.branches)} / {len(smooth.branches)}, "
              f"stable coverage {multi['stable']:.4f} / {plain['stable']:.4f}")
    if "--compare-single" in sys.argv:
        single, single_cpu = timed(p, start, stop, segments_per_period=1)
        one = report(single, single_cpu, start, stop, details=False)
        print(f"multiple / single shooting in this run: wall time {res.wall_time_s / single.wall_time_s:.2f}x, "
              f"unstable coverage {multi['unstable']:.4f} / {one['unstable']:.4f}, "
              f"branches {len(res.branches)} / {len(single.branches)}")


if __name__ == "__main__":
    main()
