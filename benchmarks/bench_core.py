"""Speed of the compiled kernels (sweep, FMU step, continuation): prints figures, asserts nothing.

    .venv/bin/python benchmarks/bench_core.py            # everything (about a minute)
    .venv/bin/python benchmarks/bench_core.py --no-ivp   # skip the scipy comparison
    .venv/bin/python benchmarks/bench_core.py --no-ivp --against /tmp/base   # before/after in one run
    .venv/bin/python benchmarks/bench_core.py --no-ivp --compile /tmp/base   # cold compile times, both checkouts

Figures, in order:
1. nanoseconds per RK4 step of ``twospeed.core.kernels.integrate_point``;
2. seconds per standard sweep point (100 + 50 mesh periods) at omega_h = 0.1, 1.0, 2.0;
3. the full standard up sweep ``twospeed.analysis.sweep(Parameters(), "up")``;
4. the seed study: 11 variants (module 2 .. 8 mm, clutch stiffness x 0.1 .. 10), up + down, 2 workers;
5. the ratio to ``scipy.integrate.solve_ivp`` (RK45, rtol 1e-8, atol 1e-12 rad / 1e-8 rad/s, plain-Python
   right-hand side ``rhs_py`` + ``excitation_py``) on the same single points, both integrators running
   the same standard points (100 + 50 mesh periods from the static state), with the metric differences;
6. the second-run start: a fresh interpreter importing twospeed and running one sweep point, warm cache;
7. the FMU's variable-speed kernel (``twospeed.core.drive.communication_step`` called from Python at omega_h = 1.0)
   per RK4 step, called once per mesh period (as the FMU's doStep does) and once for all 150 periods (the
   kernel without its per-call cost), and the ratios to the sweep kernel's step, on the standard point and
   recording every step (the FMU accumulates the window statistics at every step);
8. with ``--against DIR`` (another checkout, e.g. ``git worktree add /tmp/base <commit>``): the sweep kernel,
   the FMU kernel, the shooting map with its Jacobian and a short continuation, timed in fresh interpreters
   alternating between DIR and this checkout for ``--rounds`` rounds (best of each), in wall and CPU time,
   with the ratios this / DIR;
9. with ``--compile [DIR ...]``: the cold compile of the sweep kernel (one sweep point after the imports) and
   of the FMU kernel (the communication step an FMU's first doStep compiles, 10 RK4 steps), each in a fresh
   interpreter with an empty ``NUMBA_CACHE_DIR``, alternating between each DIR and this checkout for
   ``--rounds`` rounds, in wall and CPU time, with the load average and the ratios of the best times.

``--comparisons-only`` skips figures 1-7. Under load (other jobs on the cores) the CPU time
(``time.process_time``) is the steadier figure: it leaves out the time the other jobs hold the core.

All times are the best of a few repetitions (the minimum is the least disturbed by other load) unless
said otherwise; everything is measured in this one run.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time

import numpy as np
from checkouts import SHIM

from twospeed import Parameters, study, sweep
from twospeed.analysis.point_runner import StepGrid
from twospeed.analysis.protocol import SweepSettings
from twospeed.analysis.sweep import clutch_stiffness_variants, module_variants
from twospeed.core import kernels as K
from twospeed.core.metrics import new_statistics, point_metrics
from twospeed.model.equations import (
    P_RB1,
    P_RB2,
    P_RB3,
    P_RB4,
    P_TD,
    P_TL,
    forces_py,
    pair_excitation_py,
    rhs_py,
    static_state,
)

POINTS = (0.1, 1.0, 2.0)
IVP_TRANSIENT, IVP_RECORD = 100, 50  # the standard point of a sweep (after its first)
IVP_PERIODS = IVP_TRANSIENT + IVP_RECORD
METRICS = ("rms_dte1_um", "odte1_um", "kv1", "rms_dte2_um", "kv2", "rms_windup_mrad")


def best_of(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def kernel_point(grid: StepGrid, omega_h: float, transient: int, record: int):
    """One point from the static state with the sweep's step grid: (seconds, steps, metrics)."""
    p, v = grid.params, grid.vector
    n = grid.steps_per_period(omega_h)
    omega_m1 = omega_h * grid.omega_n
    h = 2.0 * math.pi / (n * omega_m1)
    tab = grid.table(n)
    out = {}

    excitation = K.ExcitationTable(tab, 0, omega_m1, omega_m1 * grid.mesh_ratio)

    def run():
        x = static_state(p)
        stats = new_statistics()
        code = K.integrate_point(x, v, excitation, steps=K.Steps(h, transient * n, record * n), statistics=stats)
        assert code >= 0, code
        out["stats"] = stats

    run()  # compile or load from cache
    seconds = best_of(run, 5)
    return seconds, (transient + record) * n, point_metrics(out["stats"], p, omega_h)


