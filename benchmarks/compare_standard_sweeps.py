"""Compare the standard up and down sweeps of this checkout with those of another commit, point by point.

The other commit's library is checked out into a temporary git worktree and
imported in a subprocess with its own numba cache folder; this checkout's
library runs in a subprocess too, with the same runner code. Three
comparisons, on the standard parameter set and the sweep settings of
docs/model.md (or a reduced omega_h grid):

1. **the sweeps**: both builds run the public ``twospeed.analysis.sweep.sweep``; each
   point starts from the state its own build's previous point ended in;
2. **the points from common start states**: every point is run by both builds
   from the state this checkout's sweep entered it with (the kernel
   ``twospeed.core.kernels.integrate_point``, the point's transient and recorded
   mesh periods), so a difference there is the kernel's own, not one carried
   in from an earlier point;
3. **the periodic orbits**: at every *periodic point* both builds solve the
   orbit by Newton (``twospeed.analysis.continuation.solve_orbit``, tolerance
   ``NEWTON_TOL``) from the same start, and the orbit's metrics (whole
   excitation periods on the orbit) are compared;
4. **the FMU's outputs**: both builds run the FMU's compiled communication
   step (``twospeed.core.drive``) over the runs of ``FMU_CASES`` from the same
   start, and every output of every step is compared bit for bit.

Comparison 2 also counts the points whose kernel statistics (the raw sums the
metrics come from) and metrics agree bit for bit. The calls that differ
between checkouts (layout, kernel interface) are benchmarks/checkouts.py's.

Every point is classified with this checkout's library (docs/model.md, "Checks"):

- **periodic**: :class:`twospeed.analysis.settled.Settler`, with one look at the
  state the point ends in (``ONE_LOOK``), finds that it repeats after k = 1,
  2 or 4 excitation periods to its ``repeat_tol``, or finds by Newton a stable
  orbit of k periods within its ``newton_distance`` (the orbit the response
  settles to). The protocol's recorded window is still on its way there: the
  standard set's clutch mode (damping ratio 0.0022) decays over about a
  second, longer than a point's 150 mesh periods; the smallest *return
  mismatch* (the state the point ends in against itself k = 1, 2, 4, 8
  excitation periods later, per reduced coordinate over its static scale) is
  printed to show by how much;
- **insensitive**: rerun from its start state with every component
  multiplied by 1 + ``PERTURBATION``, no metric of the point moves by more
  than ``INSENSITIVE`` relative. A change in the last bits of the kernel's
  arithmetic acts like such a perturbation, so at a sensitive point the two
  builds differ by about as much as the point's own sensitivity says.

A metric pair (a, b) differs by |a - b| / max(|a|, |b|) (0 when both are 0).
The check passes when the periodic orbits (3), the insensitive points (2) and
the FMU's outputs (4) agree to ``AGREEMENT``; comparison 1 is printed for the record. With
``--csv`` the per-point table is written.

Run: ``python benchmarks/compare_standard_sweeps.py [--against 414d090] [--omega-h-step 0.05] [--csv out.csv]``
(about 2.5 minutes on the full standard grid; figures in benchmarks/README.md).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from checkouts import SHIM  # noqa: E402

from twospeed.analysis.continuation import TransmissionProblem, to_reduced  # noqa: E402
from twospeed.analysis.point_runner import Carry, StepGrid, SweepPoint, sweep_loop  # noqa: E402
from twospeed.analysis.protocol import SweepSettings  # noqa: E402
from twospeed.analysis.settled import SETTLED_METHOD_CODE, SettledSettings, Settler  # noqa: E402
from twospeed.model.parameters import Parameters  # noqa: E402

#: Excitation-period multiples of the printed return mismatch (period-1 to period-8 responses).
RETURN_MULTIPLES = (1, 2, 4, 8)
#: The settled-response search with one look at a point's end state: its return after 1, 2, 4 excitation
#: periods and one Newton attempt (the library's default integrates up to 400 periods more, for the metrics).
ONE_LOOK = SettledSettings(max_periods=1, band_windows=1, band_window_periods=1)
#: The settled methods that find a periodic response.
PERIODIC_METHODS = (SETTLED_METHOD_CODE["newton"], SETTLED_METHOD_CODE["integrated"])
#: Newton tolerance of the orbit comparison (scaled residual): three decades below AGREEMENT, so that the
#: orbits of both builds are fixed well within it (the library's default, 1e-9, is the agreement itself).
NEWTON_TOL = 1e-12
#: Relative perturbation of every start-state component for the sensitivity rerun: about 500 ulp, more than
#: the differences fused multiply-add contraction leaves in a state over a point's steps.
PERTURBATION = 1e-13
#: Largest metric change under PERTURBATION of an insensitive point: an amplification of at most 100.
INSENSITIVE = 1e-11
#: The agreement the standard sweeps are held to at periodic points.
AGREEMENT = 1e-9
#: Runs of the FMU's compiled communication step compared output by output (comparison 4): parameter changes,
#: torques (N m, the load torque as a fraction of the balanced one), omega_h of the start and communication steps
#: of one pair-12 mesh period each. The standard set balanced, power loss with the sprag ratchet, the power-law
#: sprag clutch at resonance with a large transmission error, and the velocity law.
FMU_CASES = {
    "standard": ({}, 1000.0, 1.0, 1.0, 150),
    "sprag power loss": ({"clutch_law": "sprag"}, -3000.0, 0.0, 1.0, 60),
    "power-law sprag, resonant": ({"clutch_law": "sprag", "clutch_exponent_a": 1.5, "clutch_exponent_b": 0.7,
                                   "clutch_exponent_c": 0.5, "stiffness_variation": 1.0, "ste_amplitude_1_m": 3e-5,
                                   "ste_amplitude_2_m": 3e-5}, 200.0, 0.2, 0.9, 60),
    "velocity law": ({"clutch_law": "velocity", "clutch_exponent_c": 1.0}, 200.0, 0.5, 1.0, 60),
}
#: FMU output -> its slot in the kernel's window, by name in either checkout (twospeed.core.drive.C_*).
FMU_OUTPUTS = {
    "mesh_force_12_N": ("C_F12", "C_F1"), "mesh_force_34_N": ("C_F34", "C_F2"), "dte_12_m": ("C_DTE12", "C_DTE1"),
    "dte_34_m": ("C_DTE34", "C_DTE2"), "clutch_windup_rad": ("C_WINDUP",), "clutch_torque_Nm": ("C_TC",),
    "mesh_force_12_max_N": ("C_F12_MAX", "C_F1_MAX"), "mesh_force_12_min_N": ("C_F12_MIN", "C_F1_MIN"),
    "mesh_force_34_max_N": ("C_F34_MAX", "C_F2_MAX"), "mesh_force_34_min_N": ("C_F34_MIN", "C_F2_MIN"),
    "dte_12_rms_m": ("C_DTE12_RMS", "C_DTE1_RMS"), "dte_12_mean_m": ("C_DTE12_MEAN", "C_DTE1_MEAN"),
    "dte_34_rms_m": ("C_DTE34_RMS", "C_DTE2_RMS"), "dte_34_mean_m": ("C_DTE34_MEAN", "C_DTE2_MEAN"),
    "clutch_windup_rms_rad": ("C_WINDUP_RMS",), "clutch_windup_mean_rad": ("C_WINDUP_MEAN",),
    "contact_loss_fraction_12": ("C_LOSS_FRACTION12", "C_LOSS_FRACTION1"),
    "contact_loss_fraction_34": ("C_LOSS_FRACTION34", "C_LOSS_FRACTION2"), "overrun_fraction": ("C_OVERRUN_FRACTION",),
    "omega_1_rad_s": ("C_OMEGA1",), "omega_4_rad_s": ("C_OMEGA4",), "theta_1_rad": ("C_THETA1",),
    "theta_4_rad": ("C_THETA4",), "mesh_frequency_12_rad_s": ("C_MESH_FREQUENCY12", "C_MESH_FREQUENCY1"),
    "omega_rigid_rad_s": ("C_OMEGA_RIGID",), "clutch_engaged": ("C_ENGAGED",),
    "contact_lost_12": ("C_LOSS12", "C_LOSS1"), "contact_lost_34": ("C_LOSS34", "C_LOSS2"),
}
#: Points between two progress lines on stderr.
PROGRESS_EVERY = 20
#: Row entries that are not metrics.
NOT_METRICS = ("omega_h", "steps_per_period")

#: Runs in the subprocess with the library under comparison first on sys.path, after checkouts.SHIM; prints JSON
#: on its last line. Only long-standing public names: the sweep, the packed model, the excitation table, the point
#: kernel and its statistics (as hex, to compare bit for bit), the metrics, the orbit solver, the FMU's kernel.
RUNNER = """
import json, math, sys
from fractions import Fraction
import twospeed
from twospeed import Parameters, SweepSettings, sweep
args = json.loads(sys.stdin.read())
p = Parameters()
settings = SweepSettings(**args["settings"])
rows = {d: sweep(p, d, settings=settings).rows for d in args["directions"]}
v = pack(p)
ratio = Fraction(p.teeth_3, p.teeth_2)
points, statistics = [], []
for s in args["starts"]:
    n = s["n"]
    omega_m1 = s["omega_h"] * p.derived.omega_n_rad_s
    stats = new_statistics()
    x = np.array(s["state"])
    code = integrate_point(x, v, excitation_table(n, ratio.denominator, float(ratio), v), s["period_index"] * n,
                           2.0 * math.pi / (n * omega_m1), omega_m1, omega_m1 * float(ratio),
                           s["transient_periods"] * n, s["record_periods"] * n, stats)
    points.append(point_metrics(stats, p, s["omega_h"]) if code >= 0 else None)
    statistics.append([float(a).hex() for a in stats] if code >= 0 else None)
