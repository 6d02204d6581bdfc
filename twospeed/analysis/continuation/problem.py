"""The contract between a model and the continuation: a period map with its Jacobian, and its failure."""

from __future__ import annotations

from collections.abc import Hashable
from typing import Protocol

import numpy as np

__all__ = ["ShootingError", "PeriodicProblem"]


class ShootingError(RuntimeError):
    """Newton did not converge (or the integration blew up) while solving for a periodic orbit."""

    def __init__(self, message: str, *, parameter: float, iterations: int, residual: float):
        self.parameter = parameter
        self.iterations = iterations
        self.residual = residual
        super().__init__(message)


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
