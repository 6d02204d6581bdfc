"""The twospeed command: a helicopter two-speed transmission model, one subcommand per task.

The subcommands are thin adapters over the library: params, eigen, sweep, study,
run, continue and attractors ('twospeed COMMAND --help' describes each). Bad input exits
with code 2 and a one-line message naming the option or parameter, its value
and what is allowed.
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import threading
import time
from pathlib import Path
from typing import Any

from .cosim.fmu_build import add_build_options
from .model.parameters import FIELD_NAMES, Parameters, load_toml, parameter_field

__all__ = ["main"]


#: Gear modules ``--module`` accepts (mm): the library's range of module_m, in mm.
MODULE_RANGE_MM = tuple(1e3 * x for x in (Parameters.field_info()["module_m"].minimum,
                                          Parameters.field_info()["module_m"].maximum))
#: The README's way to build the FMUs, named in hints.
BUILD_FMU_COMMAND = "twospeed fmu build"
#: Where 'twospeed attractors' writes by default, and where 'continue' looks for its danger band.
DEFAULT_ATLAS_DIR = "results/attractors"


class CliError(Exception):
    """Bad command-line input: printed as one line, exit code 2."""


def _coerce(name: str, text: str) -> Any:
    f = parameter_field(name)
    kind = str(f.type)
    if name == "clutch_law":
        return text
    if "int" in kind and "float" not in kind:
        try:
            return int(text)
        except ValueError:
            raise CliError(f"{name} = {text!r} is not an integer (a tooth count)") from None
    if text.lower() == "none" and "None" in kind:
        return None
    try:
        return float(text)
    except ValueError:
        raise CliError(f"{name} = {text!r} is not a number") from None


def _parse_assignment(text: str) -> tuple[str, str]:
    if "=" not in text:
        raise CliError(f"expected NAME=VALUE, got {text!r}")
    name, value = text.split("=", 1)
    name = name.strip()
    if name not in FIELD_NAMES:
        raise CliError(f"unknown parameter {name!r}; allowed: {', '.join(FIELD_NAMES)}")
    return name, value.strip()


def _load_params_file(path: str) -> Parameters:
    import tomllib

    try:
        return load_toml(path)
    except FileNotFoundError:
        raise CliError(f"--params = {path!r}: no such file") from None
    except OSError as exc:
        raise CliError(f"--params = {path!r}: cannot read it ({exc.strerror})") from None
    except tomllib.TOMLDecodeError as exc:
        raise CliError(f"--params = {path!r}: not valid TOML ({exc})") from None


def _parameters(args: argparse.Namespace) -> Parameters:
    p = _load_params_file(args.params) if args.params else Parameters()
    changes: dict[str, Any] = {}
    if args.module is not None:
        changes["module_m"] = args.module * 1e-3
    for item in args.set or []:
        name, value = _parse_assignment(item)
        changes[name] = _coerce(name, value)
    return p.replace(**changes) if changes else p


def _settings(args: argparse.Namespace):
    from .analysis.protocol import SweepSettings

    kw: dict[str, Any] = {}
    if args.omega_h:
        kw.update(omega_h_start=args.omega_h[0], omega_h_stop=args.omega_h[1], omega_h_step=args.omega_h[2])
    if args.step_refinement != 1:
        kw["step_refinement"] = args.step_refinement
    return SweepSettings(**kw)


def _add_model_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--params", metavar="FILE.toml",
                        help="parameter set to start from, as written by 'twospeed params --save' "
                             "(default: the standard set of docs/model.md)")
    parser.add_argument("--module", type=float, metavar="MM",
                        help=f"gear module of all four gears in mm, {MODULE_RANGE_MM[0]:g} to {MODULE_RANGE_MM[1]:g}")
    parser.add_argument("--set", action="append", metavar="NAME=VALUE",
                        help="override one parameter in SI units, e.g. --set backlash_half_1_m=2e-5 (repeatable; "
                             "'twospeed params' lists the names)")


def _add_sweep_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--direction", choices=("up", "down", "both"), default="both",
                        help="sweep omega_h upward, downward or both, each from the static state (default both)")
    parser.add_argument("--fresh", action="store_true", help="start every point from the static state")
    parser.add_argument("--settled", action="store_true",
                        help="also give every point's metrics on the settled response (settled_* columns: the "
                             "periodic orbit by Newton, or band statistics of a non-periodic one)")
    parser.add_argument("--omega-h", type=float, nargs=3, metavar=("START", "STOP", "STEP"),
                        help="omega_h grid (default 0.1 2.5 0.01)")
    parser.add_argument("--step-refinement", type=int, default=1, metavar="K",
                        help="multiply the RK4 steps per mesh period by K (convergence checks)")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def _add_out_option(parser: argparse.ArgumentParser, default: str | None, what: str) -> None:
    shown = default or "results/<name>"
    parser.add_argument("--out", default=default, metavar="DIR", help=f"output folder for {what} (default {shown})")


def _cmd_params(args: argparse.Namespace) -> int:
    p = _parameters(args)
    width = max(len(k) for k in FIELD_NAMES)
    print("primary inputs (SI units)")
    for k, v in p.to_dict().items():
        print(f"  {k:<{width}}  {v}")
    print("derived")
    rows = p.derived.table()
    width = max(len(r[0]) for r in rows)
    for name, value, unit in rows:
        print(f"  {name:<{width}}  {value}  [{unit}]")
    if args.save:
        from .model.parameters import save_toml

        save_toml(p, args.save)
        print(f"wrote {args.save}")
    return 0


def _cmd_eigen(args: argparse.Namespace) -> int:
    from .model.eigen import ELEMENTS, modes

    m = modes(_parameters(args))
    print(f"omega_n = {m.omega_n_rad_s:.6g} rad/s; elastic modes (rigid-body mode at 0 omitted)")
    print(f"{'mode':>4} {'omega rad/s':>12} {'f Hz':>10} {'w/omega_n':>9} {'zeta':>8}  dominant  "
          + " ".join(f"{e:>7}" for e in ELEMENTS))
    for i, mode in enumerate(m.modes, start=1):
        energies = " ".join(f"{mode.strain_energy_fraction[e]:7.3f}" for e in ELEMENTS)
        print(f"{i:>4} {mode.omega_rad_s:12.6g} {mode.frequency_hz:10.5g} {mode.omega_rad_s / m.omega_n_rad_s:9.4f} "
              f"{mode.damping_ratio:8.4f}  {mode.dominant_element:<8}  {energies}")
    return 0


def _directions(args: argparse.Namespace) -> tuple[str, ...]:
    return ("up", "down") if args.direction == "both" else (args.direction,)


def _cmd_sweep(args: argparse.Namespace) -> int:
    from .analysis.point_runner import IntegrationError
    from .analysis.sweep import sweep

    p = _parameters(args)
    settings = _settings(args)
    out = Path(args.out)
    curves = []
    for direction in _directions(args):
        csv_path = out / f"sweep_{direction}.csv"
        try:
            result = sweep(p, direction, settings=settings, fresh=args.fresh, csv_path=csv_path,
                           progress=not args.quiet, settled=args.settled)
        except IntegrationError as exc:
            print(f"twospeed: error: {exc} (finished points kept in {csv_path})", file=sys.stderr)
            return 1
        print(f"{direction}: {len(result.rows)} points in {result.wall_time_s:.2f} s -> {csv_path}")
        curves.append(("sweep", direction, result))
    if not args.no_plots:
        _plot_curves(curves, out, "sweep", p)
    return 0


def _plot_curves(curves, out: Path, name: str, p: Parameters) -> None:
    from . import plotting

    heading = f"Frequency sweeps, {plotting.parameter_set_text([p])}"
    for metric in plotting.METRIC_LABELS:
        label = plotting.RELATIVE_LABELS.get(metric, plotting.METRIC_LABELS[metric])
        fig = plotting.plot_sweeps(curves, metric, title=f"{heading}\n{label}", variants={name: p})
        plotting.save(fig, out / f"{name}_{metric}.png")
    plotting.save(plotting.plot_campbell(p), out / "campbell.png")
    print(f"figures in {out}/")


def _study_variants(spec: str, base: Parameters) -> tuple[str, str, dict[str, Parameters]]:
    """(file name, title, variants) of a study given as module | clutch-stiffness | PARAM=V1,V2,..."""
    from .analysis.sweep import clutch_stiffness_variants, module_variants

    if spec == "module":
        return "module_study", "Module study", module_variants(base)
    if spec == "clutch-stiffness":
        return "clutch_stiffness_study", "Clutch-stiffness study", clutch_stiffness_variants(base)
    name, values = _parse_assignment(spec)
    items = [v for v in values.split(",") if v.strip()]
    if not items:
        raise CliError(f"study {spec!r}: give at least one value, e.g. {name}=V1,V2")
    variants = {f"{name} = {v}": base.replace(**{name: _coerce(name, v)}) for v in items}
    return f"{name}_study", f"Study of {name}", variants


def _cmd_study(args: argparse.Namespace) -> int:
    from . import plotting
    from .analysis.results import file_stem
    from .analysis.sweep import study

    base = _parameters(args)
    name, title, variants = _study_variants(args.which, base)
    result = study(variants, name=name, directions=_directions(args), settings=_settings(args), fresh=args.fresh,
                   settled=args.settled, workers=args.workers, progress=not args.quiet)
    out = Path(args.out)
    csv_path = result.to_csv(out / f"{name}.csv")
    for label, direction, res in result.ordered():
        res.to_csv(out / "sweeps" / f"{file_stem(label)}_{direction}.csv")
    print(f"{len(result.results)} sweeps in {result.wall_time_s:.2f} s -> {csv_path}")
    for key, error in result.errors.items():
        print(f"twospeed: warning: {key[0]} {key[1]} stopped early: {error}", file=sys.stderr)
    if not args.no_plots:
        paths = plotting.plot_study(result, out, title=title)
        plotting.save(plotting.plot_campbell(base), out / "campbell.png")
        print(f"{len(paths) + 1} figures in {out}/")
    return 1 if result.errors else 0


def _cmd_run(args: argparse.Namespace) -> int:
    from .cosim.runner import run_scenario

    out = args.out or f"results/{Path(args.scenario).stem}"
    report = run_scenario(args.scenario, out, scheduler=args.scheduler, workers=args.workers,
                          progress=not args.quiet, transmission_fmu=args.fmu)
    for name, path in report.tables.items():
        print(f"{name}: {path}")
    print(f"{len(report.figures)} figures, sidecar {Path(out) / 'run.json'}, {report.wall_time_s:.1f} s")
    for label, error in report.failures.items():
        print(f"twospeed: error: variant {label!r} failed: {error.splitlines()[0]}", file=sys.stderr)
    return 1 if report.failures else 0


#: A wait shorter than this (s) shows no status line: errors found at once stay one-line messages.
STATUS_DELAY_S = 2.0
#: Refresh period (s) of the status line on a terminal, and written to a log file or pipe (one line each time).
STATUS_PERIOD_S = {"terminal": 1.0, "file": 60.0}


@contextlib.contextmanager
def _elapsed(label: str, enabled: bool):
    """A status line for a wait of unknown length: the label and the time elapsed, refreshed each second,
    shown once the wait has lasted STATUS_DELAY_S."""
    if not enabled:
        yield
        return
    from tqdm import tqdm

    stop = threading.Event()
    bars = []
    start = time.time()

    def tick() -> None:
        if stop.wait(STATUS_DELAY_S):
            return
        def text() -> str:
            return f"{label}: {tqdm.format_interval(time.time() - start)} elapsed"

        bars.append(tqdm(total=None, desc=text(), bar_format="{desc}"))
        period = STATUS_PERIOD_S["terminal" if sys.stderr.isatty() else "file"]
        while not stop.wait(period):
            bars[0].set_description_str(text())

    ticker = threading.Thread(target=tick, daemon=True)
    ticker.start()
    try:
        yield
    finally:
        stop.set()
        ticker.join()
        for bar in bars:
            bar.close()


def _cmd_fmu_build(args: argparse.Namespace) -> int:
    from .cosim.fmu_build import build_fmus, missing_build_tools

    missing = missing_build_tools(stock_library=args.stock_library)
    if missing:
        raise CliError("; ".join(missing))
    problems = build_fmus(args.out, fmi=args.fmi, stock_library=args.stock_library,
                          print_variables=args.variables_table)
    return 1 if problems else 0


def _cmd_fmu_configure(args: argparse.Namespace) -> int:
    from .cosim.fmu_environment import configure_fmu, read_record

    record = read_record(configure_fmu(args.fmu, args.python))
    print(f"{args.fmu}: Python {record['version'][0]} at {record['executable'][0]} "
          f"({len(record.get('path', []))} search-path entries; requires {', '.join(record.get('requires', []))})")
    return 0


def _danger_band_lines(atlas: str | None, p: Parameters, start: float, stop: float) -> list[str]:
    """The danger band of the atlas in ``atlas`` (default DEFAULT_ATLAS_DIR) over the continued range."""
    from .analysis.attractors import danger_band_lines

    try:
        return danger_band_lines(Path(atlas or DEFAULT_ATLAS_DIR), p.to_dict(), start, stop,
                                 required=atlas is not None)
    except ValueError as exc:
        raise CliError(f"--atlas {atlas}: {exc}") from None


def _cmd_continue(args: argparse.Namespace) -> int:
    from . import plotting
    from .analysis.continuation import ContinuationSettings, ShootingError
    from .analysis.continuation.results import bifurcations_path
    from .analysis.frequency_response import continue_response
    from .analysis.protocol import SweepSettings
    from .analysis.sweep import sweep

    p = _parameters(args)
    start, stop, step = args.omega_h if args.omega_h else (0.1, 2.5, 0.01)
    grid = SweepSettings(omega_h_start=start, omega_h_stop=stop, omega_h_step=step,
                         step_refinement=args.step_refinement)
    out = Path(args.out)
    band_lines = _danger_band_lines(args.atlas, p, start, stop)  # a bad --atlas fails before the continuation
    seeds = [what for what, off in (("up and down sweeps", args.no_seeds),
                                    ("the coexisting-attractor search", args.no_attractors)) if not off]
    stage = f"continuation over omega_h {start:g}-{stop:g}" + (f" (branches, then seeds from {' and '.join(seeds)})"
                                                                if seeds else "")
    try:
        with _elapsed(stage, not args.quiet):
            settings = ContinuationSettings(locate_events=not args.smooth, switch_branches=not args.smooth)
            result = continue_response(p, omega_h_start=start, omega_h_stop=stop, grid=grid, settings=settings,
                                       seed_from_sweeps=not args.no_seeds, segments_per_period=args.segments,
                                       seed_from_attractors=not args.no_attractors)
    except ShootingError as exc:
        print(f"twospeed: error: {exc}", file=sys.stderr)
        return 1
    csv_path = result.to_csv(out / "continuation.csv")
    print(f"continuation over omega_h {start:g}-{stop:g} in {result.wall_time_s:.2f} s -> {csv_path}")
    every = f"every bifurcation (omega_h, kind, multiplier, event, metrics): {bifurcations_path(csv_path)}"
    print("\n".join(f"  {line}" for line in [*result.summary(), every, *band_lines]))
    if not args.no_plots:
        sweeps = [sweep(p, d, settings=grid, progress=not args.quiet) for d in ("up", "down")]  # drawn as dots
        heading = f"Periodic orbits, {plotting.parameter_set_text([p])}"
        for metric in plotting.METRIC_LABELS:
            title = f"{heading}: {plotting.METRIC_LABELS[metric]}\nsolid stable, dashed unstable, dots: sweeps"
            plotting.save(plotting.plot_response(result, metric, sweeps=sweeps, title=title),
                          out / f"continuation_{metric}.png")
        title = f"Stability of the periodic orbits, {plotting.parameter_set_text([p])}: stable while the largest " \
                f"multiplier is below 1"
        plotting.save(plotting.plot_multipliers(result, title=title), out / "continuation_multipliers.png")
        print(f"figures in {out}/")
    return 0


def _cmd_attractors(args: argparse.Namespace) -> int:
    from . import plotting
    from .analysis.atlas import attractor_atlas, omega_h_grid
    from .analysis.attractors import AttractorSettings
    from .analysis.protocol import SweepSettings
    from .plotting import atlas as atlas_figures

    p = _parameters(args)
    start, stop, step = args.omega_h if args.omega_h else (0.1, 2.5, 0.01)
    try:
        points = omega_h_grid(start, stop, step)
    except ValueError as exc:
        raise CliError(f"--omega-h {start:g} {stop:g} {step:g}: {exc}") from None
    if args.states < 1:
        raise CliError(f"--states = {args.states} is out of range; allowed: >= 1")
    if not 0.0 <= args.threshold < 1.0:
        raise CliError(f"--threshold = {args.threshold:g} is out of range; allowed: 0 <= T < 1")
    chosen = {"seed": args.seed} if args.seed is not None else {}
    settings = AttractorSettings(states=args.states, basin_threshold=args.threshold, **chosen)
    grid = SweepSettings(step_refinement=args.step_refinement)
    out = Path(args.out)
    if args.plane:
        return _attractor_plane(args, p, points, settings, grid, out)
    result = attractor_atlas(p, points, settings=settings, grid=grid, workers=args.workers or 1,
                             scheduler=args.scheduler, checkpoint=out, sweeps=not args.no_sweeps,
                             continuation=not args.no_continuation, progress=not args.quiet)
    paths = result.write(out)
    kinds = ", ".join(f"{n} {k}" for k, n in result.table["kind"].value_counts().items())
    print(f"{len(points)} points, {len(result.table)} attractor rows ({kinds}), {len(result.families)} families "
          f"in {result.metadata['wall_time_s']:.1f} s -> {paths['attractors']}")
    print("\n".join(f"  {band.describe()}" for band in result.bands)
          or "  no danger band: no attainable attractor clearly above the main branch")
    if not args.no_plots:
        heading = f"Attractor atlas, {plotting.parameter_set_text([p])}, {settings.states} box states per point"
        for metric in ("kv1", "kv2", "odte1_um", "odte2_um", "osc_windup_mrad"):
            title = f"{heading}\n{plotting.METRIC_LABELS[metric]}; marker area: basin fraction"
            plotting.save(atlas_figures.plot_atlas(result, metric, title=title), out / f"attractors_{metric}.png")
        plotting.save(atlas_figures.plot_design_chart(result), out / "design_chart.png")
        print(f"figures in {out}/")
    return 0


def _attractor_plane(args: argparse.Namespace, p: Parameters, points, settings, grid, out: Path) -> int:
    from . import plotting
    from .analysis.atlas import attractor_plane
    from .plotting import atlas as atlas_figures

    name, text = _parse_assignment(args.plane)
    values = [_coerce(name, v) for v in text.split(",") if v.strip()]
    if not values:
        raise CliError(f"--plane {args.plane!r}: give at least one value, e.g. {name}=V1,V2")
    result = attractor_plane(p, name, values, points, settings=settings, grid=grid, workers=args.workers or 1,
                             scheduler=args.scheduler, checkpoint=out, sweeps=not args.no_sweeps,
                             progress=not args.quiet)
    paths = result.write(out)
    danger = result.chart[result.chart["danger"]]
    print(f"{len(values)} x {len(points)} points in {result.metadata['wall_time_s']:.1f} s -> {paths['attractors']}; "
          f"danger region: {len(danger)} points, worst Kv1 {result.chart['worst_kv1'].max():.3f}")
    if not args.no_plots:
        for metric in ("kv1", "kv2"):
            plotting.save(atlas_figures.plot_plane(result, metric), out / f"plane_{metric}.png")
        print(f"figures in {out}/")
    return 0


_EPILOG = """examples (from the README):
  twospeed sweep --module 4 --out results/sweep
  twospeed study module --workers 2
  twospeed run scenarios/module_study.toml --out results/module_study_fmu
  twospeed continue --omega-h 0.8 1.0 0.01

