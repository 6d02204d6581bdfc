"""Throughput of the ensemble kernel against the single-system sweep kernel: prints figures, asserts nothing.

    .venv/bin/python benchmarks/bench_ensemble.py               # about a minute
    .venv/bin/python benchmarks/bench_ensemble.py --no-compile  # skip the cold compile and the instruction count

Figures, all measured in this one run:

1. throughput per core: member RK4 steps per second of CPU time of
   ``twospeed.core.ensemble.integrate_ensemble`` (8, 64 and 256 members in
   one call) against ``twospeed.core.kernels.integrate_point`` called once
   per member (the single-system sweep kernel), on the same starts and the
   same grid: a standard sweep point (100 transient + 50 recorded mesh
   periods, statistics kept) at omega_h = 1.5, the starts drawn in the
   atlas's box (mesh deflections within +-150 um of the static state, their
   rates within that times omega_n). Rounds alternate between the two, the
   best of each is kept, and the ratio is single / ensemble time per member
   step. CPU time (``time.process_time``) is the figure because it is what a
   core spends: other jobs on the machine stretch the wall time of both
   (printed beside it, with the load average) but not the work. The linear
   clutch law and the power-law clutch (the ``general`` specialisation).
2. the instructions of the member loop: the kernel compiled afresh in a
   child process (empty ``NUMBA_CACHE_DIR``; a kernel loaded from the cache
   has no assembly to inspect), the fused multiply-adds of ``_run_members``
   counted as packed (ymm: 4 float64 lanes, zmm: 8) or scalar, for each
   specialisation (statistics kept or not; linear or power-law clutch).
3. the cold compile: in the same fresh child, the first single-system sweep
   point (import included) and then the first ensemble call with statistics
   and Poincare points (what the ensemble adds to a cold start).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

from twospeed import Parameters
from twospeed.analysis.point_runner import StepGrid
from twospeed.analysis.protocol import SweepSettings
from twospeed.core import kernels as K
from twospeed.core.ensemble import LANES, integrate_ensemble
from twospeed.core.metrics import new_statistics
from twospeed.core.shooting import absolute_state, reduced_state
from twospeed.core.statistics import S_SIZE
from twospeed.model.dofs import E_MESH12, E_MESH34, N_BODIES, N_ELEMENTS
from twospeed.model.equations import P_TD, P_TL, static_state

OMEGA_H = 1.5
TRANSIENT, RECORD = 100, 50  # mesh periods of a standard sweep point
SIZES = (8, 64, 256)
BOX_M = 150e-6  # half-width of the start box on the mesh deflections (m); rates: that times omega_n
ROUNDS = 5
CLUTCHES = {
    "linear clutch": {},
    "power-law clutch": dict(clutch_exponent_a=1.3, clutch_exponent_b=0.7, clutch_exponent_c=0.5),
}


def starts(grid: StepGrid, members: int, seed: int = 1) -> np.ndarray:
    """Absolute states (members, 12) drawn in the box about the static state, gear 1 at its mean speed."""
    rng = np.random.default_rng(seed)
    v = grid.vector
    x_static = static_state(grid.params)
    y0 = reduced_state(x_static, v)
    out = np.empty((members, x_static.size))
    for k in range(members):
        y = y0.copy()
        for e in (E_MESH12, E_MESH34):
            y[e] += rng.uniform(-BOX_M, BOX_M)
            y[N_ELEMENTS + e] += rng.uniform(-BOX_M, BOX_M) * grid.omega_n
        out[k] = absolute_state(y, v, 0.0, x_static[N_BODIES])
    return out


def clock(fn) -> tuple[float, float]:
    """(CPU seconds, wall seconds) of one call."""
    c0, w0 = time.process_time(), time.perf_counter()
    fn()
    return time.process_time() - c0, time.perf_counter() - w0


def throughput(clutch: str) -> None:
    grid = StepGrid(Parameters(**CLUTCHES[clutch]), SweepSettings())
    speed = grid.at(OMEGA_H)
    v = grid.vector
    n_skip, n_record = TRANSIENT * speed.n, RECORD * speed.n
    args = (speed.table, 0, speed.h, speed.omega_m1, speed.omega_m2, n_skip, n_record, v[P_TD], v[P_TL], v)
    print(f"\n{clutch}: omega_h = {OMEGA_H}, n = {speed.n} steps per mesh period, "
          f"{TRANSIENT} + {RECORD} periods = {n_skip + n_record} steps per member")
    print(f"{'members':>8} {'single ns/step':>15} {'ensemble ns/step':>17} {'ratio (CPU)':>12} {'ratio (wall)':>13} "
          f"{'ensemble steps/s':>17}")
    for members in SIZES:
        x0 = starts(grid, members)

        def single(x0=x0):
            for x in x0:
                K.integrate_point(x.copy(), v, speed.excitation(), steps=K.Steps(speed.h, n_skip, n_record),
                                  statistics=new_statistics())

        def ensemble(x0=x0):
            integrate_ensemble(x0.copy(), *args, stats=np.zeros((len(x0), S_SIZE)))

        single()
        ensemble()  # compile or load
        best_single, best_ensemble = [np.inf, np.inf], [np.inf, np.inf]
        for _ in range(ROUNDS):
            best_single = np.minimum(best_single, clock(single))
            best_ensemble = np.minimum(best_ensemble, clock(ensemble))
        steps = members * (n_skip + n_record)
        ns_single, ns_ensemble = best_single[0] / steps * 1e9, best_ensemble[0] / steps * 1e9
        print(f"{members:>8} {ns_single:>15.1f} {ns_ensemble:>17.1f} {ns_single / ns_ensemble:>11.2f}x "
              f"{best_single[1] / best_ensemble[1]:>12.2f}x {steps / best_ensemble[0]:>17.3g}")


_FRESH = r"""
import json, re, time
t0 = time.perf_counter()
import numpy as np
import llvmlite.binding as llvm
from twospeed import Parameters
from twospeed.analysis.point_runner import StepGrid
from twospeed.analysis.protocol import SweepSettings
from twospeed.core import ensemble as E
from twospeed.core.statistics import S_SIZE
from twospeed.model.equations import P_TD, P_TL, static_state
out = {"cpu": llvm.get_host_cpu_name(), "avx512f": "+avx512f" in llvm.get_host_cpu_features().flatten()}
grid = StepGrid(Parameters(), SweepSettings())
speed = grid.at(1.5)
v = grid.vector
out["import_s"] = time.perf_counter() - t0
t1 = time.perf_counter()
speed.record(grid.initial_carry(), 1)
out["single_first_point_s"] = time.perf_counter() - t1
states = np.tile(static_state(grid.params), (E.LANES, 1))
t2 = time.perf_counter()
E.integrate_ensemble(states, speed.table, 0, speed.h, speed.omega_m1, speed.omega_m2, 2 * speed.q * speed.n,
                     speed.n, v[P_TD], v[P_TL], v, stats=np.zeros((E.LANES, S_SIZE)),
                     sections=np.empty((1, E.LANES, 12)))
