"""The attractor atlas of the transmission over omega_h: every point's attractors, their families, the danger band.

At each omega_h of the grid :func:`twospeed.analysis.attractors.atlas_point` settles an ensemble: the
start from rest, the states the standard up and down sweeps reach there (run over 0.1-2.5, or the grid
when it reaches further, on the grid's step), the continuation's unstable orbits there perturbed both ways
along their most unstable direction (:func:`twospeed.analysis.frequency_response.continue_response` over
the grid's range, seeded from rest, the sweeps and the attractor search every 0.1: the isola of the large
response is reached only from the last), and ``states`` starts sampled in the box. Points run in worker
processes or on a Dask cluster, each in two parts: rest and the box (:func:`~.attractors.box_part`), which
need no other start and are submitted at once, while this process runs the sweeps and the continuation;
then the extra starts, knowing the box's orbits and groups (:func:`~.attractors.point_of`). Each finished
point (both parts) is appended to ``attractors.points.jsonl`` in the checkpoint folder at once, so an
interrupted run loses no finished point, and the same call resumes.
"""

from __future__ import annotations

import dataclasses
import json
import math
import multiprocessing
import os
import time
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..model.parameters import Parameters
from .attractors import AtlasResult, AttractorSettings, Settled, TransmissionAtlas, box_part, point_of
from .continuation import ShootingError, TransmissionProblem
from .continuation.events import EventSignature, event_signature
from .frequency_response import continue_response, sweep_states
from .protocol import SweepSettings
from .results import library_version, write_table

__all__ = ["attractor_atlas", "attractor_plane", "attractor_plane_of", "PlaneResult", "atlas_starts", "omega_h_grid",
           "model_hooks", "CHECKPOINT_FILE", "SWEEP_RANGE", "UNSTABLE_PERTURBATION"]

CHECKPOINT_FILE = "attractors.points.jsonl"
STARTS_KEY = "starts"
"""The checkpoint's record of the run's starts: the continuation's bifurcations (they name the families'
transitions) and the extra starts per point, so a run with every point finished repeats no continuation."""
SWEEP_RANGE = (0.1, 2.5)
"""The standard sweeps' range (docs/model.md section 7): their states at the grid's points are starts."""
UNSTABLE_PERTURBATION = 0.01
"""Scaled distance of the starts placed on either side of an unstable continued orbit."""

Starts = dict[float, list[tuple[str, np.ndarray]]]


def omega_h_grid(start: float, stop: float, step: float) -> list[float]:
    """The grid start, start + step, ..., stop (from integer counts); errors name the bad value."""
    for name, value in (("start", start), ("stop", stop), ("step", step)):
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"omega_h {name} = {value} is out of range; allowed: finite and > 0")
    if stop < start:
        raise ValueError(f"omega_h range {start:g}-{stop:g} is empty; allowed: STOP >= START")
    count = int(math.floor((stop - start) / step + 1e-9)) + 1
    return [round(start + i * step, 10) for i in range(count)]


def _key(omega_h: float) -> float:
    return round(float(omega_h), 9)


def _sweep_starts(p: Parameters, points: Sequence[float], step: float, grid: SweepSettings, out: Starts) -> None:
    lo = points[0] - step * math.floor((points[0] - SWEEP_RANGE[0]) / step + 1e-9)
    hi = points[-1] + step * math.floor((SWEEP_RANGE[1] - points[-1]) / step + 1e-9)
    settings = dataclasses.replace(grid, omega_h_start=min(lo, points[0]), omega_h_stop=max(hi, points[-1]),
                                   omega_h_step=step)
    for direction in ("up", "down"):
        for st in sweep_states(p, direction, settings=settings):
            if _key(st.omega_h) in out:
                out[_key(st.omega_h)].append((f"sweep_{direction}", st.y))


