"""Driving the TwoSpeedTransmission FMU through fmpy: stepped-speed sweeps and run-ups, checkpointed.

A stepped sweep moves from one speed set point to the next with a shaped
torque pulse (split between gear 1 and gear 4 by the inertia on either side of
the clutch) and holds the speed with a PI governor on the driving torque, both
acting on the FMU's rigid-body speed output, for which
I_eff d omega/dt = T_D - r_4 T_L holds exactly. It then waits the transient
periods of docs/model.md section 7.5 and computes the point's metrics from the
FMU's per-communication-step statistics (max/min force, RMS and mean of DTE and
windup, loss fractions, weighted by the internal steps). The FMU state runs on
from point to point. A run-up applies a constant torque surplus instead.

Every finished point is appended to a CSV and the FMU state (serialized), the
governor and the clock are saved beside it, so an interrupted run resumes where
it stopped and produces the same table as an uninterrupted one.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from .._drive import effective_inertia_kgm2
from ..equations import pack
from ..metrics import METRIC_COLUMNS
from ..parameters import Parameters
from .fmu import FmuInstance, RealReader, RealWriter, steps_covering

__all__ = ["Governor", "Checkpoint", "start_values", "stepped_sweep", "runup", "STAT_OUTPUTS", "RUNUP_COLUMNS"]

#: FMU outputs read after every communication step (one fmi2GetReal): the window statistics, the internal
#: step size (the window's weight is the step count h / internal_step_size_s) and the rigid-body speed.
STAT_OUTPUTS = (
    "mesh_force_12_max_N", "mesh_force_12_min_N", "mesh_force_34_max_N", "mesh_force_34_min_N",
    "dte_12_rms_m", "dte_12_mean_m", "dte_34_rms_m", "dte_34_mean_m",
    "clutch_windup_rms_rad", "clutch_windup_mean_rad",
    "contact_loss_fraction_12", "contact_loss_fraction_34", "overrun_fraction", "internal_step_size_s",
    "omega_rigid_rad_s",
)
RUNUP_OUTPUTS = (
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


@dataclass
class Governor:
    """PI speed governor on the driving torque (N m), critically damped with time constant tau (s).

    It acts on the rigid-body speed, whose dynamics are an exact integrator, so
    with balanced torques it only holds the speed; the speed changes come from
    the shaped feed-forward pulse of :func:`stepped_sweep`.

    T_D = T_feed + Kp e + Ki int(e), e = omega_ref - omega (rad/s), Kp = 2 I_eff/tau, Ki = I_eff/tau^2.
    """

    inertia_kgm2: float
    torque_feed_Nm: float
    integral: float = 0.0

    def torque(self, omega_ref: float, omega: float, tau_s: float, dt_s: float) -> float:
        error = omega_ref - omega
        self.integral += error * dt_s
        return (self.torque_feed_Nm + 2.0 * self.inertia_kgm2 / tau_s * error
                + self.inertia_kgm2 / tau_s**2 * self.integral)


class Checkpoint:
    """Rows appended to ``<stem>.csv`` as they finish, and the resume data in ``<stem>.state.json``."""

    def __init__(self, folder: Path, stem: str, columns: tuple[str, ...]):
        self.csv = folder / f"{stem}.csv"
        self.state_file = folder / f"{stem}.state.json"
        self.columns = columns
        folder.mkdir(parents=True, exist_ok=True)

    def load(self) -> tuple[list[dict[str, float]], dict[str, Any] | None]:
        """Finished rows and the saved resume data (None: start afresh)."""
        if not (self.csv.exists() and self.state_file.exists()):
            return [], None
        import pandas as pd

        state = json.loads(self.state_file.read_text())
        lines = self.csv.read_text().splitlines(keepends=True)
        if not lines or lines[0].strip() != ",".join(self.columns) or len(lines) - 1 < state["rows"]:
            return [], None
        # rows appended after the last saved state (an interruption in between) are dropped and redone
        self.csv.write_text("".join(lines[: 1 + state["rows"]]))
        rows = pd.read_csv(self.csv).to_dict("records")
        return rows, state

    def start(self) -> None:
        self.csv.write_text(",".join(self.columns) + "\n")
        self.state_file.unlink(missing_ok=True)

    def append(self, rows: list[dict[str, float]], resume: dict[str, Any], rows_done: int) -> None:
        """Append finished rows (fsynced), then atomically replace the resume data."""
        with self.csv.open("a") as fh:
            for row in rows:
                fh.write(",".join(f"{float(row[c]):.12g}" for c in self.columns) + "\n")
            fh.flush()
            os.fsync(fh.fileno())
        tmp = self.state_file.with_suffix(".tmp")
        tmp.write_text(json.dumps({**resume, "rows": rows_done}))
        tmp.replace(self.state_file)


def _resume_payload(fmu: FmuInstance, governor: Governor, **extra: Any) -> dict[str, Any]:
    return {"fmu_state": fmu.serialize().hex(), "time_s": fmu.time, "integral": governor.integral, **extra}


def _restore(fmu: FmuInstance, governor: Governor, state: dict[str, Any]) -> None:
    fmu.deserialize(bytes.fromhex(state["fmu_state"]), state["time_s"])
    governor.integral = state["integral"]


class _Window:
    """Combines the FMU's per-step statistics into point metrics (weights: internal steps)."""

    def __init__(self) -> None:
        self.n = 0.0
        self.sums: dict[str, float] = {}
        self.f_max = [-math.inf, -math.inf]
        self.f_min = [math.inf, math.inf]

    def add(self, s: dict[str, float], h: float) -> None:
        """Add the statistics s of one communication step of h (s); h is a whole number of internal steps."""
        w = float(round(h / s["internal_step_size_s"]))
        self.n += w
        for key in ("dte_12", "dte_34", "clutch_windup"):
            unit = "rad" if key == "clutch_windup" else "m"
            self.sums[f"{key}_sq"] = self.sums.get(f"{key}_sq", 0.0) + w * s[f"{key}_rms_{unit}"] ** 2
            self.sums[f"{key}_mean"] = self.sums.get(f"{key}_mean", 0.0) + w * s[f"{key}_mean_{unit}"]
        for key in ("contact_loss_fraction_12", "contact_loss_fraction_34", "overrun_fraction"):
            self.sums[key] = self.sums.get(key, 0.0) + w * s[key]
        self.f_max = [max(self.f_max[0], s["mesh_force_12_max_N"]), max(self.f_max[1], s["mesh_force_34_max_N"])]
        self.f_min = [min(self.f_min[0], s["mesh_force_12_min_N"]), min(self.f_min[1], s["mesh_force_34_min_N"])]

    def metrics(self, omega_h: float, p: Parameters) -> dict[str, float]:
        def rms_osc_mean(key: str) -> tuple[float, float, float]:
            ms = self.sums[f"{key}_sq"] / self.n
            mean = self.sums[f"{key}_mean"] / self.n
            return math.sqrt(ms), math.sqrt(max(ms - mean**2, 0.0)), mean

        r1, o1, m1 = rms_osc_mean("dte_12")
        r2, o2, m2 = rms_osc_mean("dte_34")
        rw, ow, mw = rms_osc_mean("clutch_windup")
        f1, f2 = p.derived.static_force_N
        row = {
            "omega_h": omega_h,
            "rms_dte1_um": r1 * 1e6, "odte1_um": o1 * 1e6, "kv1": self.f_max[0] / f1,
            "contact_loss1": self.sums["contact_loss_fraction_12"] / self.n,
            "rms_dte2_um": r2 * 1e6, "odte2_um": o2 * 1e6, "kv2": self.f_max[1] / f2,
            "contact_loss2": self.sums["contact_loss_fraction_34"] / self.n,
            "rms_windup_mrad": rw * 1e3, "osc_windup_mrad": ow * 1e3,
            "overrun": self.sums["overrun_fraction"] / self.n,
            "mean_dte1_um": m1 * 1e6, "mean_dte2_um": m2 * 1e6, "mean_windup_mrad": mw * 1e3,
            "min_force1_N": self.f_min[0], "max_force1_N": self.f_max[0],
            "min_force2_N": self.f_min[1], "max_force2_N": self.f_max[1],
        }
        return row


