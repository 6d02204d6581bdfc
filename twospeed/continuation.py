"""Periodic orbits of the discretized model: shooting, pseudo-arclength continuation, Floquet stability.

The discretized model is the RK4 map of MODEL.md's step grid. A periodic
response is a fixed point y = P(y; lam) of that map over one excitation period
- the common period of both meshes, ``q`` pair-12 mesh periods with
z_3/z_2 = p/q in lowest terms (16 for the standard set) - or over ``k`` such
periods for subharmonics. The orbit is solved in the 10 reduced coordinates of
:mod:`twospeed._shooting` (element deflections and rates): the rigid-body
angle and rate carry two multipliers exactly 1 that are no property of the
orbit, and leaving them out keeps Newton's matrix regular.

- **Shooting**: multiple shooting - the orbit is cut into segments (one per
  pair-12 mesh period by default) with unknown start states y_k, and Newton
  solves P_k(y_k) = y_{k+1} (cyclic) with the exact Jacobians of the discrete
  map (:func:`twospeed._shooting.chain_segments` propagates the 10 x 10
  sensitivity through every RK4 stage). A single segment is single shooting,
  G(y) = P(y) - y; it fails on strongly unstable orbits (multipliers of 1e8 and
  more on the middle branches of the standard set), where the map over a whole
  period bends on scales far below any useful Newton step.
- **Continuation**: pseudo-arclength in omega_h (or any numeric field of
  :class:`~twospeed.parameters.Parameters`), with step-size control from the
  Newton iteration count; turning points are passed.
- **Stability**: the multipliers are the eigenvalues of the monodromy matrix
  dP/dy at the orbit; an orbit is stable when all lie inside the unit circle.
- **Bifurcations** between two points of a branch, located by bisection along
  the arclength: ``fold`` (omega_h turns back, a multiplier passes +1: the
  jumps of the sweeps), ``branch_point`` (a multiplier passes +1 without a
  fold), ``period_doubling`` (-1; the doubled-period branch is followed when
  asked) and ``neimark_sacker`` (a complex pair leaves the unit circle).
  The backlash and the one-way clutch make the map piecewise smooth: a
  multiplier may also jump across the circle at a grazing orbit; such events
  are classified the same way by the multiplier that left.

The step grid follows the sweeps: n = max(64, ceil(32 w_max / omega_m1)) steps
per pair-12 mesh period, so n is piecewise constant in omega_h. Each corrector
runs at the n of its predictor's omega_h (reported per orbit as
``steps_per_period``); across a change of n the branch moves by the RK4 error,
O(h^4).

The machinery is generic: any object with the :class:`PeriodicProblem` methods
can be continued; :class:`TransmissionProblem` is the six-body model and
:class:`BacklashOscillator` a single-degree-of-freedom check.
"""

from __future__ import annotations

import dataclasses
import json
import math
import platform
import time
from collections.abc import Hashable, Sequence
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, Protocol

import numpy as np
from scipy import sparse
from scipy.sparse.linalg import splu

from . import _kernels as K
from . import _shooting as S
from .equations import P_RB1, P_RB2, P_RB3, P_RB4, P_TD, P_TL, pack, static_state
from .metrics import METRIC_COLUMNS, new_statistics, point_metrics
from .parameters import FIELD_NAMES, Parameters

if TYPE_CHECKING:
    import pandas as pd

    from .sweep import SweepSettings

__all__ = [
    "BifurcationKind",
    "ShootingError",
    "PeriodicProblem",
    "TransmissionProblem",
    "BacklashOscillator",
    "ContinuationSettings",
    "OrbitPoint",
    "Bifurcation",
    "Branch",
    "ContinuationResult",
    "solve_orbit",
    "continue_branch",
    "continue_response",
    "floquet_multipliers",
    "to_reduced",
    "to_absolute",
    "SweepState",
    "sweep_states",
    "REDUCED_NAMES",
]

DENSE_SOLVE_MAX = 200
"""Largest bordered shooting system (unknowns) solved dense; larger ones are solved sparse."""

BifurcationKind = Literal["fold", "nonsmooth_fold", "branch_point", "period_doubling", "neimark_sacker"]
BIFURCATION_KINDS: tuple[str, ...] = ("fold", "nonsmooth_fold", "branch_point", "period_doubling", "neimark_sacker")

#: Reduced state names (element deflections, then rates).
REDUCED_NAMES: tuple[str, ...] = (
    "u12_m", "s1_rad", "windup_rad", "s2_rad", "u34_m",
    "du12_m_s", "ds1_rad_s", "dwindup_rad_s", "ds2_rad_s", "du34_m_s",
)


class ShootingError(RuntimeError):
    """Newton did not converge (or the integration blew up) while solving for a periodic orbit."""

    def __init__(self, message: str, *, parameter: float, iterations: int, residual: float):
        self.parameter = parameter
        self.iterations = iterations
        self.residual = residual
        super().__init__(message)


# ---- coordinates ---------------------------------------------------------------------------