cont = _module("twospeed.analysis.continuation", "twospeed.continuation")
ContinuationSettings, ShootingError = cont.ContinuationSettings, cont.ShootingError
TransmissionProblem, solve_orbit = cont.TransmissionProblem, cont.solve_orbit
orbits = []
for o in args["orbits"]:
    try:
        pt = solve_orbit(TransmissionProblem(p, settings=settings, multiple=o["multiple"]), np.array(o["y0"]),
                         o["omega_h"], settings=ContinuationSettings(newton_tol=args["newton_tol"]))
    except ShootingError:
        orbits.append(None)
        continue
    orbits.append({"y": pt.y.tolist(), "metrics": pt.metrics, "smooth": bool(pt.smooth),
                   "residual": float(pt.residual)})
windows = []
for case in args["fmu_cases"]:
    q = p.replace(**case["changes"])
    vq = pack(q)
    x = static_state(q)
    x[6:] = D.rigid_speeds(vq, case["omega_h"] * q.derived.omega_n_rad_s / q.teeth_1)
    step, window = fmu_stepper(vq, np.array([case["torque_drive_Nm"], case["torque_load_Nm"]]))
    run = []
    for _ in range(case["calls"]):
        code = step(x, case["h_s"], case["steps_per_call"])
        slots = {name: next(getattr(D, s) for s in names if hasattr(D, s)) for name, names in case["outputs"].items()}
        run.append({"code": code, "window": {name: float(window[slot]).hex() for name, slot in slots.items()}})
    windows.append(run)