def _continuation_starts(p: Parameters, points: Sequence[float], step: float, grid: SweepSettings,
                         out: Starts) -> list[dict]:
    """Starts beside the continuation's unstable orbits; returns its bifurcations (rows) for the families.

    The continuation starts from rest at the grid's first point; where no periodic orbit is found there (the
    response from rest is chaotic at 1.10 for the standard set) it is run from the sweeps' start, 0.1."""
    try:
        result = continue_response(p, omega_h_start=points[0], omega_h_stop=points[-1], grid=grid)
    except ShootingError:
        result = continue_response(p, omega_h_start=min(SWEEP_RANGE[0], points[0]), omega_h_stop=points[-1],
                                   grid=grid)
    sigma = result.problem.scale()
    for branch in result.branches:
        lam = branch.lam
        for w in points:
            near = np.flatnonzero(np.abs(lam - w) <= 0.5 * step)
            if not near.size:
                continue
            pt = branch.points[int(near[np.argmin(np.abs(lam[near] - w))])]
            if pt.stable or pt.monodromy is None:
                continue
            mu, vectors = np.linalg.eig(pt.monodromy)
            v = np.real(vectors[:, int(np.argmax(np.abs(mu)))])
            v = v / max(float(np.max(np.abs(v / sigma))), 1e-300)
            for sign, name in ((1.0, "unstable+"), (-1.0, "unstable-")):
                out[_key(w)].append((f"continuation_{branch.index}{name}",
                                     pt.y + sign * UNSTABLE_PERTURBATION * v))
    return [b.row("omega_h") for b in result.bifurcations]


def atlas_starts(p: Parameters, points: Sequence[float], step: float, grid: SweepSettings, *,
                 sweeps: bool = True, continuation: bool = True) -> tuple[Starts, list[dict] | None]:
    """The extra starts of every grid point ({omega_h: [(origin, state)]}) and the continuation's bifurcations."""
    out: Starts = {_key(w): [] for w in points}
    if sweeps:
        _sweep_starts(p, points, step, grid, out)
    bifurcations = _continuation_starts(p, points, step, grid, out) if continuation else None
    return out, bifurcations


_MODELS: dict[tuple[Parameters, SweepSettings], TransmissionAtlas] = {}


def _row_state(model: TransmissionAtlas, row: Any) -> np.ndarray:
    """A periodic atlas row's orbit state at excitation phase 0 (its poincare_* columns)."""
    return np.array([row[f"poincare_{n}"] for n in model.state_names], dtype=float)


def _signatures(model: TransmissionAtlas) -> Callable[[Any], EventSignature | None]:
    """signature(row): the event signature of a periodic atlas row's orbit (from its phase-0 state)."""
    def signature(row: Any) -> EventSignature | None:
        if row["kind"] != "periodic":
            return None
        return event_signature(model.problem(int(row["period_multiple"])).switching(_row_state(model, row),
                                                                                    float(row["omega_h"])))

    return signature


def _phase_states(model: TransmissionAtlas) -> Callable[[Any], np.ndarray | None]:
    """phase_states(row): a periodic atlas row's orbit at its mesh-period boundaries (its phase copies)."""
    def phase_states(row: Any) -> np.ndarray | None:
        y = _row_state(model, row)
        if row["kind"] != "periodic" or not np.isfinite(y).all():
            return None
        return model.phase_states(y, float(row["omega_h"]), int(row["period_multiple"]))

    return phase_states


def model_hooks(model: TransmissionAtlas) -> dict[str, Any]:
    """The AtlasResult arguments a model supplies: the event signatures and the phase states of its rows."""
    return {"signature": _signatures(model), "phase_states": _phase_states(model)}


@dataclass(frozen=True)
class _Point:
    """One point of a run: its checkpoint key, parameter set and omega_h (and a plane's parameter and value)."""

    key: str
    p: Parameters
    omega_h: float
    plane: tuple[str, float] | None = None


def _model(p: Parameters, grid: SweepSettings) -> TransmissionAtlas:
    """The point's model, built once per process."""
    if (p, grid) not in _MODELS:
        _MODELS[(p, grid)] = TransmissionAtlas(p, grid=grid)
    return _MODELS[(p, grid)]


def _box_job(point: _Point, grid: SweepSettings, settings: AttractorSettings) -> tuple[Settled, float]:
    """A point's box part (rest and the box; run in a worker) and its wall time (s)."""
    t0 = time.perf_counter()
    box = box_part(_model(point.p, grid), point.omega_h, settings=settings)
    return box, time.perf_counter() - t0