def to_reduced(x: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The 10 reduced coordinates (deflections, rates) of an absolute 12-state x."""
    x = np.asarray(x, dtype=float)
    out = np.empty(S.N_REDUCED)
    for off_x, off_y in ((0, 0), (6, 5)):
        t = x[off_x:off_x + 6]
        out[off_y:off_y + 5] = (
            v[P_RB1] * t[0] - v[P_RB2] * t[1], t[1] - t[2], t[2] - t[3], t[3] - t[4], v[P_RB3] * t[4] - v[P_RB4] * t[5]
        )
    return out


def to_absolute(y: np.ndarray, v: np.ndarray, theta1: float = 0.0, omega1: float = 0.0) -> np.ndarray:
    """An absolute 12-state with the reduced coordinates y and gear 1 at angle theta1, speed omega1."""
    x = np.empty(12)
    for off_x, off_y, base in ((0, 0, theta1), (6, 5, omega1)):
        p = y[off_y:off_y + 5]
        x[off_x] = base
        x[off_x + 1] = (v[P_RB1] * base - p[0]) / v[P_RB2]
        x[off_x + 2] = x[off_x + 1] - p[1]
        x[off_x + 3] = x[off_x + 2] - p[2]
        x[off_x + 4] = x[off_x + 3] - p[3]
        x[off_x + 5] = (v[P_RB3] * x[off_x + 4] - p[4]) / v[P_RB4]
    return x


# ---- problems ------------------------------------------------------------------------------

class PeriodicProblem(Protocol):
    """What the continuation needs from a model: a period map with its Jacobian, scales and metrics."""

    dim: int
    parameter: str
    multiple: int
    segments: int
    """Shooting segments per orbit (1 = single shooting)."""
    parameter_scale: float
    """Unit of the parameter in the arclength norm: steps and tolerances in the parameter are relative to it."""

    def scale(self) -> np.ndarray:
        """Characteristic size of each state (its unit), for norms and tolerances."""

    def grid_key(self, lam: float) -> Hashable:
        """The discretization used at parameter lam (the map is smooth in lam for a fixed key)."""

    def evaluate(self, y: np.ndarray, lam: float, key: Hashable,
                 jacobian: bool) -> tuple[np.ndarray, np.ndarray | None]:
        """P(y; lam) over ``multiple`` periods and, if asked, dP/dy; raises ShootingError on blow-up."""

    def evaluate_segments(self, ys: np.ndarray, lam: float, key: Hashable,
                          jacobian: bool) -> tuple[np.ndarray, np.ndarray | None]:
        """Ends of the segments started at the rows of ys (segments x dim) and, if asked, their Jacobians."""

    def segment_starts(self, y: np.ndarray, lam: float, key: Hashable) -> np.ndarray:
        """The start states of all segments of the trajectory through y (segments x dim, row 0 = y)."""

    def metrics(self, y: np.ndarray, lam: float, key: Hashable) -> dict[str, float]:
        """Response metrics of the orbit through y."""

    def with_multiple(self, multiple: int) -> PeriodicProblem:
        """The same problem over ``multiple`` excitation periods."""


class TransmissionProblem:
    """The six-body model of MODEL.md at constant speed; the parameter is omega_h or a field of Parameters.

    Parameters
    ----------
    p: the parameter set (for parameter != "omega_h", its field value is the start only).
    parameter: "omega_h" or the name of a numeric field of :class:`Parameters`.
    omega_h: the fixed omega_h when continuing in another parameter.
    settings: the step-grid rule (SweepSettings: min_steps_per_period, steps_per_wmax_period,
        step_refinement, steps_per_period); when the parameter is not omega_h the step count is
        frozen at that of the start so that the map stays smooth in the parameter.
    multiple: excitation periods per orbit (1 = the common period of both meshes).
    segments_per_period: shooting segments per excitation period, a divisor of its pair-12 mesh periods
        (16 for the standard set). Multiple shooting keeps Newton's basin wide on strongly unstable
        orbits: one segment per mesh period (the default) grows a perturbation by |mu|^(1/16), not |mu|.
    """

    def __init__(self, p: Parameters | None = None, *, parameter: str = "omega_h", omega_h: float | None = None,
                 settings: SweepSettings | None = None, multiple: int = 1, segments_per_period: int | None = None):
        from .sweep import StepGrid, SweepSettings

        p = Parameters() if p is None else p
        if parameter != "omega_h" and parameter not in FIELD_NAMES:
            raise ValueError(f"parameter = {parameter!r} is not allowed; allowed: omega_h, {', '.join(FIELD_NAMES)}")
        if parameter in ("clutch_law", "teeth_1", "teeth_2", "teeth_3", "teeth_4"):
            raise ValueError(f"parameter = {parameter!r} is not continuous; allowed: omega_h or a real-valued field")
        if parameter != "omega_h" and omega_h is None:
            raise ValueError("omega_h = None: give the fixed omega_h when continuing in another parameter")
        if multiple < 1:
            raise ValueError(f"multiple = {multiple} is out of range; allowed: >= 1")
        self.params = p
        self.parameter = parameter
        self.omega_h = omega_h
        self.settings = SweepSettings() if settings is None else settings
        self.multiple = int(multiple)
        self.dim = S.N_REDUCED
        self._grid = StepGrid(p, self.settings)
        ratio = Fraction(p.teeth_3, p.teeth_2)
        self.common_periods = ratio.denominator
        self.mesh_ratio = float(ratio)
        per_period = self.common_periods if segments_per_period is None else int(segments_per_period)
        if per_period < 1 or self.common_periods % per_period:
            raise ValueError(f"segments_per_period = {segments_per_period} is out of range; allowed: a divisor "
                             f"of the {self.common_periods} mesh periods of the excitation period")
        self.segments_per_period = per_period
        self.segments = per_period * self.multiple
        start = 1.0 if parameter == "omega_h" else abs(float(getattr(p, parameter)))
        self.parameter_scale = start if start > 0.0 else 1.0
        self._fixed_n = None if parameter == "omega_h" else self._grid.steps_per_period(omega_h)
        self._cache: dict[float, tuple[Parameters, np.ndarray, np.ndarray, np.ndarray, dict[int, np.ndarray]]] = {}
        self._scale = self._make_scale(p)

    # -- model at a parameter value
    def parameters_at(self, lam: float) -> Parameters:
        if self.parameter == "omega_h":
            return self.params
        value = float(lam)
        return self.params.replace(**{self.parameter: value})

    def _model(self, lam: float):
        key = 0.0 if self.parameter == "omega_h" else float(lam)
        if key not in self._cache:
            if len(self._cache) > 8:
                self._cache.clear()
            p = self.parameters_at(lam)
            v = pack(p)
            self._cache[key] = (p, v, {})
        return self._cache[key]

    def _table(self, lam: float, n: int) -> np.ndarray:
        p, v, tables = self._model(lam)
        if n not in tables:
            tables[n] = K.excitation_table(n, self.common_periods, self.mesh_ratio, v)
        return tables[n]

    def omega_h_at(self, lam: float) -> float:
        return float(lam) if self.parameter == "omega_h" else float(self.omega_h)

    @staticmethod
    def _make_scale(p: Parameters) -> np.ndarray:
        d = p.derived
        k01, k02 = d.mean_stiffness_N_per_m
        f1, f2 = d.static_force_N
        t = d.clutch_torque_static_Nm
        pos = np.array([
            max(f1 / k01, p.backlash_half_1_m, 1e-9),
            t / d.shaft_stiffness_Nm_per_rad[0],
            t / p.clutch_stiffness_Nm_per_rad,
            t / d.shaft_stiffness_Nm_per_rad[1],
            max(f2 / k02, p.backlash_half_2_m, 1e-9),
        ])
        return np.concatenate([pos, pos * d.omega_n_rad_s])

    def scale(self) -> np.ndarray:
        return self._scale

    def grid_key(self, lam: float) -> int:
        if self._fixed_n is not None:
            return self._fixed_n
        return self._grid.steps_per_period(float(lam))

    def steps_per_orbit(self, n: int) -> int:
        return self.common_periods * n * self.multiple

    def evaluate(self, y, lam, key, jacobian):
        p, v, _ = self._model(lam)
        n = int(key)
        omega_m1 = self.omega_h_at(lam) * p.derived.omega_n_rad_s
        h = 2.0 * math.pi / (n * omega_m1)
        out = np.array(y, dtype=float)
        sens = np.eye(self.dim) if jacobian else np.empty((self.dim, 0))
        code = S.chain_period(out, self._table(lam, n), 0, self.steps_per_orbit(n), h, omega_m1,
                              omega_m1 * self.mesh_ratio, v, sens, self.dim if jacobian else 0)
        if code < 0:
            raise ShootingError(
                f"integration blew up at step {-code - 1} of the period ({self.parameter} = {lam:.6g})",
                parameter=float(lam), iterations=0, residual=math.inf)
        return out, (sens if jacobian else None)

    def _segment_run(self, lam: float, key: Hashable) -> tuple[float, float, int]:
        p = self._model(lam)[0]
        n = int(key)
        omega_m1 = self.omega_h_at(lam) * p.derived.omega_n_rad_s
        return omega_m1, 2.0 * math.pi / (n * omega_m1), self.steps_per_orbit(n) // self.segments

    def evaluate_segments(self, ys, lam, key, jacobian):
        _, v, _ = self._model(lam)
        omega_m1, h, steps = self._segment_run(lam, key)
        out = np.array(ys, dtype=float)
        m = out.shape[0]
        sens = np.repeat(np.eye(self.dim)[None], m, axis=0) if jacobian else np.empty((m, self.dim, 0))
        code = S.chain_segments(out, self._table(lam, int(key)), steps, h, omega_m1, omega_m1 * self.mesh_ratio,
                                v, sens, self.dim if jacobian else 0)
        if code < 0:
            raise ShootingError(
                f"integration blew up at step {-code - 1} of the period ({self.parameter} = {lam:.6g})",
                parameter=float(lam), iterations=0, residual=math.inf)
        return out, (sens if jacobian else None)

    def segment_starts(self, y, lam, key):
        _, v, _ = self._model(lam)
        omega_m1, h, steps = self._segment_run(lam, key)
        out = np.empty((self.segments, self.dim))
        out[0] = y
        cur = np.array(y, dtype=float)
        no_sens = np.empty((self.dim, 0))
        tab = self._table(lam, int(key))
        for k in range(1, self.segments):
            S.chain_period(cur, tab, (k - 1) * steps, steps, h, omega_m1, omega_m1 * self.mesh_ratio, v, no_sens, 0)
            out[k] = cur
        return out

    def absolute_state(self, y: np.ndarray, lam: float) -> np.ndarray:
        return to_absolute(y, self._model(lam)[1])

    def metrics(self, y, lam, key):
        p, v, _ = self._model(lam)
        n = int(key)
        omega_h = self.omega_h_at(lam)
        omega_m1 = omega_h * p.derived.omega_n_rad_s
        h = 2.0 * math.pi / (n * omega_m1)
        x = to_absolute(y, v)
        stats = new_statistics()
        code = K.integrate_point(x, self._table(lam, n), 0, h, omega_m1, omega_m1 * self.mesh_ratio, 0,
                                 self.steps_per_orbit(n), v[P_TD], v[P_TL], v, stats)
        if code < 0:
            raise ShootingError(f"integration blew up computing metrics ({self.parameter} = {lam:.6g})",
                                parameter=float(lam), iterations=0, residual=math.inf)
        row = point_metrics(stats, p, omega_h)
        if self.parameter != "omega_h":
            row[self.parameter] = float(lam)
        row["steps_per_period"] = n
        return row

    def history(self, y: np.ndarray, lam: float, key: Hashable | None = None, periods: int | None = None) -> np.ndarray:
        """Absolute states after every step of the orbit through y (rows), ``periods`` orbit periods."""
        p, v, _ = self._model(lam)
        n = int(self.grid_key(lam) if key is None else key)
        omega_m1 = self.omega_h_at(lam) * p.derived.omega_n_rad_s
        h = 2.0 * math.pi / (n * omega_m1)
        steps = self.steps_per_orbit(n) * (1 if periods is None else periods)
        out = np.empty((steps, 12))
        x = to_absolute(y, v)
        K.integrate_history(x, self._table(lam, n), 0, h, omega_m1, omega_m1 * self.mesh_ratio, steps,
                            v[P_TD], v[P_TL], v, out)
        return out

    def initial_state(self, lam: float, transient_periods: int = 0) -> np.ndarray:
        """The reduced static state at lam, optionally after a transient of whole excitation periods."""
        p, v, _ = self._model(lam)
        y = to_reduced(static_state(p), v)
        if transient_periods > 0:
            one = self.with_multiple(1)
            key = self.grid_key(lam)
            for _ in range(transient_periods):
                y, _ = one.evaluate(y, lam, key, False)
        return y

    def with_multiple(self, multiple: int) -> TransmissionProblem:
        other = TransmissionProblem(self.params, parameter=self.parameter, omega_h=self.omega_h,
                                    settings=self.settings, multiple=multiple,
                                    segments_per_period=self.segments_per_period)
        other._cache = self._cache
        other._fixed_n = self._fixed_n
        return other

    def describe(self) -> dict[str, Any]:
        return {"model": "twospeed six-body transmission (reduced coordinates)", "parameter": self.parameter,
                "omega_h": self.omega_h, "multiple": self.multiple, "common_periods": self.common_periods,
                "segments_per_period": self.segments_per_period,
                "state_names": list(REDUCED_NAMES)}


class BacklashOscillator:
    """Single-degree-of-freedom backlash oscillator x'' + 2 zeta x' + f(x; b) = F_m + F_a cos(Omega tau).

    Dimensionless (tau = omega_n t, lengths in units of the stiffness-normalized force);
    the continuation parameter is Omega; one period is ``steps_per_period`` RK4 steps.
    Its metrics are the RMS and the oscillating RMS of x, max/min x and the contact-loss fraction.
    """

    parameter = "omega"

    def __init__(self, *, zeta: float = 0.05, backlash_half: float = 1.0, force_mean: float = 0.1,
                 force_amplitude: float = 0.02, steps_per_period: int = 128, multiple: int = 1):
        self.zeta = zeta
        self.backlash_half = backlash_half
        self.force_mean = force_mean
        self.force_amplitude = force_amplitude
        self.steps_per_period = int(steps_per_period)
        self.multiple = int(multiple)
        self.segments = self.multiple
        self.parameter_scale = 1.0
        self.dim = 2

    def scale(self) -> np.ndarray:
        return np.ones(2)

    def grid_key(self, lam: float) -> int:
        return self.steps_per_period

    def evaluate(self, y, lam, key, jacobian):
        out = np.array(y, dtype=float)
        sens = np.eye(2) if jacobian else np.empty((2, 0))
        for _ in range(self.multiple):
            code = S.oscillator_period(out, int(key), float(lam), self.zeta, self.backlash_half, self.force_mean,
                                       self.force_amplitude, sens, 2 if jacobian else 0)
            if code < 0:
                raise ShootingError(f"oscillator blew up (omega = {lam:.6g})", parameter=float(lam),
                                    iterations=0, residual=math.inf)
        return out, (sens if jacobian else None)

    def evaluate_segments(self, ys, lam, key, jacobian):
        one = self.with_multiple(1)
        ends = [one.evaluate(y, lam, key, jacobian) for y in ys]
        return np.array([e[0] for e in ends]), (np.array([e[1] for e in ends]) if jacobian else None)

    def segment_starts(self, y, lam, key):
        return np.array(self._period_starts(y, lam))

    def _period_samples(self, y, lam) -> np.ndarray:
        """x after every step of one period from y (plain Python, the same RK4 as the kernel)."""
        n = self.steps_per_period
        h = 2.0 * math.pi / (lam * n)
        x, v = float(y[0]), float(y[1])
        out = np.empty(n)
        c = 2.0 * self.zeta
        b = self.backlash_half

        def acc(t, xx, vv):
            return self.force_mean + self.force_amplitude * math.cos(lam * t) - c * vv - (xx - min(max(xx, -b), b))

        for i in range(n):
            t = i * h
            k1x, k1v = v, acc(t, x, v)
            k2x, k2v = v + 0.5 * h * k1v, acc(t + 0.5 * h, x + 0.5 * h * k1x, v + 0.5 * h * k1v)
            k3x, k3v = v + 0.5 * h * k2v, acc(t + 0.5 * h, x + 0.5 * h * k2x, v + 0.5 * h * k2v)
            k4x, k4v = v + h * k3v, acc(t + h, x + h * k3x, v + h * k3v)
            x += h / 6.0 * (k1x + 2 * k2x + 2 * k3x + k4x)
            v += h / 6.0 * (k1v + 2 * k2v + 2 * k3v + k4v)
            out[i] = x
        return out

    def metrics(self, y, lam, key):
        xs = np.concatenate([self._period_samples(yy, lam) for yy in self._period_starts(y, lam)])
        mean = float(xs.mean())
        return {
            "omega": float(lam),
            "rms_x": float(np.sqrt(np.mean(xs**2))),
            "osc_x": float(np.sqrt(np.mean((xs - mean) ** 2))),
            "max_x": float(xs.max()),
            "min_x": float(xs.min()),
            "contact_loss": float(np.mean(np.abs(xs) <= self.backlash_half)),
        }

    def _period_starts(self, y, lam):
        starts = [np.array(y, dtype=float)]
        one = self.with_multiple(1)
        for _ in range(self.multiple - 1):
            starts.append(one.evaluate(starts[-1], lam, self.steps_per_period, False)[0])
        return starts

    def with_multiple(self, multiple: int) -> BacklashOscillator:
        return BacklashOscillator(zeta=self.zeta, backlash_half=self.backlash_half, force_mean=self.force_mean,
                                  force_amplitude=self.force_amplitude, steps_per_period=self.steps_per_period,
                                  multiple=multiple)

    def describe(self) -> dict[str, Any]:
        return {"model": "single-DOF backlash oscillator", "zeta": self.zeta, "backlash_half": self.backlash_half,
                "force_mean": self.force_mean, "force_amplitude": self.force_amplitude,
                "steps_per_period": self.steps_per_period, "multiple": self.multiple}


# ---- settings and results ------------------------------------------------------------------

@dataclass(frozen=True)
class ContinuationSettings:
    """Pseudo-arclength procedure. Steps ds are in the weighted norm ds^2 = |dy/scale|^2 / dim + (dlam/L)^2.

    ``scale`` is the problem's state scale, dim the number of unknowns (all segment starts) and L its
    ``parameter_scale`` (1 for omega_h, the start value for other parameters), so steps are relative for
    parameters such as the clutch stiffness (1e8 N m/rad) or the backlash (5e-5 m)."""

    ds_initial: float = 0.01
    ds_min: float = 1e-5
    ds_max: float = 0.05
    dlam_max: float = 0.01
    """Largest change of the parameter per step, in units of parameter_scale (for omega_h: at least as fine
    as a 0.01 sweep)."""
    newton_tol: float = 1e-9
    """Convergence: max |P(y) - y| / scale below this."""
    max_newton: int = 12
    stagnation_ratio: float = 0.5
    """Newton gives up after three iterations in a row that do not cut the best residual by this factor."""
    target_newton: int = 4
    max_points: int = 4000
    locate_bifurcations: bool = True
    duplicate_event_tol: float = 1e-4
    """Events of one kind on one branch closer than this (relative to max(parameter_scale, |parameter|)) are
    one event."""
    bisection_steps: int = 10
    follow_period_doubling: bool = True
    max_multiple: int = 4
    """Largest period multiple followed after period doublings."""
    unit_tol: float = 1e-7
    """|mu| - 1 below this counts as on the unit circle (not unstable)."""
    corner_tol: float = 1e-6
    """A Newton iteration that stalls above newton_tol but below this is accepted, its orbit flagged non-smooth.

    The RK4 map is only piecewise smooth - and with the clutch damping switched off at d = 0 even
    discontinuous - where a stage point crosses a switching surface (backlash, clutch), so near such a
    crossing Newton can cycle at a residual of the size of the jump; 1e-6 of the static deflection is far
    below any metric's resolution."""
    hop_below: float = 0.0
    """When a failing step has been halved below this, hop past the corner (see ``hop_steps``); 0 = never.

    Off by default: on the standard set the corners where branches stop lead into grazing orbits whose
    multiplier grows without bound, so hopping doubled the cost without extending the coverage."""
    hop_steps: tuple[float, ...] = (1e-3, 3e-3, 1e-2)
    """Arclength steps tried, along the tangent and the secant, to pass a corner of the map."""
    stall_arclength: float = 2e-3
    """A branch whose last 30 orbits span less arclength than this is stopped (0 disables)."""
    max_turn_deg: float = 20.0
    """Largest angle between the tangents of consecutive orbits (weighted norm) where one of them is stable; a
    step that turns more is halved (down to turn_ds_min), so that the curve a sweep can follow is resolved where
    it bends (unstable orbits with huge multipliers bend everywhere in the state space; they are not refined)."""
    turn_ds_min: float = 1e-3
    fold_multiplier_tol: float = 0.1
    """A turning point is a ``fold`` when a real multiplier lies within this of +1 there; a turning point
    where the multiplier jumps across +1 (a corner of the piecewise-smooth map) is a ``nonsmooth_fold``."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.hop_below) and self.hop_below >= 0):
            raise ValueError(f"hop_below = {self.hop_below} is out of range; allowed: finite and >= 0")
        for name in ("ds_initial", "ds_min", "ds_max", "dlam_max", "newton_tol", "corner_tol",
                     "fold_multiplier_tol", "turn_ds_min"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} = {value} is out of range; allowed: finite and > 0")
        if not 0.0 < self.max_turn_deg <= 180.0:
            raise ValueError(f"max_turn_deg = {self.max_turn_deg} is out of range; allowed: 0 < angle <= 180")
        if not 0.0 < self.stagnation_ratio < 1.0:
            raise ValueError(f"stagnation_ratio = {self.stagnation_ratio} is out of range; allowed: 0 < r < 1")
        if self.ds_min > self.ds_max:
            raise ValueError(f"ds_min = {self.ds_min} is out of range; allowed: <= ds_max = {self.ds_max}")
        for name in ("max_newton", "target_newton", "max_points", "bisection_steps", "max_multiple"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} = {getattr(self, name)} is out of range; allowed: >= 1")


def floquet_multipliers(monodromy: np.ndarray) -> np.ndarray:
    """Eigenvalues of the monodromy matrix, largest modulus first."""
    mu = np.linalg.eigvals(monodromy)
    return mu[np.argsort(-np.abs(mu), kind="stable")]


@dataclass
class OrbitPoint:
    """One periodic orbit: parameter, reduced state at excitation phase 0, multipliers, metrics."""

    lam: float
    y: np.ndarray
    multipliers: np.ndarray
    tangent_lam: float
    """d lam / ds of the branch tangent at this point (changes sign at a fold)."""
    key: Hashable
    newton_iterations: int
    residual: float
    metrics: dict[str, float] = field(default_factory=dict)
    monodromy: np.ndarray | None = field(default=None, repr=False)
    tangent: np.ndarray | None = field(default=None, repr=False)
    smooth: bool = True
    """False when Newton stalled at a switching corner of the map (residual below corner_tol, above newton_tol)."""
    states: np.ndarray | None = field(default=None, repr=False)
    """Reduced states at the starts of the shooting segments (segments x dim; row 0 = y)."""

    @property
    def max_multiplier(self) -> float:
        return float(np.abs(self.multipliers[0]))

    def stable_with(self, unit_tol: float = 1e-7) -> bool:
        return bool(np.all(np.abs(self.multipliers) < 1.0 + unit_tol))

    @property
    def stable(self) -> bool:
        return self.stable_with()

    def counts(self, unit_tol: float = 1e-7) -> tuple[int, int, int]:
        """Multipliers outside the unit circle: (real > 1, real < -1, complex)."""
        mu = self.multipliers
        out = np.abs(mu) > 1.0 + unit_tol
        real = np.abs(mu.imag) <= 1e-10 * np.maximum(np.abs(mu), 1e-300)
        return (int(np.sum(out & real & (mu.real > 0))), int(np.sum(out & real & (mu.real < 0))),
                int(np.sum(out & ~real)))


@dataclass
class Bifurcation:
    """A located bifurcation: its kind, the branch it lies on and the orbit there."""

    kind: str
    branch: int
    point: OrbitPoint
    critical_multiplier: complex
    child_branch: int | None = None
    changes_stability: bool = True
    """Whether an orbit on one side is stable (a sweep can see it); False between two unstable orbits."""
    followed: bool = field(default=False, repr=False)

    @property
    def lam(self) -> float:
        return self.point.lam

    def row(self, parameter: str) -> dict[str, Any]:
        r = {"kind": self.kind, "branch": self.branch, parameter: self.point.lam,
             "critical_multiplier_re": float(np.real(self.critical_multiplier)),
             "critical_multiplier_im": float(np.imag(self.critical_multiplier)),
             "critical_multiplier_abs": float(abs(self.critical_multiplier)),
             "child_branch": self.child_branch, "changes_stability": self.changes_stability}
        r.update({k: v for k, v in self.point.metrics.items() if k != parameter})
        return r


@dataclass
class Branch:
    """A continued branch of periodic orbits (points in arclength order)."""

    index: int
    multiple: int
    parameter: str
    points: list[OrbitPoint]
    stop_reason: str = ""
    parent: int | None = None
    """Branch this one bifurcated from (period doubling), or None."""

    def column(self, name: str) -> np.ndarray:
        if name == self.parameter:
            return np.array([pt.lam for pt in self.points])
        return np.array([pt.metrics.get(name, math.nan) for pt in self.points])

    @property
    def lam(self) -> np.ndarray:
        return np.array([pt.lam for pt in self.points])

    @property
    def stable(self) -> np.ndarray:
        return np.array([pt.stable for pt in self.points], dtype=bool)

    def rows(self) -> list[dict[str, Any]]:
        out = []
        for i, pt in enumerate(self.points):
            r: dict[str, Any] = {"branch": self.index, "point": i, "period_multiple": self.multiple,
                                 self.parameter: pt.lam}
            r.update({k: v for k, v in pt.metrics.items() if k != self.parameter})
            n_plus, n_minus, n_complex = pt.counts()
            r.update({
                "stable": pt.stable, "max_multiplier": pt.max_multiplier,
                "multiplier1_re": float(pt.multipliers[0].real), "multiplier1_im": float(pt.multipliers[0].imag),
                "unstable_real_plus": n_plus, "unstable_real_minus": n_minus, "unstable_complex": n_complex,
                "tangent_lam": pt.tangent_lam, "newton_iterations": pt.newton_iterations, "residual": pt.residual,
                "smooth": pt.smooth,
            })
            out.append(r)
        return out

    def to_dataframe(self) -> pd.DataFrame:
        import pandas as pd

        return pd.DataFrame(self.rows())


@dataclass
class ContinuationResult:
    """Every branch and bifurcation of one continuation run."""

    problem: Any
    settings: ContinuationSettings
    branches: list[Branch]
    bifurcations: list[Bifurcation]
    wall_time_s: float = math.nan
    evaluations: int = 0

    @property
    def parameter(self) -> str:
        return self.problem.parameter

    def to_dataframe(self) -> pd.DataFrame:
        """One row per orbit of every branch (column ``branch``), metrics, multipliers, stability."""
        import pandas as pd

        rows = [r for b in self.branches for r in b.rows()]
        df = pd.DataFrame(rows)
        if rows:
            lead = ["branch", "point", "period_multiple", self.parameter]
            metric = [c for c in METRIC_COLUMNS if c in df.columns and c not in lead]
            rest = [c for c in df.columns if c not in lead and c not in metric]
            df = df[lead + metric + rest]
        return df

    def bifurcation_table(self) -> pd.DataFrame:
        import pandas as pd

        return pd.DataFrame([b.row(self.parameter) for b in self.bifurcations])

    def metadata(self) -> dict[str, Any]:
        from .results import library_version

        meta: dict[str, Any] = {
            "library": "twospeed",
            "version": library_version(),
            "python": platform.python_version(),
            "method": "shooting on the RK4 map (exact Jacobian), pseudo-arclength continuation, Floquet multipliers",
            "problem": self.problem.describe() if hasattr(self.problem, "describe") else {},
            "continuation": dataclasses.asdict(self.settings),
            "wall_time_s": self.wall_time_s,
            "period_map_evaluations": self.evaluations,
            "branches": [{"index": b.index, "period_multiple": b.multiple, "points": len(b.points),
                          "parent": b.parent, "stop_reason": b.stop_reason,
                          f"{self.parameter}_min": float(b.lam.min()) if b.points else None,
                          f"{self.parameter}_max": float(b.lam.max()) if b.points else None}
                         for b in self.branches],
            "bifurcations": [_jsonable(b.row(self.parameter)) for b in self.bifurcations],
        }
        prob = self.problem
        if isinstance(prob, TransmissionProblem):
            meta["parameters"] = prob.params.to_dict()
            meta["derived"] = dataclasses.asdict(prob.params.derived)
            meta["step_grid"] = dataclasses.asdict(prob.settings)
        return meta

    def to_json(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(_jsonable(self.metadata()), indent=2))
        return path

    def to_csv(self, path: str | Path) -> Path:
        """Write the orbit table to path, the bifurcations beside it (``*_bifurcations.csv``) and a JSON sidecar."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        self.to_dataframe().to_csv(path, index=False, float_format="%.10g")
        self.bifurcation_table().to_csv(path.with_name(path.stem + "_bifurcations.csv"), index=False,
                                        float_format="%.10g")
        self.to_json(path.with_suffix(".json"))
        return path

    def stable_segments(self, branch: Branch) -> list[slice]:
        """Runs of consecutive stable points of a branch."""
        st = branch.stable
        out, start = [], None
        for i, s in enumerate(st):
            if s and start is None:
                start = i
            if not s and start is not None:
                out.append(slice(start, i))
                start = None
        if start is not None:
            out.append(slice(start, len(st)))
        return out


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, (np.floating, float)):
        f = float(obj)
        return f if math.isfinite(f) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, complex):
        return [obj.real, obj.imag]
    return obj


