"""What the atlas needs from a model beyond the continuation's periodic problem: the box, time, metrics, and
the ensemble integration.

An :class:`AtlasModel` wraps a :class:`~twospeed.analysis.continuation.PeriodicProblem` of one excitation
period. :class:`TransmissionAtlas` is the six-body model (the box about its static state; its ensembles run
in the compiled ensemble kernel, :meth:`twospeed.analysis.point_runner.ConstantSpeed.advance_ensemble`);
:class:`OscillatorAtlas` the single backlash oscillator, a system whose attractors the continuation knows
(its ensembles map one state at a time).
"""

from __future__ import annotations

import math
from collections.abc import Hashable
from typing import Protocol

import numpy as np

from ...model.dofs import E_MESH12, E_MESH34, N_ELEMENTS
from ...model.parameters import Parameters
from ..continuation import BacklashOscillator, PeriodicProblem, ShootingError, TransmissionProblem
from ..continuation.transmission import REDUCED_NAMES
from ..nonlinear import least_damped_decay_rate_per_s
from ..point_runner import StepGrid
from ..protocol import SweepSettings

__all__ = ["AtlasModel", "TransmissionAtlas", "OscillatorAtlas", "MESH_COORDINATES", "PAIR34_COORDINATES"]

MESH_COORDINATES: tuple[int, ...] = (E_MESH12, E_MESH34, N_ELEMENTS + E_MESH12, N_ELEMENTS + E_MESH34)
"""Reduced coordinates the box samples: the two mesh deflections and their rates. Shafts and clutch start
static: a sampled windup would only set every settling time (the drive-line mode decays over about a
second) without changing which mesh response is reached."""
PAIR34_COORDINATES: tuple[int, ...] = (E_MESH34, N_ELEMENTS + E_MESH34)
"""Pair 34's deflection and rate: the coordinates in which phase copies of one response differ (:mod:`.copies`)."""


class AtlasModel(Protocol):
    """A periodically forced model as the atlas sees it."""

    state_names: tuple[str, ...]
    """Names of the problem's state coordinates (CSV columns of the attractors' centroids)."""

    def problem(self, multiple: int) -> PeriodicProblem:
        """The periodic problem over ``multiple`` excitation periods (cached: building one may be costly)."""

    def period(self, lam: float) -> float:
        """Duration of one excitation period at lam, in the model's time unit (s for the transmission)."""

    def center(self, lam: float) -> np.ndarray:
        """Centre of the sampling box at lam (the static state)."""

    def half_widths(self, amplitude: float) -> np.ndarray:
        """Half-widths of the box per coordinate (0: that coordinate starts at the centre)."""

    def decay_rate(self) -> float:
        """Decay rate of the least damped linear mode (per model time unit): it sets the settling budget, and
        half of it is the tolerance on a zero Lyapunov exponent."""

    def window_metrics(self, y: np.ndarray, lam: float, key: Hashable, periods: int) -> dict[str, float]:
        """Response metrics recorded over ``periods`` excitation periods from y."""

    def advance(self, states: np.ndarray, lam: float, key: Hashable, alive: np.ndarray, periods: int, *,
                sections: bool = False) -> np.ndarray | None:
        """Every alive row of ``states`` (members, dim) over ``periods`` excitation periods, in place.

        A row that blows up is set to nan and marked dead in ``alive``. With ``sections``, returns the rows
        after every period, (periods, members, dim) (nan for dead rows)."""

    def describe(self) -> dict[str, object]:
        """A JSON-able description (the sidecar's)."""


class _OneByOne:
    """problem(k) built once per multiple from the one-period problem; ensembles mapped one state at a time."""

    def __init__(self, base: PeriodicProblem):
        self._problems: dict[int, PeriodicProblem] = {1: base}

    def problem(self, multiple: int) -> PeriodicProblem:
        if multiple not in self._problems:
            self._problems[multiple] = self._problems[1].with_multiple(multiple)
        return self._problems[multiple]

    def advance(self, states: np.ndarray, lam: float, key: Hashable, alive: np.ndarray, periods: int, *,
                sections: bool = False) -> np.ndarray | None:
        out = np.full((periods, *states.shape), np.nan) if sections else None
        problem = self.problem(1 if sections else periods)
        for i in np.flatnonzero(alive):
            try:
                for j in range(periods if sections else 1):
                    states[i], _ = problem.evaluate(states[i], lam, key, False)
                    if out is not None:
                        out[j, i] = states[i]
            except ShootingError:
                states[i] = np.nan
                alive[i] = False
        return out