def ivp_point(grid: StepGrid, omega_h: float):
    """The same short point with solve_ivp and the plain-Python twins: (seconds, metrics, rhs calls)."""
    from scipy.integrate import solve_ivp

    p, v = grid.params, grid.vector
    n = grid.steps_per_period(omega_h)
    omega_m1 = omega_h * grid.omega_n
    omega_m2 = omega_m1 * grid.mesh_ratio
    h = 2.0 * math.pi / (n * omega_m1)
    def excitation(t):
        return pair_excitation_py(v, 0, omega_m1 * t, omega_m1), pair_excitation_py(v, 1, omega_m2 * t, omega_m2)

    def f(t, x):
        e1, e2 = excitation(t)
        return rhs_py(x, e1, e2, v, v[P_TD], v[P_TL])

    # the kernel's sample instants: the end of every step of the recorded periods
    t_eval = h * np.arange(IVP_TRANSIENT * n + 1, IVP_PERIODS * n + 1)
    atol = np.r_[np.full(6, 1e-12), np.full(6, 1e-8)]
    t0 = time.perf_counter()
    sol = solve_ivp(f, (0.0, t_eval[-1]), static_state(p), method="RK45", rtol=1e-8, atol=atol, t_eval=t_eval)
    seconds = time.perf_counter() - t0
    assert sol.success, sol.message
    xs = sol.y.T
    forces = np.array([forces_py(x, *excitation(t), v)[:2] for x, t in zip(xs, t_eval)])
    dte1 = v[P_RB1] * xs[:, 0] - v[P_RB2] * xs[:, 1]
    dte2 = v[P_RB3] * xs[:, 4] - v[P_RB4] * xs[:, 5]
    windup = xs[:, 2] - xs[:, 3]
    static1, static2 = p.derived.static_force_N
    metrics = {
        "rms_dte1_um": np.sqrt(np.mean(dte1**2)) * 1e6, "odte1_um": np.std(dte1) * 1e6,
        "kv1": forces[:, 0].max() / static1, "rms_dte2_um": np.sqrt(np.mean(dte2**2)) * 1e6,
        "kv2": forces[:, 1].max() / static2, "rms_windup_mrad": np.sqrt(np.mean(windup**2)) * 1e3,
    }
    return seconds, metrics, sol.nfev


def seed_study_seconds(workers: int) -> float:
    variants = {**module_variants(), **clutch_stiffness_variants()}
    t0 = time.perf_counter()
    result = study(variants, workers=workers)
    seconds = time.perf_counter() - t0
    if result.errors:
        print(f"  (study reported {len(result.errors)} failed sweeps: {sorted(result.errors)})")
    return seconds


_SECOND_RUN = """
import time
t0 = time.perf_counter()
from twospeed import SweepSettings, sweep
t1 = time.perf_counter()
sweep(settings=SweepSettings(omega_h_start=1.0, omega_h_stop=1.0))
t2 = time.perf_counter()
print(t1 - t0, t2 - t1)
"""


def second_run_start() -> tuple[float, float, float]:
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", _SECOND_RUN], capture_output=True, text=True, check=True)
    wall = time.perf_counter() - t0
    import_s, point_s = map(float, out.stdout.split())
    return import_s, point_s, wall


