"""Driving the TwoSpeedTransmission FMU through fmpy: stepped-speed sweeps and run-ups, checkpointed.

The FMU's rigid-body speed output obeys I_eff d omega/dt = T_D - r_4 T_L
exactly, so with balanced torques (the parameter set's T_D and T_L) the speed
holds by itself, without a governor. A stepped sweep therefore runs a point in
a handful of FMI calls: a shaped torque pulse changes the speed to the next set
point (split between gear 1 and gear 4 by the inertia on either side of the
clutch, a few piecewise-constant pieces, each one doStep; its size comes from
the speed the FMU reports, which corrects any drift), the rest of the transient
of docs/model.md section 7.5 is one doStep, and the recorded periods are one
doStep whose per-communication-step statistics (max/min force, RMS and mean of
DTE and windup, contact-loss, back-flank and overrun fractions, over every
internal step) merged back into statistics give the point's metrics, by the
library's rule and with the library's columns (twospeed.core.metrics). The
FMU state runs on from point to point. A window that needs more internal
steps than the FMU's ``max_internal_steps`` is split into as few doSteps as
fit. A run-up applies a constant torque surplus instead.

Every finished point is appended to a CSV and the FMU state (serialized) and
the clock are saved beside it, so an interrupted run resumes where it stopped
and produces the same table as an uninterrupted one.
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from ..core.drive import effective_inertia_kgm2
from ..core.fmu_variables import WINDOW_STATISTICS, output_names
from ..core.metrics import METRIC_COLUMNS, merge_window, new_statistics, point_metrics
from ..core.step_rule import step_size_s
from ..model.equations import pack
from ..model.parameters import Parameters
from .fmu import FmuInstance, RealReader, RealWriter, steps_covering

__all__ = ["Checkpoint", "start_values", "stepped_sweep", "runup", "STAT_OUTPUTS", "RUNUP_COLUMNS", "SWEEP_COLUMNS"]

#: FMU outputs read after every communication step (one fmi2GetReal): the window statistics (WINDOW_STATISTICS
#: of twospeed.core.fmu_variables: output -> the metrics window field it carries, merged into a point's metrics
#: by merge_window), the internal step size (the window's weight is the step count h / internal_step_size_s)
#: and the rigid-body speed.
STAT_OUTPUTS = output_names(*WINDOW_STATISTICS, "internal_step_size_s", "omega_rigid_rad_s")
_OMEGA_RIGID_SLOT = STAT_OUTPUTS.index("omega_rigid_rad_s")
RUNUP_OUTPUTS = output_names(
    "omega_1_rad_s", "omega_4_rad_s", "omega_rigid_rad_s", "mesh_force_12_N", "mesh_force_34_N",
    "clutch_windup_rad", "clutch_torque_Nm", "clutch_engaged",
)
"""Instantaneous FMU outputs in a run-up row."""
RUNUP_WINDOW = ("max_force1_N", "max_force2_N", "rms_dte1_um", "rms_dte2_um", "odte1_um", "odte2_um",
                "contact_loss1", "contact_loss2", "overrun")
"""Statistics of a run-up row over its output interval, from every internal step (sweep metric names)."""
RUNUP_COLUMNS = ("time_s", "omega_h", "torque_drive_Nm", *RUNUP_OUTPUTS, *RUNUP_WINDOW)


def start_values(p: Parameters, omega_1_rad_s: float) -> dict[str, Any]:
    """FMU start values for parameter set p, gear 1 starting at omega_1 (rad/s) in static equilibrium."""
    values: dict[str, Any] = {k: v for k, v in p.to_dict().items() if k not in ("torque_drive_Nm", "torque_load_Nm")}
    values.update(omega_1_start_rad_s=omega_1_rad_s, start_static=True,
                  torque_drive_Nm=p.torque_drive_Nm, torque_load_Nm=p.derived.torque_load_Nm)
    return values


#: Wall time (s) between two saves of the resume data: an interrupted run redoes at most this much work.
SAVE_INTERVAL_S = 1.0


class Checkpoint:
    """Rows appended to ``<stem>.csv`` as they finish, and the resume data in ``<stem>.state.json``.

    Each row is written and flushed when it finishes, so a killed process
    loses none (the operating system holds them; no fsync: a power loss may).
    The resume data (the serialized FMU state, about 0.25 ms to take) is
    saved with the rows at most every ``save_interval_s`` of wall time and at
    the last row, written in place in one ``pwrite`` (no temporary file): its
    first line is the latest save, whatever a shorter later save left behind.
    On resume the rows after the last save are dropped and redone from it,
    which reproduces them bit for bit.
    """

    def __init__(self, folder: Path, stem: str, columns: tuple[str, ...], *,
                 save_interval_s: float = SAVE_INTERVAL_S):
        self.csv = folder / f"{stem}.csv"
        self.state_file = folder / f"{stem}.state.json"
        self.columns = columns
        self.save_interval_s = save_interval_s
        folder.mkdir(parents=True, exist_ok=True)
        self._rows: Any = None  # the open CSV (append mode)
        self._state_fd = -1
        self._saved_at = 0.0

    def load(self) -> tuple[list[dict[str, float]], dict[str, Any] | None]:
        """Finished rows and the saved resume data (None: start afresh)."""
        if not (self.csv.exists() and self.state_file.exists()):
            return [], None
        first_line, newline, _ = self.state_file.read_text().partition("\n")
        lines = self.csv.read_text().splitlines(keepends=True)
        if not newline:
            return [], None
        state = json.loads(first_line)
        if not lines or lines[0].strip() != ",".join(self.columns) or len(lines) - 1 < state["rows"]:
            return [], None
        # rows appended after the last saved state (an interruption in between) are dropped and redone
        kept = lines[1: 1 + state["rows"]]
        self.csv.write_text(lines[0] + "".join(kept))
        rows = [dict(zip(self.columns, map(float, line.split(",")))) for line in kept]
        self._open()
        return rows, state

    def start(self) -> None:
        self.csv.write_text(",".join(self.columns) + "\n")
        self.state_file.unlink(missing_ok=True)
        self._open()

    def _open(self) -> None:
        self.close()
        self._rows = self.csv.open("a")
        self._state_fd = os.open(self.state_file, os.O_RDWR | os.O_CREAT, 0o644)
        self._saved_at = time.monotonic()

    def append(self, rows: list[dict[str, float]], rows_done: int, resume: Callable[[], dict[str, Any]], *,
               last: bool = False) -> None:
        """Append finished rows (flushed); save resume() with them if the interval has passed or at the last."""
        self._rows.write("".join(",".join(f"{float(row[c]):.12g}" for c in self.columns) + "\n" for row in rows))
        self._rows.flush()
        now = time.monotonic()
        if last or now - self._saved_at >= self.save_interval_s:
            data = (json.dumps({**resume(), "rows": rows_done}) + "\n").encode()
            os.pwrite(self._state_fd, data, 0)
            os.ftruncate(self._state_fd, len(data))
            self._saved_at = now

    def __enter__(self) -> Checkpoint:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        """Close the open files (the rows and the resume data are on disk already)."""
        if self._rows is not None:
            self._rows.close()
            self._rows = None
        if self._state_fd >= 0:
            os.close(self._state_fd)
            self._state_fd = -1


def _resume_payload(fmu: FmuInstance, **extra: Any) -> dict[str, Any]:
    return {"fmu_state": fmu.serialize().hex(), "time_s": fmu.time, **extra}


def _restore(fmu: FmuInstance, state: dict[str, Any]) -> None:
    fmu.deserialize(bytes.fromhex(state["fmu_state"]), state["time_s"])


class _Window:
    """Merges the FMU's per-step statistics into point metrics (weights: internal steps)."""

    def __init__(self) -> None:
        self.stats = new_statistics()

    def add(self, s: dict[str, float], h: float) -> None:
        """Add the statistics s of one communication step of h (s); h is a whole number of internal steps."""
        merge_window(self.stats, {field: s[name] for name, field in WINDOW_STATISTICS.items()},
                     float(round(h / s["internal_step_size_s"])))

    def metrics(self, omega_h: float, p: Parameters) -> dict[str, float]:
        return point_metrics(self.stats, p, omega_h)


