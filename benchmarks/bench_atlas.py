"""Benchmark: the attractor atlas of the standard set over omega_h 1.10-2.06, step 0.01, 64 box states per point
(goal: at most 3 minutes on 2 cores).

Prints the load average it started with, the wall time of the starts (sweeps and continuation, run here
while the workers settle the points' box parts) and of the whole atlas, the points' own times (box and
extra parts) and how many things ran at once ((starts + points) / wall), the slowest points, the CPU time
of this process (the starts) and of the workers (the points) with what they make on 2 otherwise idle cores
(everything overlapped: half the total, at least the starts), and, measured in the same run, what brute
force would cost: one start
integrated 25,600 mesh periods (the settling the drive-line mode needs, issue 19) at 1.5, times the
starts, over the workers, and its ratio to the atlas. Then the findings: attractors per kind, families with
births and deaths, the danger band. The tables go to OUT (default results/bench_atlas).
Run: ``python benchmarks/bench_atlas.py [--workers N] [--states N] [--no-continuation] [--out DIR]``.
"""

from __future__ import annotations

import argparse
import os
import resource
import time

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from twospeed import Parameters  # noqa: E402
from twospeed.analysis.atlas import attractor_atlas, omega_h_grid  # noqa: E402
from twospeed.analysis.attractors import AttractorSettings, TransmissionAtlas  # noqa: E402

BRUTE_FORCE_MESH_PERIODS = 25_600


def brute_force_s_per_start(model: TransmissionAtlas, omega_h: float = 1.5) -> float:
    """Wall time per start of 64 starts integrated BRUTE_FORCE_MESH_PERIODS mesh periods (the atlas's ensemble
    integration, one call)."""
    periods = BRUTE_FORCE_MESH_PERIODS // model.base.common_periods
    states = np.repeat(model.center(omega_h)[None], 64, axis=0)
    key = model.base.grid_key(omega_h)
    model.advance(states.copy(), omega_h, key, np.ones(64, bool), 1)  # warm-up
    t0 = time.perf_counter()
    model.advance(states, omega_h, key, np.ones(64, bool), periods)
    return (time.perf_counter() - t0) / 64


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--states", type=int, default=64)
    ap.add_argument("--no-continuation", action="store_true")
    ap.add_argument("--out", default="results/bench_atlas")
    args = ap.parse_args()
    print(f"load average at start: {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; "
          f"OPENBLAS_NUM_THREADS = {os.environ['OPENBLAS_NUM_THREADS']}")
    p = Parameters()
    points = omega_h_grid(1.10, 2.06, 0.01)
    settings = AttractorSettings(states=args.states)
    t0 = time.perf_counter()
    cpu0 = resource.getrusage(resource.RUSAGE_SELF)
    result = attractor_atlas(p, points, settings=settings, workers=args.workers,
                             continuation=not args.no_continuation, progress=True)
    wall = time.perf_counter() - t0
    own = resource.getrusage(resource.RUSAGE_SELF)
    workers_cpu = resource.getrusage(resource.RUSAGE_CHILDREN)
    parent_cpu = own.ru_utime + own.ru_stime - cpu0.ru_utime - cpu0.ru_stime
    points_cpu = workers_cpu.ru_utime + workers_cpu.ru_stime
    result.write(args.out)
    meta = result.metadata
    point_times = meta["point_wall_time_s"]
    total_own = sum(point_times.values())
    parts = meta["point_part_wall_time_s"].values()
    box_s, extra_s = sum(t["box"] for t in parts), sum(t["extra"] for t in parts)
    print(f"atlas: {len(points)} points x ({args.states} box + rest + sweeps + continuation) starts, "
          f"{args.workers} workers: {wall:.1f} s wall ({wall / 180:.2f} of the 3-minute goal); starts "
          f"(sweeps, continuation, in this process beside the box parts) {meta['starts_wall_time_s']:.1f} s; "
          f"points {total_own:.1f} s of work (box parts {box_s:.1f} s, extra parts {extra_s:.1f} s); "
          f"(starts + points) / wall = {meta['parallel_share']:.2f} at once; {meta['newton_calls']} Newton solves")
    idle = max(parent_cpu, (parent_cpu + points_cpu) / 2)
    print(f"CPU: this process (starts, tables) {parent_cpu:.1f} s, the workers (points) {points_cpu:.1f} s; on 2 idle "
          f"cores, all overlapped: {idle:.1f} s ({idle / 180:.2f} of the goal); wall / that = {wall / idle:.2f}")
    slow = sorted(point_times.items(), key=lambda kv: -kv[1])[:5]
    print("slowest points: " + ", ".join(f"{w} ({t:.1f} s)" for w, t in slow))
    starts = sum(args.states + 1 + n for n in meta["extra_starts_per_point"].values())
    brute = brute_force_s_per_start(TransmissionAtlas(p))
    print(f"brute force ({BRUTE_FORCE_MESH_PERIODS} mesh periods per start, {brute * 1e3:.1f} ms at 1.5): "
          f"{starts} starts / {args.workers} workers = {starts * brute / args.workers:.1f} s; atlas / brute force "
          f"= {wall / (starts * brute / args.workers):.2f}")
    table = result.table
    print("attractor rows per kind: " + ", ".join(f"{k} {n}" for k, n in table.kind.value_counts().items()))
    for f in result.families:
        if f.points >= 2 or f.max_basin_fraction > 0.05:
            print(f"  family {f.family:>3} {f.kind:<15} k={f.period_multiple or '-'} {f.start:.2f}-{f.stop:.2f} "
                  f"born {f.birth} ({f.birth_at:.3f}), dies {f.death} ({f.death_at:.3f}); max basin "
                  f"{f.max_basin_fraction:.2f}, max Kv1 {f.max_kv1:.3f}, max Kv2 {f.max_kv2:.3f}")
    for b in result.bands:
        print(f"danger band {b.omega_h_low:.2f}-{b.omega_h_high:.2f} ({b.points} points): worst Kv1 {b.worst_kv1:.3f} "
              f"at {b.worst_kv1_at:.2f} (main {b.main_kv1_there:.3f}), worst Kv2 {b.worst_kv2:.3f} at "
              f"{b.worst_kv2_at:.2f}, ODTE1 {b.worst_odte1_um:.2f} um, ODTE2 {b.worst_odte2_um:.2f} um, osc windup "
              f"{b.worst_osc_windup_mrad:.3f} mrad")
    print(f"tables in {args.out}/")


if __name__ == "__main__":
    main()