# ---- the solver ----------------------------------------------------------------------------

class _Solver:
    """Newton correctors and tangents of the multiple-shooting system in scaled coordinates (one per problem).

    Unknowns z = (u_0, ..., u_{m-1}, lam) with u_k = y_k / scale the start of segment k; residual
    G_k = P_k(y_k) - y_{k+1} (y_m = y_0), so for m = 1 it is single shooting's P(y) - y. The monodromy
    matrix is the product of the segment Jacobians.
    """

    def __init__(self, problem: PeriodicProblem, settings: ContinuationSettings):
        self.pb = problem
        self.s = settings
        self.sigma = np.asarray(problem.scale(), dtype=float)
        self.dim = problem.dim
        self.segments = int(problem.segments)
        self.size = self.segments * self.dim
        self.lam_scale = float(problem.parameter_scale)
        self.evaluations = 0
        # sparsity pattern of the bordered system: J_k blocks, -I on the cyclic superdiagonal, border
        n, m = self.dim, self.segments
        k, i, j = np.meshgrid(np.arange(m), np.arange(n), np.arange(n), indexing="ij")
        diag = np.arange(self.size)
        shifted = (diag + n) % self.size
        last = np.full(self.size + 1, self.size)
        self._rows = np.concatenate([(k * n + i).ravel(), diag, diag, last])
        self._cols = np.concatenate([(k * n + j).ravel(), shifted, np.full(self.size, self.size),
                                     np.arange(self.size + 1)])
        self._dense = self.size + 1 <= DENSE_SOLVE_MAX
        self._flat = self._rows * (self.size + 1) + self._cols

    # scaled residual and its derivatives
    def residual(self, u: np.ndarray, lam: float, key: Hashable, jacobian: bool):
        """G(u, lam) (size,) and, if asked, the scaled segment Jacobians (segments, dim, dim)."""
        ys = u.reshape(self.segments, self.dim) * self.sigma
        ends, jacs = self.pb.evaluate_segments(ys, lam, key, jacobian)
        self.evaluations += 1
        g = ((ends - np.roll(ys, -1, axis=0)) / self.sigma).ravel()
        if jacs is not None:
            jacs = jacs * self.sigma[None, None, :] / self.sigma[None, :, None]
        return g, jacs

    def residual_lam(self, u: np.ndarray, lam: float, key: Hashable, g0: np.ndarray) -> np.ndarray:
        d = 1e-7 * max(self.lam_scale, abs(lam))
        g1, _ = self.residual(u, lam + d, key, False)
        return (g1 - g0) / d

    def bordered(self, blocks: np.ndarray, g_lam: np.ndarray, row: np.ndarray) -> np.ndarray | sparse.csc_matrix:
        """[dG/du, dG/dlam; row]: J_k on the block diagonal, -I on the cyclic superdiagonal.

        Dense up to DENSE_SOLVE_MAX unknowns (LAPACK is faster there), sparse above (long subharmonics).
        """
        data = np.concatenate([blocks.ravel(), np.full(self.size, -1.0), g_lam, row])
        if self._dense:
            # bincount sums duplicates: with one segment, J and -I share the diagonal
            a = np.bincount(self._flat, weights=data, minlength=(self.size + 1) ** 2)
            return a.reshape(self.size + 1, self.size + 1)
        return sparse.csc_matrix((data, (self._rows, self._cols)), shape=(self.size + 1, self.size + 1))

    @staticmethod
    def solve(a: np.ndarray | sparse.csc_matrix, b: np.ndarray) -> np.ndarray:
        if isinstance(a, np.ndarray):
            return np.linalg.solve(a, b)
        try:
            return splu(a).solve(b)
        except RuntimeError as exc:  # SuperLU: "Factor is exactly singular"
            raise np.linalg.LinAlgError(str(exc)) from exc

    def monodromy(self, blocks: np.ndarray) -> np.ndarray:
        """The scaled monodromy matrix J_{m-1} ... J_0."""
        out = blocks[0]
        for b in blocks[1:]:
            out = b @ out
        return out

    def weights(self) -> np.ndarray:
        w = np.full(self.size + 1, 1.0 / self.size)
        w[-1] = 1.0 / self.lam_scale**2
        return w

    def norm(self, t: np.ndarray) -> float:
        return float(np.sqrt(np.sum(self.weights() * t * t)))

    def z_of(self, pt: OrbitPoint) -> np.ndarray:
        """The point's scaled unknowns; segment starts integrated from pt.y when the point has none (or has
        another problem's, e.g. a period doubling's parent orbit)."""
        if pt.states is None:
            pt.states = self.pb.segment_starts(pt.y, pt.lam, pt.key)
        states = pt.states if pt.states.shape[0] == self.segments else self.pb.segment_starts(pt.y, pt.lam, pt.key)
        return np.concatenate([(states / self.sigma).ravel(), [pt.lam]])

    def starts(self, y: np.ndarray, lam: float, key: Hashable) -> np.ndarray:
        """Scaled segment starts of the trajectory through y."""
        return (self.pb.segment_starts(y, lam, key) / self.sigma).ravel()

    def _damped_newton(self, z0: np.ndarray, evaluate, solve) -> tuple[np.ndarray, Any, int, float]:
        """Newton from z0 with step halving; returns (z, payload, iterations, residual) of the best iterate.

        ``evaluate(z) -> (residual, payload)``, ``solve(z, payload) -> Newton step``. Steps that raise the
        residual are halved (up to 4 times): the map is only piecewise smooth (contact and clutch switching
        at the stage points), and a full step can overshoot a kink. Near a grazing orbit those kinks are
        dense in the unstable direction and Newton converges only linearly, so the iteration stops when the
        residual has not dropped by ``settings.stagnation_ratio`` for three iterations (or at max_newton).
        """
        z = np.array(z0, dtype=float)
        res, payload = evaluate(z)
        best = (res, z, payload)
        since = 0
        it = 0
        while math.isfinite(res) and res >= self.s.newton_tol and it < self.s.max_newton:
            it += 1
            try:
                step = solve(z, payload)
            except np.linalg.LinAlgError:
                break
            alpha = 1.0
            for _ in range(5):
                z_try = z - alpha * step
                try:
                    res_try, payload_try = evaluate(z_try)
                except ShootingError:
                    res_try = math.inf
                if res_try < res or alpha < 0.1:
                    break
                alpha *= 0.5
            if not math.isfinite(res_try):
                res = res_try
                break
            z, res, payload = z_try, res_try, payload_try
            since = 0 if res < self.s.stagnation_ratio * best[0] else since + 1
            if res < best[0]:
                best = (res, z, payload)
            if since >= 3:
                break  # stagnating (a corner of the map, or no orbit nearby)
        return best[1], best[2], it, best[0]

    def _accept(self, res: float) -> bool:
        return math.isfinite(res) and res < self.s.corner_tol

    def newton_fixed(self, u: np.ndarray, lam: float, key: Hashable):
        """Natural-parameter Newton at fixed lam; returns (u, scaled segment Jacobians, iterations, residual)."""

        def evaluate(u_):
            g_, jacs_ = self.residual(u_, lam, key, True)
            return float(np.max(np.abs(g_))), (g_, jacs_)

        fix_lam = np.zeros(self.size + 1)
        fix_lam[-1] = 1.0

        def step(u_, pl):
            a = self.bordered(pl[1], np.zeros(self.size), fix_lam)
            return self.solve(a, np.concatenate([pl[0], [0.0]]))[:-1]

        u, (g, jacs), it, res = self._damped_newton(u, evaluate, step)
        if self._accept(res):
            return u, jacs, it, res
        raise ShootingError(
            f"Newton did not converge at {self.pb.parameter} = {lam:.8g}: max |P(y) - y|/scale = {res:.3g} "
            f"after {it} iterations (tolerance {self.s.newton_tol:g})",
            parameter=float(lam), iterations=it, residual=res)

    def corrector(self, u_p: np.ndarray, lam_p: float, t: np.ndarray, key: Hashable):
        """Pseudo-arclength Newton from the predictor; returns (u, lam, Jacobians, G_lam, iterations, residual)."""
        row = self.weights() * t
        z_p = np.concatenate([u_p, [lam_p]])
        n = self.size

        def evaluate(z_):
            g_, jacs_ = self.residual(z_[:n], z_[n], key, True)
            con_ = float(row @ (z_ - z_p))
            return max(float(np.max(np.abs(g_))), abs(con_)), (g_, jacs_, con_)

        g_lam_first: list[np.ndarray] = []

        def solve(z_, pl):
            # dG/dlam (a finite difference) is taken at the first iterate only: a chord in that one column
            g_, jacs_, con_ = pl
            if not g_lam_first:
                g_lam_first.append(self.residual_lam(z_[:n], z_[n], key, g_))
            a = self.bordered(jacs_, g_lam_first[0], row)
            return self.solve(a, np.concatenate([g_, [con_]]))

        z, (g, jacs, _), it, res = self._damped_newton(z_p, evaluate, solve)
        if self._accept(res):
            return z[:n], z[n], jacs, self.residual_lam(z[:n], z[n], key, g), it, res
        raise ShootingError(
            f"pseudo-arclength corrector did not converge near {self.pb.parameter} = {lam_p:.8g}: "
            f"max |P(y) - y|/scale = {res:.3g} after {it} iterations",
            parameter=float(lam_p), iterations=it, residual=res)

    def tangent(self, blocks: np.ndarray, g_lam: np.ndarray, t_prev: np.ndarray | None,
                sign: float = 1.0) -> np.ndarray:
        """Unit tangent of the branch (null vector of [dG/du, dG/dlam]), oriented along t_prev or by sign."""
        row = np.zeros(self.size + 1)
        if t_prev is None:
            row[-1] = 1.0
        else:
            row = self.weights() * t_prev
        a = self.bordered(blocks, g_lam, row)
        rhs = np.zeros(self.size + 1)
        rhs[-1] = 1.0
        try:
            t = self.solve(a, rhs)
        except np.linalg.LinAlgError:
            t = np.linalg.lstsq(a if isinstance(a, np.ndarray) else a.toarray(), rhs, rcond=None)[0]
        t = t / self.norm(t)
        return sign * t if t_prev is None else t

    def tangent_at(self, z: np.ndarray, key: Hashable, t_prev: np.ndarray | None, sign: float = 1.0) -> np.ndarray:
        """The tangent at the scaled point z (two evaluations)."""
        g, jacs = self.residual(z[:-1], z[-1], key, True)
        return self.tangent(jacs, self.residual_lam(z[:-1], z[-1], key, g), t_prev, sign)

    def point(self, u, lam, blocks, key, it, res, tangent=None, metrics=True) -> OrbitPoint:
        states = u.reshape(self.segments, self.dim) * self.sigma
        mono = self.monodromy(blocks)
        jac_y = mono * self.sigma[:, None] / self.sigma[None, :]
        pt = OrbitPoint(lam=float(lam), y=states[0].copy(), multipliers=floquet_multipliers(jac_y),
                        tangent_lam=float(tangent[-1]) if tangent is not None else math.nan, key=key,
                        newton_iterations=it, residual=res, monodromy=jac_y, tangent=tangent,
                        smooth=bool(res < self.s.newton_tol), states=states)
        if metrics:
            pt.metrics = self.pb.metrics(pt.y, lam, key)
        return pt

    def correct_point(self, z_p: np.ndarray, t: np.ndarray, t_orient: np.ndarray | None = None,
                      key: Hashable | None = None):
        """Corrector on the step grid of the predictor's parameter (or on ``key``'s grid).

        The point keeps that grid even when the converged parameter lies just across a change of the step
        count n: re-correcting there can ping-pong between two grids on strongly unstable orbits.
        """
        key = self.pb.grid_key(z_p[-1]) if key is None else key
        u, lam, jacs, g_lam, it, res = self.corrector(z_p[:-1], z_p[-1], t, key)
        tan = self.tangent(jacs, g_lam, t if t_orient is None else t_orient)
        return self.point(u, lam, jacs, key, it, res, tangent=tan, metrics=False)

    def fixed_point(self, u: np.ndarray, lam: float, key: Hashable, t_orient: np.ndarray | None = None,
                    metrics: bool = True) -> OrbitPoint:
        """The orbit at fixed lam by Newton from the scaled starts u (with its tangent when t_orient is given)."""
        u, jacs, it, res = self.newton_fixed(u, lam, key)
        tan = None
        if t_orient is not None:
            g, _ = self.residual(u, lam, key, False)
            tan = self.tangent(jacs, self.residual_lam(u, lam, key, g), t_orient)
        return self.point(u, lam, jacs, key, it, res, tangent=tan, metrics=metrics)