'twospeed COMMAND --help' describes the options of each command."""


class _CommandListFormatter(argparse.RawDescriptionHelpFormatter):
    """argparse measures subcommand names at their parent's indent, so a name longer than the option column
    ('attractors') would have its help wrapped onto the next line; this measures them at their own."""

    def add_argument(self, action: argparse.Action) -> None:
        super().add_argument(action)
        if isinstance(action, argparse._SubParsersAction):
            names = [len(name) for name in action.choices]
            self._action_max_length = max(self._action_max_length,
                                          max(names, default=0) + self._current_indent + 2 * self._indent_increment)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="twospeed", description=__doc__.split("\n\n")[0], epilog=_EPILOG,
                                     formatter_class=_CommandListFormatter)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = sub.add_parser("params", help="print the primary inputs and every derived value",
                       description="Print the primary inputs (SI units) and every derived value of a parameter set.")
    _add_model_options(p)
    p.add_argument("--save", metavar="FILE.toml", help="also write the parameter set as TOML (read by --params)")
    p.set_defaults(func=_cmd_params)

    p = sub.add_parser("eigen", help="linear natural frequencies, damping and dominant element of each mode",
                       description="Linear modes about the static state: natural frequency, modal damping ratio "
                                   "and the strain-energy share of each elastic element.")
    _add_model_options(p)
    p.set_defaults(func=_cmd_eigen)

    p = sub.add_parser("sweep", help="frequency sweeps of omega_h: DIR/sweep_up.csv, sweep_down.csv, JSON, PNG",
                       description="Phase-continuous frequency sweeps of omega_h (the procedure of docs/model.md); "
                                   "points are appended to the CSV as they finish.")
    _add_model_options(p)
    _add_sweep_options(p)
    _add_out_option(p, "results/sweep", "the tables and figures")
    p.set_defaults(func=_cmd_sweep)

    p = sub.add_parser("study", help="one sweep per variant: module | clutch-stiffness | PARAM=V1,V2,...",
                       description="Sweeps of several parameter variants in parallel worker processes.")
    p.add_argument("which", metavar="module|clutch-stiffness|PARAM=V1,V2,...",
                   help="module: the seed's modules 2-8 mm; clutch-stiffness: K_c x 0.1-10; PARAM=V1,V2,...: any "
                        "parameter of 'twospeed params' at the listed values (SI units)")
    _add_model_options(p)
    _add_sweep_options(p)
    p.add_argument("--workers", type=int, default=None, metavar="N", help="worker processes (default: all cores)")
    _add_out_option(p, None, "the study table, per-sweep tables and figures")
    p.set_defaults(func=_cmd_study)

    p = sub.add_parser("run", help="run a scenario file (sweep, runup, study, system) through the FMUs",
                       description="Run a scenario file through the FMUs (build them first with "
                                   f"{BUILD_FMU_COMMAND}); see scenarios/README.md.")
    p.add_argument("scenario", metavar="SCENARIO.toml", help="scenario file, e.g. scenarios/runup.toml")
    _add_out_option(p, None, "tables, figures and run.json")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS", help="Dask scheduler for study variants")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local worker processes for study variants (default: the scenario's [study] workers)")
    p.add_argument("--fmu", default=None, metavar="FMU",
                   help="run this transmission FMU instead of the scenario's, e.g. dist/TwoSpeedTransmission3.fmu "
                        "(the FMI 3.0 build); in a system it replaces every transmission FMU")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_run)

    p = sub.add_parser("continue", help="periodic-orbit continuation in omega_h: branches, stability, bifurcations",
                       description="Periodic orbits by multiple shooting, continued in omega_h: every branch, its "
                                   "Floquet stability and bifurcations -> DIR/continuation.csv, JSON, PNG.")
    _add_model_options(p)
    p.add_argument("--omega-h", type=float, nargs=3, metavar=("START", "STOP", "STEP"),
                   help="omega_h range, and the step of the seeding sweeps (default 0.1 2.5 0.01)")
    p.add_argument("--step-refinement", type=int, default=1, metavar="K",
                   help="multiply the RK4 steps per mesh period by K (convergence checks)")
    p.add_argument("--no-seeds", action="store_true", help="do not seed extra branches from up/down sweeps")
    p.add_argument("--no-attractors", action="store_true",
                   help="do not seed extra branches from the coexisting-attractor search (every 0.1 in omega_h)")
    p.add_argument("--segments", type=int, default=None, metavar="K",
                   help="shooting segments per excitation period, a divisor of its mesh periods (default: one "
                        "per mesh period, 16 for the standard set; 1 = single shooting)")
    p.add_argument("--smooth", action="store_true",
                   help="no switching events (grazing, clutch switching) and no branch switching at +1 crossings: "
                        "the continuation of a smooth map (0.68x the period-map evaluations on the standard range)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.add_argument("--atlas", metavar="DIR", help=f"print the danger band of 'twospeed attractors --out DIR' for these "
                                                   f"parameters (default: {DEFAULT_ATLAS_DIR} when it has one)")
    _add_out_option(p, "results/continuation", "the tables and figures")
    p.set_defaults(func=_cmd_continue)

    p = sub.add_parser("attractors", help="every attractor per omega_h: basins, families, design chart, danger band",
                       description="At each omega_h, settle an ensemble (rest, the sweeps' states, continued "
                                   "unstable orbits perturbed, N states sampled in the box) and classify each start "
                                   "-> DIR/attractors.csv, families.csv, design_chart.csv, danger_band.csv/json, "
                                   "JSON sidecar, PNG. Finished points are kept in DIR; rerun to resume.")
    _add_model_options(p)
    p.add_argument("--omega-h", type=float, nargs=3, metavar=("START", "STOP", "STEP"),
                   help="omega_h grid (default 0.1 2.5 0.01)")
    p.add_argument("--states", type=int, default=64, metavar="N",
                   help="starts sampled per omega_h in the box: mesh deflections within +-3 x 50 um of the static "
                        "state, rates within that x omega_n (default 64)")
    p.add_argument("--seed", type=int, default=None, metavar="S",
                   help="seed of the sampled states (default: the library's fixed seed; the same seed gives the "
                        "same CSV)")
    p.add_argument("--threshold", type=float, default=0.01, metavar="T",
                   help="design chart: smallest basin fraction that counts (default 0.01)")
    p.add_argument("--workers", type=int, default=None, metavar="N", help="worker processes (default 1)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS", help="run the points on this Dask scheduler")
    p.add_argument("--step-refinement", type=int, default=1, metavar="K",
                   help="multiply the RK4 steps per mesh period by K (convergence checks)")
    p.add_argument("--plane", metavar="NAME=V1,V2,...",
                   help="the atlas over omega_h x this parameter at the listed values (SI units; any real-valued "
                        "parameter of 'twospeed params'; no continuation starts) -> DIR/plane_*.csv, plane.json, "
                        "the map of the worst Kv1")
    p.add_argument("--no-sweeps", action="store_true", help="no starts from the up and down sweeps")
    p.add_argument("--no-continuation", action="store_true",
                   help="no starts beside the continuation's unstable orbits (and no continuation run)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    _add_out_option(p, DEFAULT_ATLAS_DIR, "the tables, figures and the resume file")
    p.set_defaults(func=_cmd_attractors)

    fmu = sub.add_parser("fmu", help="build the FMUs, or configure a built one").add_subparsers(
        dest="fmu_command", required=True, help="what to do")
    p = fmu.add_parser("build", help="build and validate the FMUs from the installed package (needs cmake and C/C++ "
                                     "compilers); exit code 1 if any FMU has a problem")
    add_build_options(p)
    p.set_defaults(func=_cmd_fmu_build)
    p = fmu.add_parser("configure", help="record the Python the FMU loads in hosts that are not Python processes "
                                         "(resources/python_environment.txt)")
    p.add_argument("fmu", metavar="FMU")
    p.add_argument("--python", required=True, metavar="PATH", help="interpreter with the FMU's dependencies "
                   "(pip install 'twospeed[fmu]'), a shared-libpython build of the FMU's Python version")
    p.set_defaults(func=_cmd_fmu_configure)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if getattr(args, "out", "") is None and args.command == "study":
        args.out = f"results/{args.which.split('=')[0].replace('-', '_')}_study"
    try:
        if getattr(args, "workers", None) is not None and args.workers < 1:
            raise CliError(f"--workers = {args.workers} is out of range; allowed: >= 1")
        if getattr(args, "step_refinement", 1) < 1:
            raise CliError(f"--step-refinement = {args.step_refinement} is out of range; allowed: >= 1")
        low, high = MODULE_RANGE_MM
        if getattr(args, "module", None) is not None and not low <= args.module <= high:
            raise CliError(f"--module = {args.module:g} is out of range; allowed: {low:g} to {high:g} (mm)")
        return args.func(args)
    except (CliError, ValueError, OSError) as exc:
        print(f"twospeed: error: {exc}", file=sys.stderr)
        return 2