# Timed in a fresh interpreter by --against, with PYTHONPATH at either checkout: public entry points only,
# the kernel calls through checkouts.SHIM (prepended).
_COMPARED = r"""
import json, math, time
from twospeed import Parameters, SweepSettings
cont = _module("twospeed.analysis.continuation", "twospeed.continuation")
TransmissionProblem = cont.TransmissionProblem
continue_response = _module("twospeed.analysis.frequency_response", "twospeed.continuation").continue_response
highest_frequency_rad_s = _module("twospeed.model.eigen", "twospeed.eigen").highest_frequency_rad_s
StepGrid = _module("twospeed.analysis.point_runner", "twospeed.point_runner").StepGrid
step_size_s = _module("twospeed.core.step_rule", "twospeed._drive").step_size_s

def best(fn, repeat):  # (wall, CPU) seconds of fn, each the best of repeat runs after a warm-up run
    fn()
    wall, cpu = [], []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return min(wall), min(cpu)

p = Parameters()
grid = StepGrid(p, SweepSettings())
v = grid.vector
n = grid.steps_per_period(1.0)
om = grid.omega_n
tab = grid.table(n)
steps = 150 * n
sweep_s = best(lambda: integrate_point(static_state(p), v, tab, 0, 2 * math.pi / (n * om), om, om * grid.mesh_ratio,
                                       100 * n, 50 * n, new_statistics()), 5)
omega_1 = om / p.teeth_1
period = 2 * math.pi / om
n_fmu = math.ceil(period / step_size_s(om, highest_frequency_rad_s(p)) * (1 - 1e-12))
x0 = static_state(p)
x0[6:] = D.rigid_speeds(v, omega_1)
torques = np.array([p.torque_drive_Nm, p.derived.torque_load_Nm])

def fmu_run():
    x = x0.copy()
    step, _ = fmu_stepper(v.copy(), torques)  # the call of the FMU's doStep: parameters and buffers kept
    for _ in range(150):
        step(x, period / n_fmu, n_fmu)

fmu_s = best(fmu_run, 5)
problem = TransmissionProblem(p)
key = problem.grid_key(0.95)
y0 = problem.initial_state(0.95)
shooting_s = best(lambda: problem.evaluate(y0, 0.95, key, True), 20)
cont_s = best(lambda: continue_response(p, omega_h_start=0.8, omega_h_stop=0.85, seed_from_sweeps=False), 3)
for clock, pick in (("wall", 0), ("cpu", 1)):
    print(json.dumps({"clock": clock, "sweep_ns_per_step": sweep_s[pick] / steps * 1e9,
                      "fmu_ns_per_step": fmu_s[pick] / (150 * n_fmu) * 1e9, "shooting_ms": shooting_s[pick] * 1e3,
                      "continuation_s": cont_s[pick]}))
"""


#: The clocks of figures 8 and 9: wall time, and the process's CPU time (time.process_time), which leaves out
#: the time other jobs on the machine hold the core (it still shows their effect on caches and clock speed).
CLOCKS = ("wall", "cpu")


def compare_against(other: str, rounds: int) -> None:
    """Figure 8: the same measurements for the checkout at other and this one, alternating in fresh interpreters."""
    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    best = {(label, clock): {} for label in ("before", "after") for clock in CLOCKS}
    for round_index in range(rounds):
        print(f"  figure 8, round {round_index + 1} of {rounds}", file=sys.stderr, flush=True)
        for label, root in (("before", os.path.abspath(other)), ("after", here)):
            env = dict(os.environ, PYTHONPATH=root)
            run = subprocess.run([sys.executable, "-c", SHIM + _COMPARED], env=env, cwd=root, capture_output=True,
                                 text=True, check=True)
            for line in run.stdout.splitlines()[-len(CLOCKS):]:
                figures = json.loads(line)
                kept = best[label, figures.pop("clock")]
                for key, value in figures.items():
                    kept[key] = min(value, kept.get(key, math.inf))
    print(f"\n8. before ({other}) / after (this checkout): best of {rounds} alternating fresh interpreters, "
          f"wall time and CPU time")
    for key, unit in (("sweep_ns_per_step", "ns per RK4 step, sweep kernel (omega_h = 1.0, 150 periods)"),
                      ("fmu_ns_per_step", "ns per RK4 step, FMU kernel (omega_h = 1.0, one call per period)"),
                      ("shooting_ms", "ms, one shooting map with its 10 x 10 Jacobian (omega_h = 0.95, 1024 steps)"),
                      ("continuation_s", "s, continue_response over omega_h 0.8 .. 0.85 (the whole pipeline)")):
        print(f"  {unit}:")
        for clock in CLOCKS:
            b, a = best["before", clock][key], best["after", clock][key]
            print(f"    {clock:4s} {b:9.3f} -> {a:9.3f}: ratio after/before {a / b:5.3f}")
    for label in ("before", "after"):
        r = best[label, "cpu"]
        print(f"  {label}: FMU step / sweep step = {r['fmu_ns_per_step'] / r['sweep_ns_per_step']:.2f} (CPU time)")