def solve_orbit(problem: PeriodicProblem, y0: np.ndarray, lam: float, *, settings: ContinuationSettings | None = None,
                transient_periods: int = 0, metrics: bool = True) -> OrbitPoint:
    """The periodic orbit at fixed parameter lam by Newton shooting from y0 (after optional transient periods)."""
    settings = ContinuationSettings() if settings is None else settings
    solver = _Solver(problem, settings)
    key = problem.grid_key(lam)
    y = np.array(y0, dtype=float)
    for _ in range(transient_periods):
        y, _ = problem.evaluate(y, lam, key, False)
    return solver.fixed_point(solver.starts(y, lam, key), lam, key, metrics=metrics)


def _shift_defects(pt: OrbitPoint, multiple: int, sigma: np.ndarray) -> dict[int, np.ndarray]:
    """For each proper divisor d of ``multiple``: segment starts minus those d excitation periods later (scaled).

    Zero when the orbit repeats after d periods. Compared on the segment starts, not by integrating: a
    strongly unstable orbit would amplify its own residual beyond any tolerance.
    """
    states = pt.states
    if states is None or multiple == 1:
        return {}
    per_period = states.shape[0] // multiple
    return {d: ((states - np.roll(states, -d * per_period, axis=0)) / sigma).ravel()
            for d in range(1, multiple) if multiple % d == 0}


