"""A single-degree-of-freedom backlash oscillator: a periodic problem with known folds, to check the machinery."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from ...core import shooting as S
from .events import SwitchingSamples
from .problem import ShootingError

__all__ = ["BacklashOscillator"]

_NO_SENSITIVITY = np.empty((2, 0))
_NO_SAMPLES = np.empty(0)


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

    def _period(self, y: np.ndarray, lam: float, key: int, sens: np.ndarray, samples: np.ndarray) -> None:
        """One forcing period of the compiled RK4 map, in place (:func:`twospeed.core.shooting.oscillator_period`)."""
        code = S.oscillator_period(y, int(key), float(lam), self.zeta, self.backlash_half, self.force_mean,
                                   self.force_amplitude, sens, sens.shape[1], samples)
        if code < 0:
            raise ShootingError(f"oscillator blew up (omega = {lam:.6g})", parameter=float(lam),
                                iterations=0, residual=math.inf)

    def evaluate(self, y, lam, key, jacobian):
        out = np.array(y, dtype=float)
        sens = np.eye(2) if jacobian else _NO_SENSITIVITY
        for _ in range(self.multiple):
            self._period(out, lam, key, sens, _NO_SAMPLES)
        return out, (sens if jacobian else None)

    def evaluate_segments(self, ys, lam, key, jacobian):
        one = self.with_multiple(1)
        ends = [one.evaluate(y, lam, key, jacobian) for y in ys]
        return np.array([e[0] for e in ends]), (np.array([e[1] for e in ends]) if jacobian else None)

    def segment_starts(self, y, lam, key):
        starts = np.empty((self.multiple, 2))
        cur = np.array(y, dtype=float)
        for k in range(self.multiple):
            starts[k] = cur
            self._period(cur, lam, key, _NO_SENSITIVITY, _NO_SAMPLES)
        return starts

    def samples(self, y: np.ndarray, lam: float, key: int) -> np.ndarray:
        """x after every RK4 step of the ``multiple`` forcing periods from y (the map's own steps)."""
        xs = np.empty((self.multiple, int(key)))
        cur = np.array(y, dtype=float)
        for k in range(self.multiple):
            self._period(cur, lam, key, _NO_SENSITIVITY, xs[k])
        return xs.ravel()

    def switching(self, y: np.ndarray, lam: float, key: int | None = None) -> SwitchingSamples:
        """Switching functions at the RK4 step ends (see :mod:`.events`): b - |x| (contact loss), -b - x (back
        contact), in units of x; the step in units of tau."""
        key = self.grid_key(lam) if key is None else key
        xs = self.samples(y, lam, key)
        b = self.backlash_half
        return SwitchingSamples(steps=xs.size, step_s=2.0 * math.pi / (lam * int(key)),
                                values={("mesh", "contact_loss"): b - np.abs(xs), ("mesh", "back_contact"): -b - xs},
                                units={("mesh", "contact_loss"): "1", ("mesh", "back_contact"): "1"})

    def metrics(self, y, lam, key):
        xs = self.samples(y, lam, key)
        mean = float(xs.mean())
        return {
            "omega": float(lam),
            "rms_x": float(np.sqrt(np.mean(xs**2))),
            "osc_x": float(np.sqrt(np.mean((xs - mean) ** 2))),
            "max_x": float(xs.max()),
            "min_x": float(xs.min()),
            "contact_loss": float(np.mean(np.abs(xs) <= self.backlash_half)),
        }

    def with_multiple(self, multiple: int) -> BacklashOscillator:
        return BacklashOscillator(zeta=self.zeta, backlash_half=self.backlash_half, force_mean=self.force_mean,
                                  force_amplitude=self.force_amplitude, steps_per_period=self.steps_per_period,
                                  multiple=multiple)

    def describe(self) -> dict[str, Any]:
        return {"model": "single-DOF backlash oscillator", "zeta": self.zeta, "backlash_half": self.backlash_half,
                "force_mean": self.force_mean, "force_amplitude": self.force_amplitude,
                "steps_per_period": self.steps_per_period, "multiple": self.multiple}