SWEEP_COLUMNS = (*METRIC_COLUMNS, "omega_rigid_error")


def _split_inertias_kgm2(p: Parameters) -> tuple[float, float]:
    """Rigid-body inertias (kg m^2) referred to gear 1: upstream (gears 1, 2, c1) and downstream (c2, gears 3, 4)."""
    inertia = p.derived.inertia_kgm2
    r2 = p.teeth_1 / p.teeth_2
    r4 = r2 * p.teeth_3 / p.teeth_4
    ratios = (1.0, r2, r2, r2, r2, r4)
    referred = [i * r * r for i, r in zip(inertia, ratios)]
    return sum(referred[:3]), sum(referred[3:])


def _speed_change_pulse(pieces: int) -> np.ndarray:
    """Hann-window weights (sum 1) of a piecewise-constant torque pulse of ``pieces`` equal pieces.

    A Hann pulse of length T has spectral zeros at 2 pi k / T for k >= 2, and
    so has its piecewise-constant version sampled at the pieces' midpoints
    (for pieces >= 4: the midpoint samples' discrete Fourier sum vanishes at
    k = 2, and the hold only multiplies it). A length of two periods of the
    lowest elastic mode thus changes the rigid-body speed without leaving that
    lightly damped mode ringing.
    """
    w = 1.0 - np.cos(2.0 * np.pi * (np.arange(pieces) + 0.5) / pieces)
    return w / w.sum()