def _shorter_period(pt: OrbitPoint, multiple: int, sigma: np.ndarray, tol: float,
                    prev: OrbitPoint | None = None) -> int | None:
    """The smallest proper divisor d of ``multiple`` such that the orbit repeats after d excitation periods,
    or - with ``prev`` - such that the branch passed through such an orbit between prev and pt (the
    d-period defect reversed its direction through a near zero: a period doubling the branch crossed)."""
    now = _shift_defects(pt, multiple, sigma)
    before = _shift_defects(prev, multiple, sigma) if prev is not None else {}
    for d, a in now.items():
        if float(np.max(np.abs(a))) < tol:
            return d
        b = before.get(d)
        if b is not None and float(a @ b) < 0.0:
            diff = a - b
            theta = float(np.clip(-(b @ diff) / (diff @ diff), 0.0, 1.0))
            if np.linalg.norm(b + theta * diff) < 0.1 * max(np.linalg.norm(a), np.linalg.norm(b)):
                return d
    return None


def _copy_point(pt: OrbitPoint) -> OrbitPoint:
    return dataclasses.replace(pt, y=pt.y.copy(), metrics=dict(pt.metrics),
                               states=None if pt.states is None else pt.states.copy())


def _n_unstable(pt: OrbitPoint, unit_tol: float) -> int:
    return int(np.sum(np.abs(pt.multipliers) > 1.0 + unit_tol))


