"""The six-body transmission as a periodic problem: reduced coordinates and the RK4 period map of docs/model.md.

The orbit is solved in the 10 reduced coordinates of :mod:`twospeed.core.shooting` (element deflections and
rates); :func:`to_reduced` and :func:`to_absolute` convert from and to the absolute 12-state.
"""

from __future__ import annotations

import math
from collections.abc import Hashable
from typing import Any

import numpy as np

from ...core import shooting as S
from ...core.excitation import X_E12, X_E34
from ...model.dofs import E_CLUTCH, E_MESH12, E_MESH34, ELEMENT_STATE_NAMES, ELEMENTS, N_BODIES, incidence_matrix
from ...model.equations import static_state
from ...model.parameters import FIELD_NAMES, Parameters
from ..point_runner import Carry, ConstantSpeed, IntegrationError, StepGrid
from ..protocol import SweepSettings
from .events import SwitchingSamples
from .problem import ShootingError

__all__ = ["REDUCED_NAMES", "to_reduced", "to_absolute", "TransmissionProblem"]

#: Reduced state names (element deflections, then rates).
REDUCED_NAMES: tuple[str, ...] = ELEMENT_STATE_NAMES

#: The clutch law's switching coordinate (:func:`twospeed.model.laws.clutch_engaged`): engaged while it is
#: positive; (False: the windup d in rad, True: its rate d' in rad/s). The locked clutch never switches.
CLUTCH_SWITCHING_ON_RATE: dict[str, bool] = {"displacement": False, "velocity": True}


def to_reduced(x: np.ndarray, v: np.ndarray) -> np.ndarray:
    """The 10 reduced coordinates (deflections, rates) of an absolute 12-state x."""
    return S.reduced_state(np.ascontiguousarray(x, dtype=float), v)


def to_absolute(y: np.ndarray, v: np.ndarray, theta1: float = 0.0, omega1: float = 0.0) -> np.ndarray:
    """An absolute 12-state with the reduced coordinates y and gear 1 at angle theta1, speed omega1."""
    return S.absolute_state(np.ascontiguousarray(y, dtype=float), v, float(theta1), float(omega1))