class _Stepper:
    """Windows of a given length as few doSteps as the FMU's step budget allows, at the current speed."""

    def __init__(self, fmu: FmuInstance, p: Parameters) -> None:
        from ..model.eigen import highest_frequency_rad_s

        self.fmu = fmu
        self.read_stats = RealReader(fmu, STAT_OUTPUTS)
        self.budget = int(fmu.get(["max_internal_steps"])["max_internal_steps"])
        self.z1 = p.teeth_1
        self.w_max = highest_frequency_rad_s(p)

    def run(self, duration_s: float, omega_1_rad_s: float, window: _Window | None = None) -> None:
        """Advance by duration_s (s) at gear-1 speed omega_1 (rad/s); the statistics go into window if given."""
        h_internal = step_size_s(self.z1 * omega_1_rad_s, self.w_max)
        chunks = max(1, math.ceil(duration_s / (self.budget * h_internal) * (1.0 + 1e-9)))
        for _ in range(chunks):
            self.fmu.step(duration_s / chunks)
            if window is not None:
                window.add(self.read_stats.as_dict(), duration_s / chunks)

    def omega_rigid_rad_s(self, *, read: bool) -> float:
        """The FMU's rigid-body speed (rad/s): read now, or as of the last window's statistics."""
        values = self.read_stats() if read else self.read_stats.values
        return float(values[_OMEGA_RIGID_SLOT])


def stepped_sweep(
    fmu: FmuInstance,
    p: Parameters,
    omega_h_points: np.ndarray,
    settings: dict[str, Any],
    checkpoint: Checkpoint,
    *,
    on_point: Callable[[float, int], None] | None = None,
) -> list[dict[str, float]]:
    """Run (or resume) one stepped sweep; returns its rows. The FMU instance is reset and reused.

    Between points the speed changes by a shaped torque pulse (feed-forward,
    exact through I_eff d omega/dt = T_D - r_4 T_L) of speed_change_pieces
    doSteps lasting speed_change_low_mode_periods periods of the lowest elastic
    mode; the torques then return to the balanced T_D, T_L, which hold the
    speed. The pulse is part of the transient: transient_periods (first point:
    first_transient_periods) mesh periods from the start of the speed change,
    but at least settle_periods after the pulse, are dropped, then
    record_periods recorded.
    """
    from ..model.eigen import modes

    omega_n = p.derived.omega_n_rad_s
    z1 = p.teeth_1
    inertia_up, inertia_down = _split_inertias_kgm2(p)
    pulse_s = settings["speed_change_low_mode_periods"] * 2.0 * math.pi / modes(p).modes[0].omega_rad_s
    weights = _speed_change_pulse(settings["speed_change_pieces"])
    torque_drive, torque_load = p.torque_drive_Nm, p.derived.torque_load_Nm
    ratio_14 = p.derived.overall_ratio  # gear-1 speed over gear-4 speed: a gear-4 torque refers as T / ratio_14
    rows, state = checkpoint.load()
    fmu.reset()
    fmu.initialize(start_values(p, omega_h_points[0] * omega_n / z1))
    stepper = _Stepper(fmu, p)
    set_torques = RealWriter(fmu, ("torque_drive_Nm", "torque_load_Nm"))
    if state is None:
        checkpoint.start()
        rows = []
    else:
        _restore(fmu, state)
    omega = stepper.omega_rigid_rad_s(read=True)
    for i in range(len(rows), len(omega_h_points)):
        omega_h = float(omega_h_points[i])
        omega_ref = omega_h * omega_n / z1
        period_s = 2.0 * math.pi / (omega_h * omega_n)
        transient_s = (settings["first_transient_periods"] if i == 0 else settings["transient_periods"]) * period_s
        if i > 0:
            # both sides of the clutch accelerate together: the clutch torque stays, its mode stays quiet
            delta, piece_s = omega_ref - omega, pulse_s / len(weights)
            for weight in weights:
                accel = delta * weight / piece_s  # rad/s^2 over this piece
                set_torques(torque_drive + inertia_up * accel, torque_load - inertia_down * accel * ratio_14)
                stepper.run(piece_s, omega)
                omega += delta * weight
            set_torques(torque_drive, torque_load)
            transient_s = max(transient_s - pulse_s, settings["settle_periods"] * period_s)
        if transient_s > 0.0:
            stepper.run(transient_s, omega_ref)
        window = _Window()
        stepper.run(settings["record_periods"] * period_s, omega_ref, window)
        omega = stepper.omega_rigid_rad_s(read=False)
        row = window.metrics(omega_h, p)
        row["omega_rigid_error"] = omega / omega_ref - 1.0
        rows.append(row)
        checkpoint.append([row], len(rows), partial(_resume_payload, fmu), last=i == len(omega_h_points) - 1)
        if on_point is not None:
            on_point(omega_h, i)
    return rows