def _index(pt: OrbitPoint) -> int:
    """Sign of det(M - I) at an orbit (flips at every turning point of the orbit family)."""
    if pt.monodromy is None:
        return 0
    return int(np.sign(np.linalg.det(pt.monodromy - np.eye(pt.monodromy.shape[0]))))


def _events(a: OrbitPoint, b: OrbitPoint, unit_tol: float) -> list[str]:
    """Test functions between two points: 'fold' (d lam/ds changes sign), 'stability' (unstable count changes)."""
    kinds = []
    if a.tangent_lam * b.tangent_lam < 0.0:
        kinds.append("fold")
    if _n_unstable(a, unit_tol) != _n_unstable(b, unit_tol):
        kinds.append("stability")
    return kinds


def _is_fold_crossing(a: OrbitPoint, b: OrbitPoint, unit_tol: float) -> bool:
    """Whether the only change of stability between a and b is one real multiplier through +1."""
    if abs(_n_unstable(a, unit_tol) - _n_unstable(b, unit_tol)) != 1:
        return False
    kind, _ = _classify(a, b, True, unit_tol)
    return kind == "fold"


def _classify(lo: OrbitPoint, hi: OrbitPoint, fold: bool, unit_tol: float) -> tuple[str, complex]:
    """Kind and critical multiplier of a stability change between lo and hi (the multiplier that crossed)."""
    outside = hi if _n_unstable(hi, unit_tol) > _n_unstable(lo, unit_tol) else lo
    mu = outside.multipliers
    mu = mu[np.abs(mu) > 1.0 + unit_tol]
    crit = complex(mu[np.argmin(np.abs(mu))])
    if abs(crit.imag) > 1e-10 * abs(crit):
        return "neimark_sacker", crit
    if crit.real < 0.0:
        return "period_doubling", crit
    return ("fold" if fold else "branch_point"), crit


class _Continuer:
    def __init__(self, settings: ContinuationSettings):
        self.s = settings
        self.cos_turn = math.cos(math.radians(settings.max_turn_deg))
        self.branches: list[Branch] = []
        self.bifurcations: list[Bifurcation] = []
        self.solvers: dict[int, _Solver] = {}
        self.evaluations = 0

    def solver(self, problem: PeriodicProblem) -> _Solver:
        sid = id(problem)
        if sid not in self.solvers:
            self.solvers[sid] = _Solver(problem, self.s)
        return self.solvers[sid]

    def locate(self, solver: _Solver, a: OrbitPoint, b: OrbitPoint, ds: float, test: str) -> list[Bifurcation]:
        """Bisection along the arclength from a (tangent a.tangent) for the test ('fold' | 'stability').

        A change of stability between two unstable orbits (a second multiplier leaving the unit circle) is
        not refined: it is listed at b, within one step.
        """
        base = solver.z_of(a)
        lo, hi = 0.0, ds
        lo_pt, hi_pt = a, b
        refine = test == "fold" or a.stable_with(self.s.unit_tol) or b.stable_with(self.s.unit_tol)
        for _ in range(self.s.bisection_steps if refine else 0):
            mid = 0.5 * (lo + hi)
            try:
                pt = solver.correct_point(base + mid * a.tangent, a.tangent)
            except ShootingError:
                break
            if test in _events(a, pt, self.s.unit_tol):
                hi, hi_pt = mid, pt
            else:
                lo, lo_pt = mid, pt
        found = []
        if test == "fold" and _index(a) == _index(b):
            # d lam/ds changed sign but det(M - I) did not: no turning point of the orbit family, an artefact
            # of a corner of the map or of a change of the step count n between a and b
            return []
        at = hi_pt
        if at is b:
            at = _copy_point(b)
        at.metrics = solver.pb.metrics(at.y, at.lam, at.key)
        if test == "fold":
            # a turning point: a real multiplier passes +1 (fold), or jumps across it at a corner of the
            # piecewise-smooth map (nonsmooth_fold: a turning point where sweeps jump all the same)
            cands = [p.multipliers for p in (at, lo_pt, hi_pt)]
            best = None
            for mu in cands:
                real = mu[np.abs(mu.imag) <= 1e-10 * np.abs(mu)]
                if real.size:
                    c = complex(real[np.argmin(np.abs(real - 1.0))])
                    if best is None or abs(c - 1.0) < abs(best - 1.0):
                        best = c
            crit = best if best is not None else complex(at.multipliers[0])
            found.append(("fold" if abs(crit - 1.0) <= self.s.fold_multiplier_tol else "nonsmooth_fold", crit))
        else:
            kind, crit = _classify(lo_pt, hi_pt, False, self.s.unit_tol)
            found.append((kind, crit))
        changes = (_n_unstable(a, self.s.unit_tol) == 0) != (_n_unstable(b, self.s.unit_tol) == 0)
        return [Bifurcation(kind=k, branch=-1, point=at, critical_multiplier=c, changes_stability=changes)
                for k, c in found]

    def new_branch(self, problem: PeriodicProblem, first: OrbitPoint, lam_range: tuple[float, float], *,
                   both: bool = False, direction: float = 1.0, parent: int | None = None,
                   t_start: np.ndarray | None = None) -> Branch:
        """A branch through first: continued in one direction, or in both and joined (arclength order)."""
        branch = Branch(index=len(self.branches), multiple=problem.multiple, parameter=problem.parameter,
                        points=[], parent=parent)
        self.branches.append(branch)
        if not first.metrics:
            first.metrics = problem.metrics(first.y, first.lam, first.key)
        if both:
            back = self.run_branch(problem, _copy_point(first), lam_range, -direction, branch,
                                   None if t_start is None else -t_start)
            back_points = branch.points[::-1]
            for pt in back_points:
                if pt.tangent is not None:
                    pt.tangent = -pt.tangent
                pt.tangent_lam = -pt.tangent_lam
            branch.points = []
            reason_back = back
            reason = self.run_branch(problem, first, lam_range, direction, branch, t_start)
            branch.points = back_points[:-1] + branch.points
            branch.stop_reason = f"backward: {reason_back}; forward: {reason}"
        else:
            branch.stop_reason = self.run_branch(problem, first, lam_range, direction, branch, t_start)
        return branch

    def run_branch(self, problem: PeriodicProblem, first: OrbitPoint, lam_range: tuple[float, float],
                   direction: float, branch: Branch, t_start: np.ndarray | None = None) -> str:
        """Continue from first, appending to branch.points; returns why it stopped."""
        s = self.s
        solver = self.solver(problem)
        lo_lam, hi_lam = min(lam_range), max(lam_range)
        # tangent of the first point
        first.tangent = solver.tangent_at(solver.z_of(first), first.key, t_start, sign=direction)
        first.tangent_lam = float(first.tangent[-1])
        branch.points.append(first)
        stop_reason = ""
        ds = s.ds_initial
        cur = first
        hop_tried = False
        while len(branch.points) < s.max_points:
            t = cur.tangent
            step = min(ds, s.ds_max)
            if abs(t[-1]) * step > s.dlam_max * solver.lam_scale:
                step = s.dlam_max * solver.lam_scale / abs(t[-1])
            z_cur = solver.z_of(cur)
            nxt = self.step(solver, cur, z_cur, t, step, 3.0)
            if nxt is None:
                ds = 0.5 * step
                if ds < s.hop_below and not hop_tried:
                    # the step collapses at a corner of the map: hop past it along the tangent or the secant
                    hop_tried = True
                    nxt = self.hop(solver, cur, z_cur, branch.points)
                if nxt is None:
                    if ds < s.ds_min:
                        stop_reason = f"step size below ds_min at {problem.parameter} = {cur.lam:.6g}"
                        break
                    continue
            hop_tried = False
            if (step > s.turn_ds_min and (cur.stable_with(s.unit_tol) or nxt.stable_with(s.unit_tol))
                    and float(np.sum(solver.weights() * cur.tangent * nxt.tangent)) < self.cos_turn):
                ds = 0.5 * step  # a stable part turns too much in one step: resolve it (superharmonic wiggles)
                continue
            out = nxt.lam < lo_lam or nxt.lam > hi_lam
            if out:
                bound = hi_lam if nxt.lam > hi_lam else lo_lam
                frac = (bound - cur.lam) / (nxt.lam - cur.lam)
                z_guess = z_cur + frac * (solver.z_of(nxt) - z_cur)
                try:
                    nxt = solver.fixed_point(z_guess[:-1], bound, problem.grid_key(bound), t_orient=t, metrics=False)
                except ShootingError:
                    stop_reason = f"left the range at {problem.parameter} = {nxt.lam:.6g}"
                    break
            nxt.metrics = problem.metrics(nxt.y, nxt.lam, nxt.key)
            if s.locate_bifurcations:
                events = _events(cur, nxt, s.unit_tol)
                for test in events:
                    if test == "stability" and "fold" in events and _is_fold_crossing(cur, nxt, s.unit_tol):
                        continue  # the +1 crossing of the fold itself
                    for bif in self.locate(solver, cur, nxt, step, test):
                        bif.branch = branch.index
                        tol = s.duplicate_event_tol * max(solver.lam_scale, abs(bif.lam))
                        if not any(o.branch == bif.branch and o.kind == bif.kind and abs(o.lam - bif.lam) <= tol
                                   for o in self.bifurcations):
                            self.bifurcations.append(bif)
            branch.points.append(nxt)
            if out:
                stop_reason = f"reached {problem.parameter} = {nxt.lam:.6g}"
                break
            shorter = _shorter_period(nxt, problem.multiple, solver.sigma, 1e3 * s.newton_tol, prev=cur)
            if shorter is not None:
                what = "single-period" if shorter == 1 else f"period-{shorter}"
                stop_reason = f"rejoined the {what} branch at {problem.parameter} = {nxt.lam:.6g}"
                break
            ds = step * (1.5 if nxt.newton_iterations <= s.target_newton - 1
                         else (1.0 if nxt.newton_iterations <= s.target_newton + 1 else 0.6))
            if step < s.hop_below and nxt.newton_iterations <= s.target_newton + 1:
                ds = 2.0 * step  # recover quickly from a collapse at a corner
            cur = nxt
            # a branch that crawls (the multiplier grows without bound towards a grazing orbit) is given up
            pts = branch.points
            if len(pts) > 30 and s.stall_arclength > 0.0:
                z_a = solver.z_of(pts[-30])
                if solver.norm(z_cur - z_a) < s.stall_arclength:
                    stop_reason = (f"stalled at {problem.parameter} = {cur.lam:.6g} (30 orbits within arclength "
                                   f"{s.stall_arclength:g}; max |mu| = {cur.max_multiplier:.3g})")
                    break
        else:
            stop_reason = f"max_points = {s.max_points} reached"
        return stop_reason

    def step(self, solver: _Solver, cur: OrbitPoint, z_cur: np.ndarray, t: np.ndarray, step: float,
             max_ratio: float) -> OrbitPoint | None:
        """One predictor-corrector step of arclength ``step`` along t, or None.

        The corrector runs on the step grid of the predictor's parameter; when that fails and the grid
        differs from cur's (the map jumps where the step count n changes), on cur's grid: n is frozen across
        the change and the next step moves on to the new grid. A corrector that doubles back or lands more
        than ``max_ratio`` steps away (on another part of the curve) is rejected.
        """
        z_p = z_cur + step * t
        keys = [solver.pb.grid_key(z_p[-1])]
        if cur.key != keys[0]:
            keys.append(cur.key)
        for key in keys:
            try:
                nxt = solver.correct_point(z_p, t, key=key)
            except ShootingError:
                continue
            dz = solver.z_of(nxt) - z_cur
            if float(np.sum(solver.weights() * dz * t)) > 0.0 and solver.norm(dz) <= max_ratio * step:
                return nxt
        return None

    def hop(self, solver: _Solver, cur: OrbitPoint, z_cur: np.ndarray, points: list[OrbitPoint]) -> OrbitPoint | None:
        """Step past a corner of the piecewise-smooth map where the arclength step collapsed.

        Tries the tangent and the secant through the previous point with the steps of ``settings.hop_steps``;
        a point is accepted when the corrector converges (within corner_tol), lands near the predictor and
        does not lie on the part of the branch already traced. The point is flagged non-smooth.
        """
        dirs = [cur.tangent]
        if len(points) >= 2:
            z_prev = solver.z_of(points[-2])
            sec = z_cur - z_prev
            if solver.norm(sec) > 0.0:
                dirs.append(sec / solver.norm(sec))
        old = [solver.z_of(p) for p in points[-40:-1]]
        for d in self.s.hop_steps:
            for t in dirs:
                nxt = self.step(solver, cur, z_cur, t, d, 1.5)
                if nxt is None:
                    continue
                z = solver.z_of(nxt)
                if old and min(solver.norm(z - o) for o in old) < 0.5 * d:
                    continue
                # orient the tangent along the hop
                if float(np.sum(solver.weights() * nxt.tangent * (z - z_cur))) < 0.0:
                    nxt.tangent = -nxt.tangent
                    nxt.tangent_lam = -nxt.tangent_lam
                nxt.smooth = False
                return nxt
        return None

    def switch_period_doubling(self, problem: PeriodicProblem, bif: Bifurcation, lam_range) -> Branch | None:
        """Start and follow the doubled-period branch at a located period doubling."""
        if 2 * problem.multiple > self.s.max_multiple:
            return None
        at = bif.point
        mu, vecs = np.linalg.eig(at.monodromy)
        i = int(np.argmin(np.abs(mu + 1.0)))
        child = problem.with_multiple(2 * problem.multiple)
        solver = self.solver(child)
        z0 = solver.z_of(at)
        # the critical eigenvector, carried along the segments (it changes sign after each parent period)
        _, jacs = solver.residual(z0[:-1], at.lam, at.key, True)
        vecs_k = [np.real(vecs[:, i]) / solver.sigma]
        for k in range(solver.segments - 1):
            vecs_k.append(jacs[k] @ vecs_k[-1])
        t = np.concatenate([np.ravel(vecs_k), [0.0]])
        t /= solver.norm(t)
        for ds in (0.01, 0.03, 0.1):
            try:
                pt = solver.correct_point(z0 + ds * t, t)
            except ShootingError:
                continue
            if _shorter_period(pt, child.multiple, solver.sigma, 1e-6) is None:
                if _on_known_branch(self.branches, pt.lam, child.multiple, pt.y, solver.sigma, exact=True):
                    return None  # the doubled branch is already followed (e.g. from its other end)
                pt.metrics = child.metrics(pt.y, pt.lam, pt.key)
                # both ways from the first orbit: back to this doubling (the corrector may land well away from
                # it) and on; each stops where it passes through a single-period orbit
                branch = self.new_branch(child, pt, lam_range, both=True, parent=bif.branch, t_start=t)
                bif.child_branch = branch.index
                return branch
        return None