print(json.dumps({"library": twospeed.__file__, "rows": rows, "points": points, "statistics": statistics,
                  "orbits": orbits, "fmu": windows}))
"""


def run_library(library_root: Path, request: dict, numba_cache: Path | None) -> dict:
    """Sweep rows and point rows of the library at library_root, from a fresh interpreter."""
    env = dict(os.environ, PYTHONPATH=str(library_root))
    if numba_cache is not None:
        env["NUMBA_CACHE_DIR"] = str(numba_cache)
    out = subprocess.run([sys.executable, "-c", SHIM + RUNNER], input=json.dumps(request), cwd=library_root, env=env,
                         capture_output=True, text=True, check=False)
    if out.returncode != 0:
        raise RuntimeError(f"the run of {library_root} failed:\n{out.stderr}")
    result = json.loads(out.stdout.strip().splitlines()[-1])
    expected = (library_root / "twospeed" / "__init__.py").resolve()
    if Path(result["library"]).resolve() != expected:
        raise RuntimeError(f"the subprocess imported {result['library']}, not {expected}")
    return result


def relative_difference(a: float, b: float) -> float:
    """|a - b| / max(|a|, |b|), 0 when both are 0 (inf when one is not finite and they differ)."""
    if a == b:
        return 0.0
    if not (math.isfinite(a) and math.isfinite(b)):
        return math.inf
    return abs(a - b) / max(abs(a), abs(b))


def largest_difference(r1: dict | None, r2: dict | None) -> tuple[float, str]:
    """The largest relative metric difference between two rows and its metric (inf if a run blew up)."""
    if r1 is None or r2 is None:
        return (0.0, "") if r1 is r2 else (math.inf, "blow-up")
    worst, name = 0.0, ""
    for key, a in r1.items():
        if key in NOT_METRICS or not isinstance(a, float):
            continue
        d = relative_difference(a, float(r2[key]))
        if d > worst:
            worst, name = d, key
    return worst, name


def classify(settings: SweepSettings, direction: str) -> list[dict]:
    """This checkout's sweep, in process: per point its start state, return mismatch and settled orbit."""
    p = Parameters()
    grid = StepGrid(p, settings)
    problem = TransmissionProblem(p, settings=settings)
    settler = Settler(grid, ONE_LOOK)
    sigma = problem.scale()

    def hook(point: SweepPoint) -> dict:
        start = {"omega_h": point.omega_h, "n": point.speed.n, "state": point.carry.state.tolist(),
                 "period_index": point.carry.period_index, "transient_periods": point.transient_periods,
                 "record_periods": point.record_periods}
        row = point.record()
        ahead = Carry(point.carry.state.copy(), point.carry.period_index)
        point.speed.to_common_boundary(ahead)
        y0 = to_reduced(ahead.state, grid.vector)
        key = problem.grid_key(point.omega_h)
        y, done, mismatch = y0, 0, math.inf
        for k in RETURN_MULTIPLES:
            while done < k:
                y = problem.evaluate(y, point.omega_h, key, False)[0]
                done += 1
            mismatch = min(mismatch, float(np.max(np.abs(y - y0) / sigma)))
        settled = settler.settle(point.omega_h, point.carry)
        periodic = settled["settled_method"] in PERIODIC_METHODS
        orbit = ({"omega_h": point.omega_h, "multiple": int(settled["settled_period_multiple"]), "y0": y0.tolist()}
                 if periodic else None)
        if point.index % PROGRESS_EVERY == 0:
            print(f"  {direction} sweep, point {point.index}: omega_h = {point.omega_h:g}", file=sys.stderr, flush=True)
        return {"direction": direction, "row": row, "start": start, "return_mismatch": mismatch, "orbit": orbit,
                "periodic": periodic}

    return list(sweep_loop(grid, settings.grid(direction), hook))