def runup(
    fmu: FmuInstance,
    p: Parameters,
    settings: dict[str, Any],
    checkpoint: Checkpoint,
    *,
    chunk_steps: int = 200,
    on_chunk: Callable[[float, float], None] | None = None,
) -> list[dict[str, float]]:
    """Run-up (or run-down) from omega_h_start to omega_h_stop in duration_s under a constant torque surplus.

    The driving torque exceeds T_D by a constant surplus, so the rigid-body speed ramps
    linearly through the resonances; the surplus is ramped in linearly over one period T_r
    of the lowest elastic mode, which leaves that lightly damped mode (the clutch) without
    residual ringing, and is sized so that I_eff (omega_stop - omega_start) equals
    surplus (duration - T_r / 2). Rows every output_every communication steps; checkpointed
    every chunk_steps steps.
    """
    from ..model.eigen import modes

    v = pack(p)
    omega_n = p.derived.omega_n_rad_s
    z1 = p.teeth_1
    inertia = effective_inertia_kgm2(v)
    w0 = settings["omega_h_start"] * omega_n / z1
    w1 = settings["omega_h_stop"] * omega_n / z1
    ramp_s = 2.0 * math.pi / modes(p).modes[0].omega_rad_s
    surplus = inertia * (w1 - w0) / (settings["duration_s"] - 0.5 * ramp_s)
    h = settings["communication_step_s"]
    n_total = steps_covering(settings["duration_s"], h)
    every = settings["output_every"]
    rows, state = checkpoint.load()
    fmu.reset()
    fmu.initialize(start_values(p, w0))
    read_stats, set_drive = RealReader(fmu, STAT_OUTPUTS), RealWriter(fmu, ("torque_drive_Nm",))
    step0 = 0
    if state is None:
        checkpoint.start()
        rows = []
    else:
        _restore(fmu, state)
        step0 = state["step"]
    saved = len(rows)
    window = _Window()
    for step in range(step0, n_total):
        torque = p.torque_drive_Nm + surplus * min(1.0, (step + 0.5) * h / ramp_s)
        set_drive(torque)
        fmu.step(h)
        window.add(read_stats.as_dict(), h)
        last = step + 1 == n_total
        if (step + 1) % every == 0 or last:
            out = fmu.get(RUNUP_OUTPUTS)
            omega_h = out["omega_rigid_rad_s"] * z1 / omega_n
            stats = window.metrics(omega_h, p)
            rows.append({"time_s": (step + 1) * h, "omega_h": omega_h, "torque_drive_Nm": torque,
                         **{k: float(out[k]) for k in RUNUP_OUTPUTS}, **{k: stats[k] for k in RUNUP_WINDOW}})
            window = _Window()
        if (step + 1) % chunk_steps == 0 or last:
            checkpoint.append(rows[saved:], len(rows), partial(_resume_payload, fmu, step=step + 1), last=last)
            saved = len(rows)
            if on_chunk is not None and rows:
                on_chunk((step + 1) * h, rows[-1]["omega_h"])
    return rows