def continue_branch(problem: PeriodicProblem, start: OrbitPoint | np.ndarray, lam_start: float, lam_stop: float, *,
                    settings: ContinuationSettings | None = None, transient_periods: int = 0) -> ContinuationResult:
    """Continue the branch through the orbit at lam_start (given or solved from a state) towards lam_stop.

    The branch runs until it leaves [min(lam_start, lam_stop), max(...)] (its last point lies on the bound),
    through any folds on the way. Located period doublings start doubled-period branches when
    ``settings.follow_period_doubling`` (up to ``settings.max_multiple``).
    """
    settings = ContinuationSettings() if settings is None else settings
    t0 = time.perf_counter()
    runner = _Continuer(settings)
    if isinstance(start, OrbitPoint):
        first = start
    else:
        first = solve_orbit(problem, np.asarray(start, dtype=float), lam_start, settings=settings,
                            transient_periods=transient_periods, metrics=False)
    lam_range = (lam_start, lam_stop)
    direction = 1.0 if lam_stop >= lam_start else -1.0
    runner.new_branch(problem, first, lam_range, direction=direction)
    _follow_doublings(runner, problem, lam_range)
    evaluations = sum(sv.evaluations for sv in runner.solvers.values())
    return ContinuationResult(problem=problem, settings=settings, branches=runner.branches,
                              bifurcations=runner.bifurcations, wall_time_s=time.perf_counter() - t0,
                              evaluations=evaluations)


def _follow_doublings(runner: _Continuer, problem: PeriodicProblem, lam_range) -> None:
    """Follow the doubled-period branch of every located period doubling not yet covered (cascades included)."""
    if not runner.s.follow_period_doubling:
        return
    done = 0
    while done < len(runner.bifurcations):
        bif = runner.bifurcations[done]
        done += 1
        if bif.kind != "period_doubling" or bif.followed or _lands_on_child(runner, bif):
            continue
        bif.followed = True
        parent = runner.branches[bif.branch]
        runner.switch_period_doubling(problem.with_multiple(parent.multiple), bif, lam_range)


def _lands_on_child(runner: _Continuer, bif: Bifurcation) -> bool:
    """Whether a doubled branch already followed ends at this period doubling."""
    for b in runner.branches:
        if b.parent == bif.branch and b.points and b.multiple == 2 * runner.branches[bif.branch].multiple:
            if abs(b.points[-1].lam - bif.lam) < 5e-3 and "rejoined" in b.stop_reason:
                return True
    return False


# ---- sweeps as seeds and references --------------------------------------------------------

@dataclass
class SweepState:
    """A sweep point with the reduced state it ended in, shifted on to excitation phase 0."""

    omega_h: float
    y: np.ndarray
    row: dict[str, float]
    period_multiple: int | None = None
    """Smallest k in (1, 2, 4) with |P_k(y) - y|/scale below the periodicity tolerance, else None."""
    periodicity_residual: float = math.inf


def sweep_states(p: Parameters | None = None, direction: str = "up", *, settings: SweepSettings | None = None,
                 periodicity_tol: float = 1e-3, multiples: Sequence[int] = (1, 2, 4)) -> list[SweepState]:
    """Run a sweep exactly as :func:`twospeed.sweep.sweep` and keep every point's end state.

    Each state is integrated on (a copy) to the next start of the excitation table so it is directly an
    initial guess of :func:`solve_orbit`; ``period_multiple`` tells whether the sweep point looks periodic.
    """
    from .sweep import StepGrid, SweepSettings, _initial_carry, _run_point

    p = Parameters() if p is None else p
    settings = SweepSettings() if settings is None else settings
    grid = StepGrid(p, settings)
    problem = TransmissionProblem(p, settings=settings)
    v = grid.vector
    carry = _initial_carry(p)
    out = []
    sigma = problem.scale()
    for i, omega_h in enumerate(settings.grid(direction)):
        periods = settings.first_transient_periods if i == 0 else settings.transient_periods
        row = _run_point(grid, float(omega_h), carry, periods)
        n = grid.steps_per_period(float(omega_h))
        omega_m1 = float(omega_h) * grid.omega_n
        x = carry.state.copy()
        rest = (grid.common_periods - carry.period_index) % grid.common_periods
        if rest:
            K.integrate_point(x, grid.table(n), carry.period_index * n, 2.0 * math.pi / (n * omega_m1), omega_m1,
                              omega_m1 * grid.mesh_ratio, rest * n, 0, v[P_TD], v[P_TL], v, np.empty(0))
        y = to_reduced(x, v)
        st = SweepState(omega_h=float(omega_h), y=y, row=row)
        for k in multiples:
            try:
                y_k, _ = problem.with_multiple(k).evaluate(y, float(omega_h), n, False)
            except ShootingError:
                break
            res = float(np.max(np.abs((y_k - y) / sigma)))
            st.periodicity_residual = min(st.periodicity_residual, res)
            if res < periodicity_tol:
                st.period_multiple = k
                break
        out.append(st)
    return out