class TransmissionProblem:
    """The six-body model of docs/model.md at constant speed; the parameter is omega_h or a field of Parameters.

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
        self.common_periods = self._grid.common_periods
        per_period = self.common_periods if segments_per_period is None else int(segments_per_period)
        if per_period < 1 or self.common_periods % per_period:
            raise ValueError(f"segments_per_period = {segments_per_period} is out of range; allowed: a divisor "
                             f"of the {self.common_periods} mesh periods of the excitation period")
        self.segments_per_period = per_period
        self.segments = per_period * self.multiple
        start = 1.0 if parameter == "omega_h" else abs(float(getattr(p, parameter)))
        self.parameter_scale = start if start > 0.0 else 1.0
        self._fixed_n = None if parameter == "omega_h" else self._grid.steps_per_period(omega_h)
        self._cache: dict[float, StepGrid] = {0.0: self._grid} if parameter == "omega_h" else {}
        self._scale = self._make_scale(p)

    # -- model at a parameter value
    def parameters_at(self, lam: float) -> Parameters:
        if self.parameter == "omega_h":
            return self.params
        value = float(lam)
        return self.params.replace(**{self.parameter: value})

    def _grid_at(self, lam: float) -> StepGrid:
        """The step grid (tables, shooting matrices) of the parameter set at lam."""
        key = 0.0 if self.parameter == "omega_h" else float(lam)
        if key not in self._cache:
            if len(self._cache) > 8:
                self._cache.clear()
            self._cache[key] = StepGrid(self.parameters_at(lam), self.settings)
        return self._cache[key]

    def _speed(self, lam: float, key: Hashable) -> ConstantSpeed:
        return self._grid_at(lam).at(self.omega_h_at(lam), n=int(key))

    def _blown_up(self, code: int, lam: float) -> ShootingError:
        return ShootingError(f"integration blew up at step {-code - 1} of the period ({self.parameter} = {lam:.6g})",
                             parameter=float(lam), iterations=0, residual=math.inf)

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
        out = np.array(y, dtype=float)
        sens = np.eye(self.dim) if jacobian else np.empty((self.dim, 0))
        code = self._speed(lam, key).reduced_map(out, self.steps_per_orbit(int(key)), sens)
        if code < 0:
            raise self._blown_up(code, lam)
        return out, (sens if jacobian else None)

    def _segment_steps(self, key: Hashable) -> int:
        return self.steps_per_orbit(int(key)) // self.segments

    def evaluate_segments(self, ys, lam, key, jacobian):
        out = np.array(ys, dtype=float)
        m = out.shape[0]
        sens = np.repeat(np.eye(self.dim)[None], m, axis=0) if jacobian else np.empty((m, self.dim, 0))
        code = self._speed(lam, key).reduced_segments(out, self._segment_steps(key), sens)
        if code < 0:
            raise self._blown_up(code, lam)
        return out, (sens if jacobian else None)

    def segment_starts(self, y, lam, key):
        speed = self._speed(lam, key)
        steps = self._segment_steps(key)
        out = np.empty((self.segments, self.dim))
        out[0] = y
        cur = np.array(y, dtype=float)
        no_sens = np.empty((self.dim, 0))
        for k in range(1, self.segments):
            speed.reduced_map(cur, steps, no_sens, start_step=(k - 1) * steps)
            out[k] = cur
        return out

    def absolute_state(self, y: np.ndarray, lam: float) -> np.ndarray:
        return to_absolute(y, self._grid_at(lam).vector)

    def metrics(self, y, lam, key):
        speed = self._speed(lam, key)
        carry = Carry(to_absolute(y, speed.grid.vector), 0)
        try:
            row = speed.record(carry, self.common_periods * self.multiple)
        except IntegrationError as exc:
            raise ShootingError(f"integration blew up computing metrics ({self.parameter} = {lam:.6g})",
                                parameter=float(lam), iterations=0, residual=math.inf) from exc
        if self.parameter != "omega_h":
            row[self.parameter] = float(lam)
        row["steps_per_period"] = row.pop("steps_per_period")  # the last column, after the parameter
        return row

    def history(self, y: np.ndarray, lam: float, key: Hashable | None = None, periods: int | None = None) -> np.ndarray:
        """Absolute states after every step of the orbit through y (rows), ``periods`` orbit periods."""
        speed = self._speed(lam, self.grid_key(lam) if key is None else key)
        carry = Carry(to_absolute(y, speed.grid.vector), 0)
        try:
            return speed.history(carry, self.common_periods * self.multiple * (1 if periods is None else periods))
        except IntegrationError as exc:
            raise ShootingError(f"integration blew up in the time history ({self.parameter} = {lam:.6g})",
                                parameter=float(lam), iterations=0, residual=math.inf) from exc

    def switching(self, y: np.ndarray, lam: float, key: Hashable | None = None) -> SwitchingSamples:
        """The switching functions of the orbit through y at its RK4 step ends (see :mod:`.events`).

        The states are the sweep kernel's (:meth:`history`), the mesh deflections q = DTE - e with the STE e of
        the excitation table row each step ended on, the backlash and the clutch law those of the parameters.
        """
        key = self.grid_key(lam) if key is None else key
        hist = self.history(y, lam, key)
        grid = self._grid_at(lam)
        p = grid.params
        g = incidence_matrix(p.derived.base_radius_m)
        deflection = hist[:, :N_BODIES] @ g.T
        rate = hist[:, N_BODIES:] @ g.T
        table = grid.table(int(key))
        rows = (2 * np.arange(1, hist.shape[0] + 1)) % table.shape[0]
        values: dict[tuple[str, str], np.ndarray] = {}
        units: dict[tuple[str, str], str] = {}
        for e, column, b in ((E_MESH12, X_E12, p.backlash_half_1_m), (E_MESH34, X_E34, p.backlash_half_2_m)):
            element = ELEMENTS[e]
            q = deflection[:, e] - table[rows, column]
            values[(element, "contact_loss")] = b - np.abs(q)
            values[(element, "back_contact")] = -b - q
            units[(element, "contact_loss")] = units[(element, "back_contact")] = "m"
        on_rate = CLUTCH_SWITCHING_ON_RATE.get(p.clutch_law)
        if on_rate is not None:
            clutch = ELEMENTS[E_CLUTCH]
            values[(clutch, "overrun")] = -(rate if on_rate else deflection)[:, E_CLUTCH]
            units[(clutch, "overrun")] = "rad/s" if on_rate else "rad"
        return SwitchingSamples(steps=hist.shape[0], step_s=self._speed(lam, key).h, values=values, units=units)

    def initial_state(self, lam: float, transient_periods: int = 0) -> np.ndarray:
        """The reduced static state at lam, optionally after a transient of whole excitation periods."""
        grid = self._grid_at(lam)
        y = to_reduced(static_state(grid.params), grid.vector)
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