def _extra_job(point: _Point, grid: SweepSettings, settings: AttractorSettings, box: Settled, box_wall_s: float,
               extra: list[tuple[str, np.ndarray]]) -> dict[str, Any]:
    """A point's extra starts settled knowing its box part (run in a worker): the finished point's rows and cost.

    ``plane``'s (parameter, value) goes first in the rows of a parameter plane's point."""
    t0 = time.perf_counter()
    pt = point_of(_model(point.p, grid), point.omega_h, box, extra, settings=settings)
    rows = pt.rows() if point.plane is None else [{point.plane[0]: point.plane[1], **row} for row in pt.rows()]
    extra_wall_s = time.perf_counter() - t0
    return {"key": point.key, "omega_h": point.omega_h, "rows": rows, "newton_calls": pt.newton_calls,
            "wall_time_s": box_wall_s + extra_wall_s, "part_wall_time_s": {"box": box_wall_s, "extra": extra_wall_s}}


def _point_key(plane: tuple[str, float] | None, omega_h: float) -> str:
    """The name of a point in the checkpoint: its omega_h, and the plane's parameter value."""
    return f"{_key(omega_h)!r}" if plane is None else f"{plane[1]!r} {_key(omega_h)!r}"


class _Checkpoint:
    """Finished points as JSON lines after a header that names the run; resumes only the same run."""

    def __init__(self, folder: Path | None, header: dict[str, Any]):
        self.path = None if folder is None else Path(folder) / CHECKPOINT_FILE
        self.header = json.loads(json.dumps(header, default=float))
        self.done: dict[str, dict[str, Any]] = {}
        if self.path is None:
            return
        if self.path.exists():
            lines = self.path.read_text().splitlines()
            if lines and json.loads(lines[0]) != self.header:
                raise ValueError(f"checkpoint {self.path} was written by a run with other settings; allowed: the "
                                 f"same command to resume, or another --out folder")
            for line in lines[1:]:
                try:
                    rec = json.loads(line)
                except json.JSONDecodeError:  # a line cut by the interruption
                    continue
                self.done[rec["key"]] = rec
        self.path.parent.mkdir(parents=True, exist_ok=True)
        with self.path.open("w") as fh:
            fh.write(json.dumps(self.header) + "\n")
            for rec in self.done.values():
                fh.write(json.dumps(rec, default=float) + "\n")

    def add(self, rec: dict[str, Any]) -> None:
        self.done[rec["key"]] = rec
        if self.path is not None:
            with self.path.open("a") as fh:
                fh.write(json.dumps(rec, default=float) + "\n")


class _Jobs:
    """Jobs on worker processes or a Dask cluster, or (one worker) run here one by one; finished ones as they come."""

    def __init__(self, workers: int, scheduler: str | None):
        self.workers, self.scheduler = workers, scheduler
        self.pool: Any = None
        self.queue: list[tuple[Future, Callable[..., Any], tuple]] = []
        """With one worker: the jobs not run yet, in order (each runs when a finished one is asked for)."""

    def __enter__(self) -> _Jobs:
        if self.scheduler:
            from distributed import Client

            self.pool = Client(self.scheduler)
        elif self.workers > 1:
            os.environ["OPENBLAS_NUM_THREADS"] = "1"  # the spawned workers' small dense solves (see bench_continuation)
            self.pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=multiprocessing.get_context("spawn"))
        return self

    def __exit__(self, kind, error, trace) -> None:
        if isinstance(self.pool, ProcessPoolExecutor):
            self.pool.shutdown(wait=True, cancel_futures=error is not None)  # interrupted: drop the queue
        elif self.pool is not None:
            self.pool.close()

    def submit(self, job: Callable[..., Any], *args: Any) -> Any:
        """The job's future (with one worker: queued, run by :meth:`finished`)."""
        if self.scheduler:
            return self.pool.submit(job, *args, pure=False)
        if self.pool is not None:
            return self.pool.submit(job, *args)
        later: Future = Future()
        self.queue.append((later, job, args))
        return later

    def finished(self, futures: Iterable[Any]) -> set[Any]:
        """The futures done (waits until one is; with one worker, runs the next job here)."""
        if self.scheduler:
            from distributed import wait as dask_wait

            return set(dask_wait(list(futures), return_when="FIRST_COMPLETED").done)
        if self.pool is not None:
            return wait(list(futures), return_when=FIRST_COMPLETED).done
        done = {fut for fut in futures if fut.done()}
        if done:
            return done
        later, job, args = self.queue.pop(0)
        try:
            later.set_result(job(*args))
        except Exception as exc:  # raised where its result is asked for, as from a worker
            later.set_exception(exc)
        return {later}