SWEEP_COLUMNS = tuple(c for c in METRIC_COLUMNS if not c.startswith("back_contact")) + ("omega_rigid_error",)


def _split_inertias_kgm2(p: Parameters) -> tuple[float, float]:
    """Rigid-body inertias (kg m^2) referred to gear 1: upstream (gears 1, 2, c1) and downstream (c2, gears 3, 4)."""
    inertia = p.derived.inertia_kgm2
    r2 = p.teeth_1 / p.teeth_2
    r4 = r2 * p.teeth_3 / p.teeth_4
    ratios = (1.0, r2, r2, r2, r2, r4)
    referred = [i * r * r for i, r in zip(inertia, ratios)]
    return sum(referred[:3]), sum(referred[3:])


def _speed_change_pulse(n_steps: int) -> np.ndarray:
    """Hann-window weights (sum 1) of a torque pulse over n_steps communication steps.

    A Hann pulse of length T has spectral zeros at 2 pi k / T for k >= 2, so a
    length of two periods of the lowest elastic mode changes the rigid-body
    speed without leaving that lightly damped mode ringing.
    """
    w = 1.0 - np.cos(2.0 * np.pi * (np.arange(n_steps) + 0.5) / n_steps)
    return w / w.sum()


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
    exact through I_eff d omega/dt = T_D - r_4 T_L) lasting
    speed_change_low_mode_periods periods of the lowest elastic mode; a PI
    governor (governor_time_constant_s) holds the speed. Then
    transient_periods (first point: first_transient_periods) mesh periods are
    dropped and record_periods recorded, periods_per_communication_step per doStep.
    """
    from ..eigen import modes

    v = pack(p)
    omega_n = p.derived.omega_n_rad_s
    z1 = p.teeth_1
    inertia_up, inertia_down = _split_inertias_kgm2(p)
    low_mode_period = 2.0 * math.pi / modes(p).modes[0].omega_rad_s
    governor = Governor(effective_inertia_kgm2(v), p.torque_drive_Nm)
    tau = settings["governor_time_constant_s"]
    torque_load = p.derived.torque_load_Nm
    ratio_14 = p.derived.overall_ratio  # gear-1 speed over gear-4 speed: a gear-4 torque refers as T / ratio_14
    rows, state = checkpoint.load()
    fmu.reset()
    fmu.initialize(start_values(p, omega_h_points[0] * omega_n / z1))
    read_stats, read_omega = RealReader(fmu, STAT_OUTPUTS), RealReader(fmu, ("omega_rigid_rad_s",))
    set_torques = RealWriter(fmu, ("torque_drive_Nm", "torque_load_Nm"))
    set_drive, set_load = RealWriter(fmu, ("torque_drive_Nm",)), RealWriter(fmu, ("torque_load_Nm",))
    if state is None:
        checkpoint.start()
        rows = []
    else:
        _restore(fmu, governor, state)
    k = settings["periods_per_communication_step"]
    for i in range(len(rows), len(omega_h_points)):
        omega_h = float(omega_h_points[i])
        omega_ref = omega_h * omega_n / z1
        h = k * 2.0 * math.pi / (omega_h * omega_n)
        omega = float(read_omega()[0])
        if i > 0:
            # both sides of the clutch accelerate together: the clutch torque stays, its mode stays quiet
            n_pulse = max(1, math.ceil(settings["speed_change_low_mode_periods"] * low_mode_period / h))
            omega_start, delta = omega, omega_ref - omega
            planned = omega_start
            for weight in _speed_change_pulse(n_pulse):
                accel = delta * weight / h  # rad/s^2 over this step
                hold = governor.torque(planned, omega, tau, h)  # planned speed at the start of the step
                planned += delta * weight
                set_torques(hold + inertia_up * accel, torque_load - inertia_down * accel * ratio_14)
                fmu.step(h)
                omega = float(read_omega()[0])
            set_load(torque_load)
        transient = settings["first_transient_periods"] if i == 0 else settings["transient_periods"]
        window = _Window()
        n_transient = math.ceil(transient / k)
        n_record = math.ceil(settings["record_periods"] / k)
        for step in range(n_transient + n_record):
            set_drive(governor.torque(omega_ref, omega, tau, h))
            fmu.step(h)
            stats = read_stats.as_dict()
            omega = stats["omega_rigid_rad_s"]
            if step >= n_transient:
                window.add(stats, h)
        row = window.metrics(omega_h, p)
        row["omega_rigid_error"] = omega / omega_ref - 1.0
        rows.append(row)
        checkpoint.append([row], _resume_payload(fmu, governor, finished=i == len(omega_h_points) - 1), len(rows))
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
    from ..eigen import modes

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
    governor = Governor(inertia, p.torque_drive_Nm)
    rows, state = checkpoint.load()
    fmu.reset()
    fmu.initialize(start_values(p, w0))
    read_stats, set_drive = RealReader(fmu, STAT_OUTPUTS), RealWriter(fmu, ("torque_drive_Nm",))
    step0 = 0
    if state is None:
        checkpoint.start()
        rows = []
    else:
        _restore(fmu, governor, state)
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
            checkpoint.append(rows[saved:], _resume_payload(fmu, governor, step=step + 1, finished=last), len(rows))
            saved = len(rows)
            if on_chunk is not None and rows:
                on_chunk((step + 1) * h, rows[-1]["omega_h"])
    return rows