out["ensemble_first_call_s"] = time.perf_counter() - t2
power = StepGrid(Parameters(clutch_exponent_a=1.3, clutch_exponent_b=0.7, clutch_exponent_c=0.5), SweepSettings())
ps = power.at(1.5)
E.integrate_ensemble(states, ps.table, 0, ps.h, ps.omega_m1, ps.omega_m2, ps.n, ps.n, v[P_TD], v[P_TL],
                     power.vector, stats=np.zeros((E.LANES, S_SIZE)))
loops = {}
for sig, asm in E._run_members.inspect_asm().items():
    body = asm.split("_ZN7cpython")[0]  # the function itself, not its Python wrapper
    fma = re.findall(r"^\s+(vf(?:n)?m(?:add|sub)\d+([ps]d))\s+([^\n]*)", body, re.M)
    key = ("power-law" if str(sig[10]) != "none" else "linear") + " clutch, " + (
        "statistics" if str(sig[-1]) != "none" else "no statistics")
    loops[key] = {"zmm": sum("zmm" in a for _, k, a in fma if k == "pd"),
                  "ymm": sum("ymm" in a for _, k, a in fma if k == "pd"),
                  "xmm packed": sum("mm" in a and "ymm" not in a and "zmm" not in a for _, k, a in fma if k == "pd"),
                  "scalar": sum(k == "sd" for _, k, _ in fma),
                  "calls": len(re.findall(r"^\s+call", body, re.M))}
out["loops"] = loops
print(json.dumps(out))
"""


def fresh_compile() -> None:
    with tempfile.TemporaryDirectory() as cache:
        env = dict(os.environ, NUMBA_CACHE_DIR=cache)
        run = subprocess.run([sys.executable, "-c", _FRESH], env=env, capture_output=True, text=True, check=True)
    out = json.loads(run.stdout)
    print(f"\ncold compile (fresh interpreter, empty numba cache, load {os.getloadavg()[0]:.1f}):")
    print(f"  import {out['import_s']:.2f} s; first single-system sweep point {out['single_first_point_s']:.1f} s; "
          f"then the first ensemble call (statistics + sections) {out['ensemble_first_call_s']:.1f} s")
    print(f"\nfused multiply-adds in the member loop (_run_members) (host CPU {out['cpu']}, "
          f"AVX-512 {'yes' if out['avx512f'] else 'no'}; {LANES} lanes per block):")
    for key, counts in out["loops"].items():
        print(f"  {key:<36} packed zmm {counts['zmm']:>4}, ymm {counts['ymm']:>4}, xmm {counts['xmm packed']:>3}; "
              f"scalar {counts['scalar']:>4}; calls {counts['calls']}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--no-compile", action="store_true", help="skip the cold compile and the instruction count")
    args = parser.parse_args()
    print(f"load average at start: {os.getloadavg()[0]:.2f} ({os.cpu_count()} cores)")
    for clutch in CLUTCHES:
        throughput(clutch)
    if not args.no_compile:
        fresh_compile()


if __name__ == "__main__":
    main()