class TransmissionAtlas(_OneByOne):
    """The six-body transmission at constant omega_h: the box about the static state in the mesh coordinates.

    Time is in seconds; the least damped linear mode is the drive-line (clutch) mode, 0.91 1/s for the
    standard set (:mod:`twospeed.analysis.nonlinear` uses half of it as its zero exponent too)."""

    state_names = REDUCED_NAMES

    def __init__(self, params: Parameters | None = None, *, grid: SweepSettings | None = None):
        self.params = Parameters() if params is None else params
        self.grid = SweepSettings() if grid is None else grid
        self.base = TransmissionProblem(self.params, settings=self.grid)
        super().__init__(self.base)
        self._steps = StepGrid(self.params, self.grid)
        self._decay_rate = least_damped_decay_rate_per_s(self.params)

    def period(self, lam: float) -> float:
        return self.base.common_periods * 2.0 * math.pi / (float(lam) * self.params.derived.omega_n_rad_s)

    def center(self, lam: float) -> np.ndarray:
        return self.base.initial_state(lam)

    def half_widths(self, amplitude: float) -> np.ndarray:
        out = np.zeros(self.base.dim)
        idx = list(MESH_COORDINATES)
        out[idx] = amplitude * self.base.scale()[idx]
        return out

    def decay_rate(self) -> float:
        return self._decay_rate

    def window_metrics(self, y: np.ndarray, lam: float, key: Hashable, periods: int) -> dict[str, float]:
        return self.problem(periods).metrics(y, lam, key)

    def phase_states(self, y: np.ndarray, lam: float, multiple: int) -> np.ndarray:
        """The orbit through y (``multiple`` excitation periods) at each of its pair-12 mesh-period boundaries
        (rows, the shooting's segment starts), scaled, without pair 34's coordinates: what phase copies share."""
        problem = self.problem(multiple)
        states = problem.segment_starts(y, float(lam), problem.grid_key(float(lam))) / self.base.scale()
        return np.delete(states, PAIR34_COORDINATES, axis=1)

    def advance(self, states: np.ndarray, lam: float, key: Hashable, alive: np.ndarray, periods: int, *,
                sections: bool = False) -> np.ndarray | None:
        """One call of the ensemble kernel for all alive rows, in the reduced coordinates of the period map."""
        idx = np.flatnonzero(alive)
        out = np.full((periods, *states.shape), np.nan) if sections else None
        if not idx.size:
            return out
        ys = np.ascontiguousarray(states[idx])
        run = self._steps.at(float(lam), n=int(key)).advance_ensemble(ys, periods * self.base.common_periods,
                                                                      sections=sections)
        states[idx] = ys
        if out is not None:
            out[:, idx] = run.sections
        dead = idx[run.blown_up]
        states[dead] = np.nan
        alive[dead] = False
        if out is not None:
            out[:, dead] = np.nan
        return out

    def describe(self) -> dict[str, object]:
        return {**self.base.describe(), "parameters": self.params.to_dict(),
                "box": f"mesh deflections and rates: static state +- amplitude x state scale "
                       f"({', '.join(REDUCED_NAMES[i] for i in MESH_COORDINATES)}); shafts and clutch static"}


class OscillatorAtlas(_OneByOne):
    """The single backlash oscillator (dimensionless time tau = omega_n t): the box about x = 0, x' = 0."""

    state_names = ("x", "v")

    def __init__(self, oscillator: BacklashOscillator | None = None):
        self.oscillator = BacklashOscillator() if oscillator is None else oscillator
        super().__init__(self.oscillator)

    def period(self, lam: float) -> float:
        return 2.0 * math.pi / float(lam)

    def center(self, lam: float) -> np.ndarray:
        return np.zeros(2)

    def half_widths(self, amplitude: float) -> np.ndarray:
        return np.full(2, float(amplitude))

    def decay_rate(self) -> float:
        return self.oscillator.zeta

    def window_metrics(self, y: np.ndarray, lam: float, key: Hashable, periods: int) -> dict[str, float]:
        return self.problem(periods).metrics(y, lam, key)

    def describe(self) -> dict[str, object]:
        return {**self.oscillator.describe(), "box": "x and x' within +- amplitude of 0"}