def _run_points(points: Sequence[_Point], grid: SweepSettings, settings: AttractorSettings,
                extra_starts: Callable[[], Mapping[str, list[tuple[str, np.ndarray]]]], store: _Checkpoint, *,
                workers: int, scheduler: str | None, bar) -> float:
    """Every point in two parts, each finished point stored at once; returns the wall time (s) of the starts.

    The box parts (rest and the box) are submitted at once; meanwhile ``extra_starts()`` computes here each
    point's extra starts (by key: the sweeps, the continuation), and each point's extra part is submitted as
    soon as its box part and the starts are done. The starts are always computed (they name the families)."""
    boxes_done = [0]

    def box_finished(_) -> None:
        boxes_done[0] += 1
        bar.set_postfix_str(f"box parts {boxes_done[0]}/{len(points)}")

    with _Jobs(min(workers, max(len(points), 1)), scheduler) as jobs:
        try:
            running: dict[Any, tuple[_Point, bool]] = {}
            for point in points:
                fut = jobs.submit(_box_job, point, grid, settings)
                fut.add_done_callback(box_finished)
                running[fut] = (point, True)
            bar.set_postfix_str("starts from the sweeps and the continuation, box parts running")
            t0 = time.perf_counter()
            extra = extra_starts()
            starts_s = time.perf_counter() - t0
            while running:
                for fut in jobs.finished(running):
                    point, is_box = running.pop(fut)
                    if is_box:
                        running[jobs.submit(_extra_job, point, grid, settings, *fut.result(),
                                            extra[point.key])] = (point, False)
                        continue
                    rec = fut.result()
                    store.add(rec)
                    bar.set_postfix_str(f"{rec['key']}: {len(rec['rows'])} attractors")
                    bar.update(1)
        finally:
            bar.close()
    return starts_s


def _progress_bar(total: int, done: int, label: str, enabled: bool):
    from tqdm import tqdm

    return tqdm(total=total, initial=done, desc=label, unit=" points", disable=not enabled, leave=False)


def _grid_points(omega_hs: Iterable[float], grid: SweepSettings) -> tuple[list[float], float]:
    points = sorted(_key(w) for w in omega_hs)
    if not points:
        raise ValueError("omega_h grid is empty; allowed: at least one point")
    return points, (float(np.min(np.diff(points))) if len(points) > 1 else grid.omega_h_step)


def _cost(store: _Checkpoint, keys: Sequence[str], ran: Sequence[str], *, wall_s: float,
          starts_s: float) -> dict[str, Any]:
    """The sidecar's times: the run's wall time, the starts', every point's own (both parts, in its workers) and
    how many ran at once on average over this call ((starts + the points run now) / wall)."""
    finished = [store.done[k] for k in keys if k in store.done]
    own_s = sum(store.done[k]["wall_time_s"] for k in ran if k in store.done)
    return {"wall_time_s": wall_s, "starts_wall_time_s": starts_s,
            "point_wall_time_s": {rec["key"]: rec["wall_time_s"] for rec in finished},
            "point_part_wall_time_s": {rec["key"]: rec["part_wall_time_s"] for rec in finished
                                       if "part_wall_time_s" in rec},
            "parallel_share": (starts_s + own_s) / wall_s if ran and wall_s > 0 else math.nan,
            "newton_calls": int(sum(rec["newton_calls"] for rec in finished))}


