"""A single-degree-of-freedom backlash oscillator: a periodic problem with known folds, to check the machinery."""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from .. import _shooting as S
from .problem import ShootingError

__all__ = ["BacklashOscillator"]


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