def fmu_cases() -> list[dict]:
    """The requests of comparison 4 (FMU_CASES), with the internal step of docs/model.md at the start speed."""
    from twospeed.core.step_rule import step_size_s
    from twospeed.model.eigen import highest_frequency_rad_s

    cases = []
    for changes, torque_drive, load_fraction, omega_h, calls in FMU_CASES.values():
        p = Parameters().replace(**changes)
        omega_m1 = omega_h * p.derived.omega_n_rad_s
        n = math.ceil(2.0 * math.pi / omega_m1 / step_size_s(omega_m1, highest_frequency_rad_s(p)) * (1 - 1e-12))
        cases.append({"changes": changes, "omega_h": omega_h, "torque_drive_Nm": torque_drive,
                      "torque_load_Nm": load_fraction * p.derived.torque_load_Nm, "h_s": 2.0 * math.pi / (n * omega_m1),
                      "steps_per_call": n, "calls": calls, "outputs": FMU_OUTPUTS})
    return cases


def fmu_agreement(run_new: list, run_old: list) -> tuple[int, int, tuple[float, str]]:
    """(outputs bit-identical, outputs compared, (largest relative difference, its output)) of one run of
    comparison 4."""
    identical = total = 0
    worst = (0.0, "")
    for step_new, step_old in zip(run_new, run_old, strict=True):
        if step_new["code"] != step_old["code"]:
            return identical, total, (math.inf, "blow-up")
        for name, a in step_new["window"].items():
            total += 1
            identical += a == step_old["window"][name]
            d = relative_difference(float.fromhex(a), float.fromhex(step_old["window"][name]))
            worst = max(worst, (d, name))
    return identical, total, worst


def perturbed(start: dict) -> dict:
    return dict(start, state=[x * (1.0 + PERTURBATION) for x in start["state"]])