def fmu_kernel_step(grid: StepGrid, sweep_ns: float) -> None:
    """Figure 7: the FMU's variable-speed kernel per RK4 step, and its ratio to the sweep kernel's step."""
    from twospeed.core import drive as D
    from twospeed.core.step_rule import step_size_s
    from twospeed.model.eigen import highest_frequency_rad_s

    p, v = grid.params, grid.vector
    om = grid.omega_n
    period = 2.0 * math.pi / om
    n = math.ceil(period / step_size_s(om, highest_frequency_rad_s(p)) * (1.0 - 1e-12))
    x0 = static_state(p)
    x0[6:] = D.rigid_speeds(v, om / p.teeth_1)
    window, buffers = np.zeros(D.C_SIZE), D.drive_buffers()
    torques = np.array([p.torque_drive_Nm, p.derived.torque_load_Nm])
    periods = 150

    def run(calls: int) -> None:
        vv = v.copy()
        x, model = x0.copy(), D.drive_model(vv)
        for _ in range(calls):
            D.communication_step(x, torques, window, model, buffers, period / n, n * periods // calls)

    # the sweep kernel on the same 150 periods, every step recorded (as the FMU's window statistics are)
    grid_n = grid.steps_per_period(1.0)
    tab = grid.table(grid_n)
    excitation = K.ExcitationTable(tab, 0, om, om * grid.mesh_ratio)
    steps = K.Steps(2.0 * math.pi / (grid_n * om), 0, periods * grid_n)
    all_recorded_ns = best_of(lambda: K.integrate_point(
        static_state(p), v, excitation, steps=steps, statistics=new_statistics()), 5) / (periods * grid_n) * 1e9
    for calls, label in ((periods, f"one call per mesh period ({n} steps)"), (1, "one call of all periods")):
        run(calls)
        per_step = best_of(lambda calls=calls: run(calls), 5) / (periods * n) * 1e9
        print(f"  {per_step:5.1f} ns per RK4 step, {label}: {per_step / sweep_ns:.2f}x the sweep kernel's step "
              f"({sweep_ns:.1f} ns), {per_step / all_recorded_ns:.2f}x its step recording every step "
              f"({all_recorded_ns:.1f} ns)")


_COLD_COMPILE = r"""
from twospeed import Parameters, SweepSettings, sweep
t1, c1 = time.perf_counter(), time.process_time()
if sys.argv[1] == "sweep":
    sweep(Parameters(), "up", settings=SweepSettings(omega_h_start=1.0, omega_h_stop=1.0))
else:
    p = Parameters()
    v = pack(p)
    x = static_state(p)
    x[6:] = D.rigid_speeds(v, 100.0)
    step, _ = fmu_stepper(v, np.array([p.torque_drive_Nm, p.derived.torque_load_Nm]))
    step(x, 1e-5, 10)  # what the FMU's first doStep compiles, in either checkout
print(json.dumps({"import_s": t1 - t0, "compile_s": time.perf_counter() - t1, "compile_cpu_s": time.process_time() - c1,
                  "load": os.getloadavg()[0]}))
"""


def cold_compile(others: list[str], rounds: int) -> None:
    """Figure 9: cold compile times (empty numba cache) of both kernels, for each of others and this checkout,
    alternating between the checkouts for rounds rounds (best of each)."""
    import tempfile

    here = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    roots = [os.path.abspath(other) for other in others] + [here]
    print(f"\n9. cold compile (fresh interpreter, empty NUMBA_CACHE_DIR): seconds after the imports, wall and CPU, "
          f"{rounds} alternating rounds")
    for kernel in ("sweep", "fmu"):
        best = {root: (math.inf, math.inf) for root in roots}
        for _ in range(rounds):
            for root in roots:
                with tempfile.TemporaryDirectory(prefix="bench_compile_") as cache:
                    env = dict(os.environ, PYTHONPATH=root, NUMBA_CACHE_DIR=cache)
                    script = "import json, os, sys, time\nt0 = time.perf_counter()\n" + SHIM + _COLD_COMPILE
                    run = subprocess.run([sys.executable, "-c", script, kernel], env=env, cwd=root,
                                         capture_output=True, text=True, check=True)
                r = json.loads(run.stdout.splitlines()[-1])
                best[root] = (min(best[root][0], r["compile_s"]), min(best[root][1], r["compile_cpu_s"]))
                print(f"  {kernel:5s} kernel, {root}: {r['compile_s']:6.1f} s wall, {r['compile_cpu_s']:6.1f} s CPU "
                      f"(imports {r['import_s']:.1f} s, load average {r['load']:.2f})", flush=True)
        for root in roots[:-1]:
            print(f"  {kernel} kernel, best: this checkout / {root} = {best[here][0] / best[root][0]:.2f} wall "
                  f"({best[here][0]:.1f} / {best[root][0]:.1f} s), {best[here][1] / best[root][1]:.2f} CPU "
                  f"({best[here][1]:.1f} / {best[root][1]:.1f} s)")


def own_figures(args: argparse.Namespace) -> None:
    """Figures 1-7, this checkout only."""
    p = Parameters()
    settings = SweepSettings()
    grid = StepGrid(p, settings)

    print("\n1-2. kernel: standard points from the static state (100 + 50 mesh periods)")
    per_step_ns = {}
    for omega_h in POINTS:
        seconds, steps, _ = kernel_point(grid, omega_h, settings.transient_periods, settings.record_periods)
        per_step_ns[omega_h] = seconds / steps * 1e9
        print(f"  omega_h = {omega_h:3.1f}: n = {grid.steps_per_period(omega_h):3d} steps/period, {steps:6d} steps,"
              f" {seconds * 1e3:7.2f} ms per point, {seconds / steps * 1e9:5.1f} ns per RK4 step")

    print("\n3. full standard up sweep (241 points)")
    sweep(p, "up")
    seconds = best_of(lambda: sweep(p, "up"), 3)
    print(f"  {seconds:.3f} s")

    print(f"\n4. seed study: 11 variants x (up, down), {args.workers} workers")
    print(f"  {seed_study_seconds(args.workers):.2f} s  (second run: {seed_study_seconds(args.workers):.2f} s)")

    if not args.no_ivp:
        print(f"\n5. solve_ivp (RK45, rtol 1e-8, atol 1e-12 rad / 1e-8 rad/s, rhs_py + excitation_py) vs the kernel:\n"
              f"   both run {IVP_PERIODS} mesh periods from the static state, the last {IVP_RECORD} recorded at the\n"
              f"   kernel's step ends; the solve_ivp time is one run, the kernel's the best of 5")
        for omega_h in POINTS:
            k_s, k_steps, k_metrics = kernel_point(grid, omega_h, IVP_TRANSIENT, IVP_RECORD)
            i_s, i_metrics, nfev = ivp_point(grid, omega_h)
            diffs = ", ".join(
                f"{m} {abs(k_metrics[m] - i_metrics[m]) / abs(i_metrics[m]):.1e}" for m in METRICS
            )
            print(f"  omega_h = {omega_h:3.1f}: solve_ivp {i_s:7.2f} s ({nfev} rhs calls), kernel {k_s * 1e3:6.2f} ms"
                  f" ({k_steps} steps): ratio {i_s / k_s:8.0f}x")
            print(f"      relative metric differences: {diffs}")

    print("\n6. second-run start (fresh interpreter, warm numba cache)")
    import_s, point_s, wall = second_run_start()
    print(f"  import {import_s:.2f} s + first sweep point {point_s:.2f} s = {import_s + point_s:.2f} s"
          f" (process wall time {wall:.2f} s)")

    print("\n7. FMU kernel (variable speed, phases from the rotation angles) at omega_h = 1.0")
    fmu_kernel_step(grid, per_step_ns[1.0])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--no-ivp", action="store_true", help="skip the solve_ivp comparison")
    parser.add_argument("--workers", type=int, default=2, help="worker processes of the seed study (default 2)")
    parser.add_argument("--against", metavar="DIR", help="also time another checkout, alternating (figure 8)")
    parser.add_argument("--rounds", type=int, default=3, help="alternating rounds of figures 8 and 9 (default 3)")
    parser.add_argument("--compile", nargs="*", metavar="DIR",
                        help="cold compile times of both kernels, also for the checkouts DIR (figure 9)")
    parser.add_argument("--comparisons-only", action="store_true", help="figures 8 and 9 only")
    args = parser.parse_args()
    if args.rounds < 1:
        parser.error(f"--rounds = {args.rounds} is out of range; allowed: >= 1")

    print(f"python {sys.version.split()[0]}, {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f}")
    if not args.comparisons_only:
        own_figures(args)
    if args.against:
        compare_against(args.against, args.rounds)
    if args.compile is not None:
        cold_compile(args.compile, args.rounds)


if __name__ == "__main__":
    main()
