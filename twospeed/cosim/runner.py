"""Run a scenario file: sweeps and run-ups of the FMU, studies over a parameter grid, coupled systems.

``twospeed run scenarios/NAME.toml --out results/NAME`` writes CSV tables, a
JSON sidecar (scenario, parameters, versions, timings) and PNG plots. Study
variants run in parallel: long-lived local worker processes (forked, where
the platform can, from a parent that has loaded the FMU once, so they inherit
its imports and compiled kernels; each opens the FMU once and resets it per
job; a crashing FMU fails only the job it was running, and a new worker takes
its place) or, with a scheduler address, Dask distributed workers through the
same job function. The figures' imports load in a thread of the parent while
the jobs run. Every variant checkpoints its points as they finish; rerunning
the same command resumes.
"""

from __future__ import annotations

import json
import math
import multiprocessing
import os
import platform
import sys
import threading
import time
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..analysis.results import file_stem
from ..model.parameters import Parameters
from .report import RunReport
from .scenario import Scenario, load_scenario, with_transmission_fmu

__all__ = ["VariantJob", "run_variant", "run_scenario", "RunReport"]

#: Communication step (s) of the parent's warm-up run of the FMU before it forks the workers.
WARM_UP_STEP_S = 1e-4


@dataclass(frozen=True)
class VariantJob:
    """Everything a worker needs for one variant (picklable; no open handles)."""

    label: str
    kind: str  # "sweep" or "runup"
    params: dict[str, Any]
    settings: dict[str, Any]
    fmu_path: str
    unzip_dir: str
    out_dir: str

    @property
    def key(self) -> str:
        """The job's name: the variant, and its sweep direction when the variant's sweeps are split."""
        directions = self.settings.get("directions", [])
        return f"{self.label} {directions[0]}" if self.kind == "sweep" and len(directions) == 1 else self.label


def _sweep_points(settings: dict[str, Any], direction: str) -> np.ndarray:
    from ..analysis.protocol import SweepSettings

    grid = SweepSettings(omega_h_start=settings["omega_h_start"], omega_h_stop=settings["omega_h_stop"],
                         omega_h_step=settings["omega_h_step"]).grid(direction)  # type: ignore[arg-type]
    return grid


