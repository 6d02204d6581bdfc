"""Stable orbits of the atlas as seeds of the continuation: the branches that neither sweep's history reaches."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence

import numpy as np

from ..continuation import ContinuationSettings, OrbitPoint, TransmissionProblem
from .models import TransmissionAtlas
from .point import atlas_point
from .settings import AttractorSettings

__all__ = ["attractor_seeds", "default_seed_grid", "DEFAULT_SEED_GRID_STEP", "SEED_SETTINGS"]

DEFAULT_SEED_GRID_STEP = 0.1
"""omega_h spacing of the attractor search that seeds the continuation (``continue_response``)."""
SEED_SETTINGS = AttractorSettings(states=16, max_periods=128)
"""The seeding search: 16 box starts, and no time spent on non-periodic ones (only orbits seed branches)."""

Known = Callable[[float, np.ndarray, int], bool]
"""is_known(omega_h, y, multiple): whether the orbit through y lies on a branch found already."""


def default_seed_grid(omega_h_start: float, omega_h_stop: float,
                      step: float = DEFAULT_SEED_GRID_STEP) -> list[float]:
    """The omega_h points of the seeding search: multiples of ``step`` strictly inside the range."""
    lo, hi = min(omega_h_start, omega_h_stop), max(omega_h_start, omega_h_stop)
    first, last = math.floor(lo / step) + 1, math.ceil(hi / step) - 1
    return [round(k * step, 10) for k in range(first, last + 1)]


def attractor_seeds(
    problem: TransmissionProblem,
    omega_hs: Sequence[float],
    *,
    settings: AttractorSettings | None = None,
    newton: ContinuationSettings | None = None,
    is_known: Known | None = None,
) -> Iterator[tuple[TransmissionProblem, OrbitPoint]]:
    """(problem of the orbit's period, orbit) for every stable periodic attractor at the given omega_h, in order.

    A generator: ``is_known`` is asked at every omega_h, so branches continued from earlier seeds count.
    ``newton``: the continuation's Newton settings (default: the search's own, :data:`.settle.NEWTON`).
    """
    s = SEED_SETTINGS if settings is None else settings
    model = TransmissionAtlas(problem.params, grid=problem.settings)
    for omega_h in omega_hs:
        found = atlas_point(model, float(omega_h), settings=s, newton=newton)
        for a in found.attractors:
            if a.orbit is None:
                continue
            pt = a.orbit.point
            if is_known is not None and is_known(float(omega_h), pt.y, a.orbit.multiple):
                continue
            yield problem.with_multiple(a.orbit.multiple), pt