def _on_known_branch(branches: list[Branch], omega_h: float, multiple: int, y: np.ndarray, sigma: np.ndarray,
                     rel: float = 0.03, exact: bool = False) -> bool:
    """Whether the orbit through y at omega_h lies on a branch found so far (state interpolated along it).

    Branches whose period divides ``multiple`` count, or with ``exact`` only those of that very period; a
    subharmonic orbit counts in any of its phases.
    """
    size = float(np.linalg.norm(y / sigma))
    for b in branches:
        if (b.multiple != multiple) if exact else (multiple % b.multiple):
            continue
        pts = b.points
        for p0, p1 in zip(pts[:-1], pts[1:]):
            if not min(p0.lam, p1.lam) <= omega_h <= max(p0.lam, p1.lam):
                continue
            frac = 0.0 if p1.lam == p0.lam else (omega_h - p0.lam) / (p1.lam - p0.lam)
            for k in _phases(p0, p1, b.multiple):
                guess = p0.states[k] + frac * (p1.states[k] - p0.states[k]) if k else p0.y + frac * (p1.y - p0.y)
                if float(np.linalg.norm((guess - y) / sigma)) <= rel * size:
                    return True
    return False


def _phases(p0: OrbitPoint, p1: OrbitPoint, multiple: int) -> list[int]:
    """Segment indices of the excitation-period starts of a subharmonic orbit (its phase-0 states of the
    orbit shifted by whole periods, which are fixed points of the same map); [0] when not available."""
    if multiple == 1 or p0.states is None or p1.states is None or p0.states.shape != p1.states.shape:
        return [0]
    per_period = p0.states.shape[0] // multiple
    return [d * per_period for d in range(multiple)]


def _fraction_on(branch: Branch, other: Branch, sigma: np.ndarray, rel: float = 0.05,
                 problem: PeriodicProblem | None = None) -> float:
    """Fraction of branch's orbits that lie on other (state interpolated along other's segments in lam).

    With ``problem`` (the single-period problem), an orbit of k > 1 excitation periods also counts when one
    of its phase-shifted states P^j(y), j < k, lies on other: the same orbit sampled at another period start.
    """
    if not branch.points or len(other.points) < 2:
        return 0.0
    lam = other.lam
    ys = np.array([p.y for p in other.points]) / sigma
    lo, hi = np.minimum(lam[:-1], lam[1:]), np.maximum(lam[:-1], lam[1:])
    on = 0
    for pt in branch.points:
        idx = np.flatnonzero((lo <= pt.lam + 1e-12) & (pt.lam - 1e-12 <= hi))
        if not idx.size:
            continue
        d = lam[idx + 1] - lam[idx]
        frac = np.where(d == 0.0, 0.0, (pt.lam - lam[idx]) / np.where(d == 0.0, 1.0, d))
        guess = ys[idx] + frac[:, None] * (ys[idx + 1] - ys[idx])
        y = pt.y
        for j in range(branch.multiple if problem is not None else 1):
            if j:
                try:
                    y, _ = problem.evaluate(y, pt.lam, pt.key, False)
                except ShootingError:
                    break
            u = y / sigma
            if float(np.min(np.linalg.norm(guess - u, axis=1))) <= rel * float(np.linalg.norm(u)):
                on += 1
                break
    return on / len(branch.points)


def _merge_duplicates(runner: _Continuer, sigma: np.ndarray, problem: PeriodicProblem,
                      overlap: float = 0.9) -> None:
    """Drop branches that (to ``overlap`` of their orbits) lie on a longer branch of the same period.

    Sweep seeds on parts of a curve that one continuation could not pass (a corner, a stall) start branches
    that later runs through the corner cover again. Their bifurcations move to the branch that covers them,
    unless that branch already has one of the same kind within 2e-3 in the parameter.
    """
    branches = runner.branches
    order = sorted(range(len(branches)), key=lambda i: -len(branches[i].points))
    dropped: dict[int, int] = {}
    for i in order[::-1]:  # shortest first
        b = branches[i]
        for j in order:
            if j == i or j in dropped or branches[j].multiple != b.multiple:
                continue
            if len(branches[j].points) < len(b.points):
                continue
            if _fraction_on(b, branches[j], sigma, problem=problem.with_multiple(1)) >= overlap:
                dropped[i] = j
                break
    if not dropped:
        return

    def final(i: int) -> int:
        while i in dropped:
            i = dropped[i]
        return i

    keep = [i for i in range(len(branches)) if i not in dropped]
    new_index = {old: k for k, old in enumerate(keep)}
    bifs = []
    for bif in runner.bifurcations:
        target = final(bif.branch)
        if bif.branch in dropped and any(o.branch == target and o.kind == bif.kind and abs(o.lam - bif.lam) < 2e-3
                                         for o in runner.bifurcations):
            continue
        bif.branch = target
        bifs.append(bif)
    for bif in bifs:
        bif.branch = new_index[bif.branch]
        if bif.child_branch is not None:
            bif.child_branch = new_index[final(bif.child_branch)]
    out = []
    for old in keep:
        b = branches[old]
        b.index = new_index[old]
        if b.parent is not None:
            b.parent = new_index[final(b.parent)]
        out.append(b)
    runner.branches[:] = out
    runner.bifurcations[:] = bifs


def _start_orbit(problem: TransmissionProblem, lam: float, settings: ContinuationSettings, transient_periods: int):
    """The first orbit: Newton from the static state after a transient; if that fails, after a longer transient
    and with 1, 2 and 4 excitation periods (the attractor may be a subharmonic)."""
    try:
        y0 = problem.initial_state(lam, transient_periods)
        return solve_orbit(problem, y0, lam, settings=settings, metrics=False), problem
    except ShootingError as exc:
        error = exc
    y0 = problem.initial_state(lam, max(10 * transient_periods, 200))
    for k in (1, 2, 4):
        pb = problem.with_multiple(k)
        try:
            return solve_orbit(pb, y0, lam, settings=settings, metrics=False), pb
        except ShootingError as exc:
            error = exc
    raise error


def continue_response(p: Parameters | None = None, *, omega_h_start: float = 0.1, omega_h_stop: float = 2.5,
                      settings: ContinuationSettings | None = None, grid: SweepSettings | None = None,
                      seed_from_sweeps: bool = True, max_seeds: int = 12,
                      transient_periods: int = 20, segments_per_period: int | None = None) -> ContinuationResult:
    """The frequency response of a parameter set in omega_h: every branch reachable from the start and the sweeps.

    The primary branch starts at omega_h_start from the static state (after ``transient_periods`` excitation
    periods) and is continued to omega_h_stop through every fold. With ``seed_from_sweeps``, up and down
    sweeps over the same range (MODEL.md procedure, ``grid``'s step) are run too; each of their points that
    is periodic (period 1, 2 or 4 excitation periods) but lies on no branch found so far seeds a new branch,
    continued both ways (at most ``max_seeds``). Period doublings start doubled-period branches.
    ``segments_per_period``: shooting segments per excitation period (default: one per mesh period).
    """
    from .sweep import SweepSettings

    p = Parameters() if p is None else p
    settings = ContinuationSettings() if settings is None else settings
    grid = SweepSettings(omega_h_start=omega_h_start, omega_h_stop=omega_h_stop) if grid is None else grid
    t0 = time.perf_counter()
    problem = TransmissionProblem(p, settings=grid, segments_per_period=segments_per_period)
    runner = _Continuer(settings)
    lam_range = (omega_h_start, omega_h_stop)
    first, start_problem = _start_orbit(problem, omega_h_start, settings, transient_periods)
    runner.new_branch(start_problem, first, lam_range, direction=1.0)
    _follow_doublings(runner, problem, lam_range)
    if seed_from_sweeps:
        seeds = 0
        sweep_grid = dataclasses.replace(grid, omega_h_start=omega_h_start, omega_h_stop=omega_h_stop)
        for direction in ("up", "down"):
            for st in sweep_states(p, direction, settings=sweep_grid):
                if seeds >= max_seeds:
                    break
                if st.period_multiple is None or _on_known_branch(runner.branches, st.omega_h, st.period_multiple,
                                                                  st.y, problem.scale(), rel=0.1):
                    continue
                pb = problem.with_multiple(st.period_multiple)
                try:
                    pt = solve_orbit(pb, st.y, st.omega_h, settings=settings, metrics=True)
                except ShootingError:
                    continue
                if _on_known_branch(runner.branches, st.omega_h, st.period_multiple, pt.y, problem.scale()):
                    continue
                seeds += 1
                n_bif = len(runner.bifurcations)
                runner.new_branch(pb, pt, lam_range, both=True)
                if len(runner.bifurcations) > n_bif:
                    _follow_doublings(runner, problem, lam_range)
    _merge_duplicates(runner, problem.scale(), problem)
    evaluations = sum(sv.evaluations for sv in runner.solvers.values())
    return ContinuationResult(problem=problem, settings=settings, branches=runner.branches,
                              bifurcations=runner.bifurcations, wall_time_s=time.perf_counter() - t0,
                              evaluations=evaluations)