def attractor_atlas(
    p: Parameters | None,
    omega_hs: Iterable[float],
    *,
    settings: AttractorSettings | None = None,
    grid: SweepSettings | None = None,
    workers: int = 1,
    scheduler: str | None = None,
    checkpoint: str | Path | None = None,
    sweeps: bool = True,
    continuation: bool = True,
    progress: bool = False,
) -> AtlasResult:
    """The atlas at every omega_h (an evenly spaced grid), with families, design chart and danger band.

    ``grid``: the step rule (its omega_h range is not used). ``checkpoint``: folder of the resume file.
    """
    import pandas as pd

    p = Parameters() if p is None else p
    s = AttractorSettings() if settings is None else settings
    grid = SweepSettings() if grid is None else grid
    points, step = _grid_points(omega_hs, grid)
    if workers < 1:
        raise ValueError(f"workers = {workers} is out of range; allowed: >= 1")
    t0 = time.perf_counter()
    header = {"parameters": p.to_dict(), "settings": dataclasses.asdict(s), "grid": dataclasses.asdict(grid),
              "omega_h": points, "sweeps": sweeps, "continuation": continuation}
    store = _Checkpoint(None if checkpoint is None else Path(checkpoint), header)
    keys = {w: _point_key(None, w) for w in points}
    todo = [w for w in points if keys[w] not in store.done]
    bar = _progress_bar(len(points), len(points) - len(todo), "attractor atlas", progress)
    cached = store.done.get(STARTS_KEY)
    starts_s = 0.0
    if todo or cached is None:
        def extra_starts() -> dict[str, list[tuple[str, np.ndarray]]]:
            starts, bifurcations = atlas_starts(p, points, step, grid, sweeps=sweeps, continuation=continuation)
            store.add({"key": STARTS_KEY, "bifurcations": bifurcations,
                       "extra_starts_per_point": {str(w): len(starts[w]) for w in points}})
            return {keys[w]: starts[w] for w in points}

        starts_s = _run_points([_Point(keys[w], p, w) for w in todo], grid, s, extra_starts, store, workers=workers,
                               scheduler=scheduler, bar=bar)
        cached = store.done[STARTS_KEY]
    else:
        bar.close()
    rows = [row for w in points if keys[w] in store.done for row in store.done[keys[w]]["rows"]]
    meta = {**header, "seed": s.seed, "workers": workers, "scheduler": scheduler,
            "points_resumed": len(points) - len(todo),
            **_cost(store, list(keys.values()), [keys[w] for w in todo], wall_s=time.perf_counter() - t0,
                    starts_s=starts_s),
            "extra_starts_per_point": cached["extra_starts_per_point"]}
    bifurcations = cached["bifurcations"]
    return AtlasResult(table=pd.DataFrame(rows), metadata=meta, bifurcations=bifurcations,
                       threshold=s.basin_threshold, **model_hooks(TransmissionAtlas(p, grid=grid)))


@dataclass
class PlaneResult:
    """The atlas over omega_h x one parameter: an atlas per parameter value and the plane's design chart."""

    parameter: str
    atlases: dict[float, AtlasResult]
    metadata: dict[str, Any] = field(default_factory=dict)

    @property
    def table(self):
        """Every attractor row, the parameter value first (pandas DataFrame)."""
        return self._joined(lambda a: a.table)

    @property
    def chart(self):
        """The design chart of every parameter value, the value first."""
        return self._joined(lambda a: a.chart)

    def bands_frame(self):
        return self._joined(lambda a: a.bands_frame())

    def _joined(self, part):
        import pandas as pd

        frames = []
        for value, atlas in self.atlases.items():
            frame = part(atlas).copy()
            frame.insert(0, self.parameter, value)
            frames.append(frame)
        return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()

    def write(self, out: str | Path) -> dict[str, Path]:
        """plane_attractors.csv, plane_design_chart.csv, plane_danger_band.csv and plane.json into ``out``."""
        out = Path(out)
        paths = {"attractors": write_table(self.table, out / "plane_attractors.csv"),
                 "design_chart": write_table(self.chart, out / "plane_design_chart.csv"),
                 "danger_band": write_table(self.bands_frame(), out / "plane_danger_band.csv"),
                 "sidecar": out / "plane.json"}
        paths["sidecar"].write_text(json.dumps({"library": "twospeed", "version": library_version(),
                                                "parameter": self.parameter, **self.metadata},
                                               indent=2, default=float))
        return paths