def summary(label: str, members: list[dict], column: str) -> str:
    if not members:
        return f"{label}: 0 points"
    worst = max(members, key=lambda t: t[column])
    return (f"{label}: {len(members)} points, largest difference {worst[column]:.2e} "
            f"({worst[column + '_metric'] or '-'} at omega_h = {worst['omega_h']:g})")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--against", default="414d090", help="the commit to compare with (default: %(default)s)")
    ap.add_argument("--omega-h-start", type=float, default=SweepSettings.omega_h_start)
    ap.add_argument("--omega-h-stop", type=float, default=SweepSettings.omega_h_stop)
    ap.add_argument("--omega-h-step", type=float, default=SweepSettings.omega_h_step,
                    help="a coarser step (e.g. 0.05) for a reduced grid; its points carry larger transients")
    ap.add_argument("--directions", nargs="+", default=["up", "down"], choices=["up", "down"])
    ap.add_argument("--orbits-every", type=int, default=1, metavar="N",
                    help="solve the orbits (comparison 3) at every N-th point of a sweep only (default: every one)")
    ap.add_argument("--csv", type=Path, help="write the per-point table here")
    args = ap.parse_args(argv)
    grid_settings = {"omega_h_start": args.omega_h_start, "omega_h_stop": args.omega_h_stop,
                     "omega_h_step": args.omega_h_step}
    settings = SweepSettings(**grid_settings)
    sigma = TransmissionProblem(Parameters(), settings=settings).scale()
    t0 = time.perf_counter()
    if args.orbits_every < 1:
        ap.error(f"--orbits-every = {args.orbits_every} is out of range; allowed: >= 1")
    points = []
    for direction in args.directions:
        swept = classify(settings, direction)
        for j, pt in enumerate(swept):
            if j % args.orbits_every:
                pt["orbit"] = None
        points += swept
    t_classify = time.perf_counter() - t0
    request = {"settings": grid_settings, "directions": args.directions, "newton_tol": NEWTON_TOL,
               "starts": [pt["start"] for pt in points], "orbits": [pt["orbit"] for pt in points if pt["orbit"]],
               "fmu_cases": fmu_cases()}
    new = run_library(REPO, request, None)
    shaken = run_library(REPO, dict(request, directions=[], orbits=[], fmu_cases=[],
                                    starts=[perturbed(s) for s in request["starts"]]), None)
    t_new = time.perf_counter() - t0 - t_classify
    # a terminated run still removes its worktree (the finally below); SIGTERM would skip it
    signal.signal(signal.SIGTERM, lambda signum, frame: sys.exit(f"terminated by signal {signum}"))
    with tempfile.TemporaryDirectory(prefix="twospeed-compare-") as tmp:
        tree = Path(tmp) / "tree"
        subprocess.run(["git", "-C", str(REPO), "worktree", "add", "--detach", "-q", str(tree), args.against],
                       check=True)
        try:
            commit = subprocess.run(["git", "-C", str(tree), "rev-parse", "--short", "HEAD"], check=True,
                                    capture_output=True, text=True).stdout.strip()
            old = run_library(tree, request, Path(tmp) / "numba_cache")
        finally:
            subprocess.run(["git", "-C", str(REPO), "worktree", "remove", "--force", str(tree)], check=True)
    t_old = time.perf_counter() - t0 - t_classify - t_new
    here = subprocess.run(["git", "-C", str(REPO), "describe", "--always", "--dirty"], check=True,
                          capture_output=True, text=True).stdout.strip()
    print(f"this checkout {here} against {commit}; omega_h {args.omega_h_start} .. {args.omega_h_stop} "
          f"step {args.omega_h_step}; classification {t_classify:.0f} s, this build {t_new:.0f} s, "
          f"the other {t_old:.0f} s (worktree, compile, runs)")
    print("periodic: repeating or a stable orbit near the end state (twospeed.analysis.settled, one look); "
          f"insensitive: metrics move <= {INSENSITIVE:g} "
          f"under a {PERTURBATION:g} relative start perturbation; orbits by Newton to {NEWTON_TOL:g}")
    table = []
    rows_new = [r for d in args.directions for r in new["rows"][d]]
    rows_old = [r for d in args.directions for r in old["rows"][d]]
    orbit_new = iter(new["orbits"])
    orbit_old = iter(old["orbits"])
    for i, pt in enumerate(points):
        if largest_difference(pt["row"], rows_new[i])[0] or largest_difference(pt["row"], new["points"][i])[0]:
            raise RuntimeError(f"the runs of this checkout differ at omega_h = {rows_new[i]['omega_h']}")
        sensitivity, _ = largest_difference(new["points"][i], shaken["points"][i])
        entry = {"direction": pt["direction"], "omega_h": pt["start"]["omega_h"],
                 "return_mismatch": pt["return_mismatch"],
                 "sensitivity": sensitivity, "periodic": pt["periodic"]}
        entry["sweep_difference"], entry["sweep_difference_metric"] = largest_difference(rows_new[i], rows_old[i])
        entry["point_difference"], entry["point_difference_metric"] = largest_difference(new["points"][i],
                                                                                         old["points"][i])
        entry["statistics_identical"] = new["statistics"][i] == old["statistics"][i]
        entry["orbit_multiple"] = pt["orbit"]["multiple"] if pt["orbit"] else 0
        entry["orbit_difference"], entry["orbit_difference_metric"], entry["orbit_state_difference"] = (
            math.nan, "not solved" if pt["periodic"] else "", math.nan)
        if pt["orbit"]:
            a, b = next(orbit_new), next(orbit_old)
            if a is None or b is None or not (a["smooth"] and b["smooth"]):
                entry["orbit_difference_metric"] = "no smooth orbit in " + ("both builds" if a is b else
                                                                            "one build")
            else:
                entry["orbit_difference"], entry["orbit_difference_metric"] = largest_difference(a["metrics"],
                                                                                                 b["metrics"])
                entry["orbit_state_difference"] = float(np.max(np.abs(np.subtract(a["y"], b["y"])) / sigma))
        table.append(entry)
    failed = False
    for direction in args.directions:
        rows = [t for t in table if t["direction"] == direction]
        periodic = [t for t in rows if t["periodic"]]
        requested = [t for t in periodic if t["orbit_difference_metric"] != "not solved"]
        solved = [t for t in requested if math.isfinite(t["orbit_difference"])]
        insensitive = [t for t in rows if t["sensitivity"] <= INSENSITIVE]
        first = next((t for t in rows if t["sweep_difference"] > AGREEMENT), None)
        print(f"{direction}: {len(rows)} points, {len(periodic)} periodic, {len(insensitive)} insensitive; "
              f"smallest return mismatch {min(t['return_mismatch'] for t in rows):.1e}")
        print("  1. sweeps, " + summary("all points", rows, "sweep_difference"))
        print("  1. sweeps, " + summary("periodic points", periodic, "sweep_difference"))
        print("  1. sweeps, " + summary("non-periodic points", [t for t in rows if not t["periodic"]],
                                        "sweep_difference"))
        print(f"  1. sweeps, first point differing by more than {AGREEMENT:g}: " + (
            "none" if first is None else f"omega_h = {first['omega_h']:g}, sensitivity {first['sensitivity']:.1e}; "
            f"the {rows.index(first)} points before it agree to "
            f"{max((t['sweep_difference'] for t in rows[:rows.index(first)]), default=0):.1e}"))
        print("  2. common starts, " + summary("insensitive points", insensitive, "point_difference"))
        print(f"  2. common starts, bit for bit: the kernel's statistics at "
              f"{sum(t['statistics_identical'] for t in insensitive)} of {len(insensitive)} insensitive points "
              f"({sum(t['statistics_identical'] for t in rows)} of all {len(rows)}), the metrics at "
              f"{sum(t['point_difference'] == 0.0 for t in insensitive)} of {len(insensitive)} "
              f"({sum(t['point_difference'] == 0.0 for t in rows)} of {len(rows)})")
        print("  2. common starts, " + summary("sensitive points", [t for t in rows if t["sensitivity"] > INSENSITIVE],
                                               "point_difference"))
        print("  2. common starts, " + summary("periodic points", periodic, "point_difference"))
        print("  2. common starts, " + summary("non-periodic points", [t for t in rows if not t["periodic"]],
                                               "point_difference"))
        print("  3. orbits, " + summary("periodic points", solved, "orbit_difference")
              + (f"; states differ by {max(t['orbit_state_difference'] for t in solved):.1e} scaled" if solved else "")
              + f"; {len(requested) - len(solved)} of the {len(requested)} solved without a smooth orbit in a build")
        for members, column in ((solved, "orbit_difference"), (insensitive, "point_difference")):
            if any(t[column] > AGREEMENT for t in members):
                failed = True
    print("4. the FMU's communication step, outputs of every step:")
    for label, run_new, run_old in zip(FMU_CASES, new["fmu"], old["fmu"], strict=True):
        identical, total, worst = fmu_agreement(run_new, run_old)
        print(f"  {label}, {FMU_CASES[label][-1]} steps: {identical} of {total} outputs bit-identical, largest "
              f"difference {worst[0]:.2e} ({worst[1] or '-'})")
        failed = failed or worst[0] > AGREEMENT
    if args.csv is not None:
        with args.csv.open("w", newline="") as fh:
            writer = csv.DictWriter(fh, fieldnames=list(table[0]))
            writer.writeheader()
            writer.writerows(table)
    print(("FAIL" if failed else "PASS") + f": periodic orbits, insensitive points and FMU outputs agree to "
          f"{AGREEMENT:g}")
    return 1 if failed else 0


if __name__ == "__main__":
    raise SystemExit(main())