def run_variant(job: VariantJob, progress_file: str | None = None, *,
                on_progress: Callable[[float, float], None] | None = None, fmu: Any = None) -> dict[str, str]:
    """Run one variant in this process (a worker): returns {table name: CSV path}. Resumes from checkpoints.

    Progress goes to ``on_progress`` (omega_h and point index of a sweep, simulated time in s and omega_h of a
    run-up) or, without it, as JSON to ``progress_file`` for the parent process. ``fmu``: an open FmuInstance
    of the job's FMU to reuse (a long-lived worker's); the sweep and the run-up reset it first. Without one,
    an instance is opened and closed here.
    """
    from .driver import RUNUP_COLUMNS, SWEEP_COLUMNS, Checkpoint, runup, stepped_sweep
    from .fmu import FmuInstance

    if fmu is None:
        with FmuInstance(job.fmu_path, file_stem(job.label), unzip_dir=Path(job.unzip_dir)) as own:
            return run_variant(job, progress_file, on_progress=on_progress, fmu=own)
    p = Parameters(**job.params)
    out = Path(job.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    tables: dict[str, str] = {}
    if job.kind == "sweep":
        for direction in job.settings["directions"]:
            with Checkpoint(out, f"sweep_{direction}", SWEEP_COLUMNS) as cp:
                stepped_sweep(fmu, p, _sweep_points(job.settings, direction), job.settings, cp,
                              on_point=on_progress or _progress_writer(progress_file, f"{job.label} {direction}"))
            tables[f"sweep_{direction}"] = str(cp.csv)
    else:
        with Checkpoint(out, "runup", RUNUP_COLUMNS) as cp:
            runup(fmu, p, job.settings, cp, on_chunk=on_progress or _progress_writer(progress_file, job.label))
        tables["runup"] = str(cp.csv)
    return tables


#: Wall time (s) between two progress files of a worker: the parent polls twice a second.
PROGRESS_INTERVAL_S = 0.25


def _progress_writer(path: str | None, label: str):
    """A callback writing (label, value, index) as JSON to path, at most every PROGRESS_INTERVAL_S."""
    if path is None:
        return None
    written = [-math.inf]

    def write(value: float, index: float) -> None:
        now = time.monotonic()
        if now - written[0] >= PROGRESS_INTERVAL_S:
            Path(path).write_text(json.dumps({"label": label, "value": value, "index": index}))
            written[0] = now

    return write


def _progress_bar(job: VariantJob, enabled: bool):
    """A progress bar for a variant run in this process, and its ``on_progress`` callback: sweep points, or
    simulated seconds of a run-up (with the current omega_h)."""
    from tqdm import tqdm

    fmt = "{desc}: {n:.4g}/{total:.4g}{unit} [{elapsed} elapsed, {remaining} left]{postfix}"
    if job.kind == "sweep":
        total = sum(len(_sweep_points(job.settings, d)) for d in job.settings["directions"])
        bar = tqdm(total=total, desc=f"{job.label} sweep", unit=" points", disable=not enabled, bar_format=fmt)

        def update(omega_h: float, index: float) -> None:
            bar.update(1)
            bar.set_postfix_str(f"omega_h = {omega_h:.3f}")
    else:
        bar = tqdm(total=job.settings["duration_s"], desc=job.label, unit=" s simulated", disable=not enabled,
                   bar_format=fmt)

        def update(time_s: float, omega_h: float) -> None:
            bar.update(time_s - bar.n)
            bar.set_postfix_str(f"omega_h = {omega_h:.3f}")

    return bar, update


def _job_files(job: VariantJob) -> tuple[Path, Path]:
    """(log, progress) files of a job, in its output folder."""
    out = Path(job.out_dir)
    return out / "log.txt", out / "progress.json"


def _worker_main(conn: Any) -> None:
    """A long-lived local worker: opens each FMU once, runs the jobs it receives, answers (key, tables | None).

    Each job's output goes to its own log file. The FMU instance is reset per job, not
    re-created; a job that raises is reported as failed and the instance re-created. The
    process ends with os._exit (no FMU library unload hooks at interpreter teardown).
    """
    from .fmu import FmuInstance

    instances: dict[tuple[str, str], FmuInstance] = {}
    while True:
        job = conn.recv()
        if job is None:
            break
        log_file, progress_file = _job_files(job)
        Path(job.out_dir).mkdir(parents=True, exist_ok=True)
        (Path(job.out_dir) / "pid").write_text(str(os.getpid()))  # which process runs the job (for monitoring)
        with open(log_file, "a") as log:
            os.dup2(log.fileno(), 1)
            os.dup2(log.fileno(), 2)
            try:
                where = (job.fmu_path, job.unzip_dir)
                if where not in instances:
                    instances[where] = FmuInstance(job.fmu_path, "worker", unzip_dir=Path(job.unzip_dir))
                tables: dict[str, str] | None = run_variant(job, str(progress_file), fmu=instances[where])
            except Exception:
                traceback.print_exc()
                instances.pop((job.fmu_path, job.unzip_dir), None)  # not closed: it may be unusable
                tables = None
            sys.stdout.flush()
            sys.stderr.flush()
        conn.send((job.key, tables))
    os._exit(0)


def _warm_for_workers(job: VariantJob) -> None:
    """Load here what every worker needs (fmpy, the FMU's slave module, its compiled kernels): forked workers
    inherit it and start in milliseconds instead of importing and loading it each."""
    from .driver import start_values
    from .fmu import FmuInstance

    p = Parameters(**job.params)
    with FmuInstance(job.fmu_path, "warm-up", unzip_dir=Path(job.unzip_dir)) as fmu:
        fmu.initialize(start_values(p, p.derived.omega_n_rad_s / p.teeth_1))
        fmu.step(WARM_UP_STEP_S)


def _run_local(jobs: list[VariantJob], workers: int, progress: bool, *,
               after_start: Callable[[], Any] | None = None) -> tuple[dict[str, dict], dict[str, str]]:
    """Jobs on `workers` long-lived processes; a worker that dies fails its job only and is replaced.

    Workers are forked where the platform can (after :func:`_warm_for_workers`), else spawned.
    ``after_start`` runs once the first workers are up and returns a thread (or None) that must finish before
    another fork (a thread that imports: a fork while it holds an import lock would leave the child waiting on
    it); it is joined before this returns.
    """
    from multiprocessing.connection import wait

    from tqdm import tqdm

    fork = "fork" in multiprocessing.get_all_start_methods()
    if fork:
        try:
            _warm_for_workers(jobs[0])
        except Exception:  # noqa: BLE001 - the workers meet the same error and report it per job, with its log
            pass
    ctx = multiprocessing.get_context("fork" if fork else "spawn")
    pending = list(jobs)
    idle: list[tuple[Any, Any]] = []
    busy: dict[Any, tuple[Any, VariantJob]] = {}  # connection -> (process, job)
    results: dict[str, dict] = {}
    failures: dict[str, str] = {}
    bar = tqdm(total=len(jobs), desc="variants", disable=not progress, unit="variant")

    def start_worker() -> tuple[Any, Any]:
        parent, child = ctx.Pipe()
        proc = ctx.Process(target=_worker_main, args=(child,), daemon=False)
        proc.start()
        child.close()
        return proc, parent

    for _ in range(min(workers, len(jobs))):
        idle.append(start_worker())
    before_fork = after_start() if after_start is not None else None
    while pending or busy:
        while pending and idle:
            proc, conn = idle.pop()
            job = pending.pop(0)
            conn.send(job)
            busy[conn] = (proc, job)
        for conn in wait(list(busy), timeout=0.5):
            proc, job = busy.pop(conn)
            try:
                key, tables = conn.recv()
            except (EOFError, OSError):  # the worker died: its job fails, a new worker takes its place
                proc.join()
                failures[job.key] = (f"worker exited with code {proc.exitcode}; log {_job_files(job)[0]}:\n"
                                     + _tail(_job_files(job)[0]))
                if pending:
                    if before_fork is not None:
                        before_fork.join()
                    idle.append(start_worker())
            else:
                if tables is None:
                    failures[key] = f"the job raised; log {_job_files(job)[0]}:\n" + _tail(_job_files(job)[0])
                else:
                    results[key] = tables
                idle.append((proc, conn))
            bar.update(1)
        bar.set_postfix_str(_progress_text([job for _, job in busy.values()]))
    for proc, conn in idle:
        conn.send(None)
        proc.join()
    if before_fork is not None:
        before_fork.join()
    bar.close()
    return results, failures


def _progress_text(running: list[VariantJob]) -> str:
    parts = []
    for job in running:
        f = _job_files(job)[1]
        try:
            info = json.loads(f.read_text())
            parts.append(f"{info['label']} @ {info['value']:.4g}")
        except (OSError, ValueError):
            parts.append(job.key)
    return "; ".join(parts)


def _tail(path: Path, lines: int = 15) -> str:
    try:
        return "".join(path.read_text().splitlines(keepends=True)[-lines:])
    except OSError:
        return "(no log)"


def _run_dask(jobs: list[VariantJob], address: str, progress: bool) -> tuple[dict[str, dict], dict[str, str]]:
    from distributed import Client, as_completed
    from tqdm import tqdm

    results: dict[str, dict] = {}
    failures: dict[str, str] = {}
    with Client(address) as client:
        futures = {client.submit(run_variant, job, pure=False, key=f"twospeed-{file_stem(job.key)}-{time.time_ns()}"):
                   job for job in jobs}
        bar = tqdm(total=len(jobs), desc="variants (dask)", disable=not progress, unit="variant")
        for fut in as_completed(futures):
            job = futures[fut]
            try:
                results[job.key] = fut.result()
            except Exception as exc:  # a worker's exception or a killed worker
                failures[job.key] = f"{type(exc).__name__}: {exc}"
            bar.set_postfix_str(job.key)
            bar.update(1)
        bar.close()
    return results, failures


def _jobs(scenario: Scenario, out: Path, unzip_dir: Path) -> list[VariantJob]:
    base = scenario.params
    if scenario.kind in ("sweep", "runup"):
        kind = scenario.kind
        variants = {"standard" if scenario.kind == "sweep" else scenario.kind: base}
    else:
        study = scenario.section("study")
        kind = study["base"]
        name = study["parameter"]
        variants = {f"{name} = {value:g}" if isinstance(value, (int, float)) else f"{name} = {value}":
                    base.replace(**{name: value}) for value in study["values"]}
    settings = dict(scenario.section(kind))
    def job(label: str, p: Parameters, job_settings: dict[str, Any], folder: Path) -> VariantJob:
        return VariantJob(label=label, kind=kind, params=p.to_dict(), settings=job_settings,
                          fmu_path=str(scenario.fmu_path), unzip_dir=str(unzip_dir), out_dir=str(folder))

    jobs = []
    for label, p in variants.items():
        folder = out / "variants" / file_stem(label)
        if scenario.kind == "study" and kind == "sweep":
            # each direction starts from the static state: separate jobs balance the workers better
            jobs += [job(label, p, {**settings, "directions": [d]}, folder / d) for d in settings["directions"]]
        else:
            jobs.append(job(label, p, settings, folder))
    return jobs


def run_scenario(path: str | Path, out: str | Path, *, scheduler: str | None = None, workers: int | None = None,
                 progress: bool = True, figures: bool = True, transmission_fmu: str | Path | None = None) -> RunReport:
    """Validate and run a scenario file into out; returns the report (failures listed, not raised).

    ``figures=False`` writes the tables and the sidecar only (of sweeps, run-ups and studies).
    ``transmission_fmu`` runs another transmission FMU than the file names (see
    :func:`twospeed.cosim.scenario.with_transmission_fmu`), e.g. the FMI 3.0 build.
    """
    from .fmu import extract_once

    scenario = load_scenario(path)
    if transmission_fmu is not None:
        scenario = with_transmission_fmu(scenario, transmission_fmu)
    out = Path(out)
    t0 = time.perf_counter()
    report = RunReport(scenario=scenario, out=out)
    if scenario.kind == "attractor_plane":
        _run_attractor_plane(scenario, out, report, scheduler=scheduler, workers=workers, progress=progress,
                             figures=figures)
    elif scenario.kind == "system":
        from .system import run_system

        run_system(scenario, out, report, progress=progress)  # creates out only once the simulation succeeded
    else:
        out.mkdir(parents=True, exist_ok=True)
        unzip_dir = extract_once(scenario.fmu_path)
        jobs = _jobs(scenario, out, unzip_dir)
        address = (scheduler or scenario.section("study")["scheduler"] or None) if scenario.kind == "study" else None
        preload = _load_plotting_in_background if figures else None
        if scenario.kind == "study" and address is None:
            n = workers or scenario.section("study")["workers"]
            results, failures = _run_local(jobs, n, progress, after_start=preload)  # joins preload's thread
        else:
            figures_ready = preload() if preload is not None else None
            if scenario.kind == "study":
                results, failures = _run_dask(jobs, address, progress)
            else:
                results, failures = {}, {}
                for job in jobs:
                    bar, update = _progress_bar(job, progress)
                    try:
                        results[job.key] = run_variant(job, on_progress=update)
                    except Exception as exc:
                        failures[job.key] = f"{type(exc).__name__}: {exc}"
                    finally:
                        bar.close()
            if figures_ready is not None:
                figures_ready.join()
        report.failures.update(failures)
        _collect(report, jobs, results, figures=figures)
    report.wall_time_s = time.perf_counter() - t0
    _write_sidecar(report)
    return report


def _run_attractor_plane(scenario: Scenario, out: Path, report: RunReport, *, scheduler: str | None,
                         workers: int | None, progress: bool, figures: bool) -> None:
    """The attractor atlas over omega_h x the scenario's parameter (the library's; resumes from out)."""
    from ..analysis.atlas import attractor_plane_of

    result = attractor_plane_of(scenario.params, scenario.section("attractor_plane"), checkpoint=out,
                                workers=workers, scheduler=scheduler, progress=progress)
    report.tables.update({name: path for name, path in result.write(out).items() if name != "sidecar"})
    if figures:
        from .. import plotting
        from ..plotting.atlas import plot_plane

        report.figures += [plotting.save(plot_plane(result, m), out / f"plane_{m}.png") for m in ("kv1", "kv2")]


def _load_plotting_in_background() -> threading.Thread:
    """Import what the tables and figures at the end need (pandas, the plotting modules) while the jobs run."""
    def load() -> None:
        import pandas  # noqa: F401

        from . import figures  # noqa: F401

    thread = threading.Thread(target=load, name="load-plotting", daemon=True)
    thread.start()
    return thread


def _collect(report: RunReport, jobs: list[VariantJob], results: dict[str, dict], *, figures: bool = True) -> None:
    """Combine the variants' tables into one CSV per kind and (with figures) draw the figures."""
    import pandas as pd

    frames = []
    for job in jobs:
        for table, csv_path in results.get(job.key, {}).items():
            df = pd.read_csv(csv_path)
            df.insert(0, "table", table)
            df.insert(0, "variant", job.label)
            frames.append(df)
    if not frames:
        return
    combined = pd.concat(frames, ignore_index=True)
    name = "runup" if jobs[0].kind == "runup" else "sweep"
    path = report.out / f"{name}.csv"
    combined.to_csv(path, index=False, float_format="%.12g")
    report.tables[name] = path
    if figures:
        from .figures import scenario_figures

        variants = {job.label: Parameters(**job.params) for job in jobs}
        report.figures.extend(scenario_figures(report.scenario, combined, report.out, variants=variants))


def _versions() -> dict[str, str]:
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": platform.python_version()}
    for pkg in ("twospeed", "fmpy", "pythonfmu", "numpy", "numba"):
        try:
            out[pkg] = version(pkg)
        except PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def _write_sidecar(report: RunReport) -> None:
    s = report.scenario
    meta = {
        "scenario": str(s.path),
        "kind": s.kind,
        "title": s.title,
        "description": s.description,
        "settings": s.settings,
        "parameters": s.params.to_dict(),
        "fmu": str(s.fmu_path),
        "system_fmus": {ref.name: str(ref.path) for ref in s.fmus},
        "versions": _versions(),
        "wall_time_s": report.wall_time_s,
        "tables": {k: str(v) for k, v in report.tables.items()},
        "figures": [str(f) for f in report.figures],
        "failures": report.failures,
    }
    (report.out / "run.json").write_text(json.dumps(meta, indent=2, default=str))