def attractor_plane(
    p: Parameters | None,
    parameter: str,
    values: Sequence[float],
    omega_hs: Iterable[float],
    *,
    settings: AttractorSettings | None = None,
    grid: SweepSettings | None = None,
    workers: int = 1,
    scheduler: str | None = None,
    checkpoint: str | Path | None = None,
    sweeps: bool = True,
    progress: bool = False,
) -> PlaneResult:
    """The atlas at every (value of ``parameter``, omega_h): a numeric field of :class:`Parameters`.

    The starts are rest, the sweeps of each parameter value and the box (no continuation: one per value
    would cost more than its atlas). All points share one pool of workers and one resume file."""
    import pandas as pd

    p = Parameters() if p is None else p
    if parameter == "omega_h":
        raise ValueError("parameter = 'omega_h' is not allowed; allowed: a real-valued field of Parameters")
    TransmissionProblem(p, parameter=parameter, omega_h=1.0)  # the continuation's rule: a real-valued field
    values = [float(v) for v in values]
    if not values:
        raise ValueError(f"{parameter} values are empty; allowed: at least one value")
    s = AttractorSettings() if settings is None else settings
    grid = SweepSettings() if grid is None else grid
    points, step = _grid_points(omega_hs, grid)
    variants = {v: p.replace(**{parameter: v}) for v in values}  # errors name the field, value and range
    t0 = time.perf_counter()
    header = {"parameters": p.to_dict(), "parameter": parameter, "values": values, "settings": dataclasses.asdict(s),
              "grid": dataclasses.asdict(grid), "omega_h": points, "sweeps": sweeps}
    store = _Checkpoint(None if checkpoint is None else Path(checkpoint), header)
    keys = {(v, w): _point_key((parameter, v), w) for v in values for w in points}
    todo = [vw for vw in keys if keys[vw] not in store.done]
    bar = _progress_bar(len(keys), len(keys) - len(todo), f"attractor plane ({parameter})", progress)

    def extra_starts() -> dict[str, list[tuple[str, np.ndarray]]]:
        out = {}
        for v in dict.fromkeys(value for value, _ in todo):
            starts, _ = atlas_starts(variants[v], points, step, grid, sweeps=sweeps, continuation=False)
            out.update({keys[(v, w)]: starts[w] for w in points})
        return out

    starts_s = _run_points([_Point(keys[(v, w)], variants[v], w, (parameter, v)) for v, w in todo], grid, s,
                           extra_starts, store, workers=workers, scheduler=scheduler, bar=bar)
    atlases = {}
    for v in values:
        rows = [{k: x for k, x in row.items() if k != parameter} for w in points if keys[(v, w)] in store.done
                for row in store.done[keys[(v, w)]]["rows"]]
        if rows:
            atlases[v] = AtlasResult(table=pd.DataFrame(rows), threshold=s.basin_threshold,
                                     **model_hooks(TransmissionAtlas(variants[v], grid=grid)))
    meta = {**header, "seed": s.seed, "workers": workers, "scheduler": scheduler,
            "points_resumed": len(keys) - len(todo),
            **_cost(store, list(keys.values()), [keys[vw] for vw in todo], wall_s=time.perf_counter() - t0,
                    starts_s=starts_s)}
    return PlaneResult(parameter=parameter, atlases=atlases, metadata=meta)


def attractor_plane_of(p: Parameters, spec: Mapping[str, Any], *, checkpoint: str | Path | None = None,
                       workers: int | None = None, scheduler: str | None = None,
                       progress: bool = False) -> PlaneResult:
    """The plane a scenario's ``[attractor_plane]`` table describes (parameter, values, omega_h_start,
    omega_h_stop, omega_h_step, states, seed, workers, scheduler): the scenario runner's and the report's one
    reading of it, so both resume from the same checkpoint. ``workers``/``scheduler`` override the table's."""
    return attractor_plane(p, spec["parameter"], spec["values"],
                           omega_h_grid(spec["omega_h_start"], spec["omega_h_stop"], spec["omega_h_step"]),
                           settings=AttractorSettings(states=spec["states"], seed=spec["seed"]),
                           workers=workers or spec["workers"], scheduler=scheduler or spec["scheduler"] or None,
                           checkpoint=checkpoint, progress=progress)
