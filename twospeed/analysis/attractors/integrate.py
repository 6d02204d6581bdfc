"""The ensemble integration of the atlas: many states of one model at one parameter, whole excitation periods.

Everything the atlas integrates without a Jacobian goes through :func:`advance`, so that moving to a
vectorised ensemble kernel is a change of this one function.
"""

from __future__ import annotations

from collections.abc import Hashable

import numpy as np

from ..continuation import PeriodicProblem, ShootingError

__all__ = ["advance", "trajectories"]


def advance(problem: PeriodicProblem, states: np.ndarray, lam: float, key: Hashable,
            alive: np.ndarray) -> None:
    """Map every alive row of ``states`` (m, dim) once by the problem's period map, in place.

    A row whose integration blows up is set to nan and marked dead in ``alive`` (m,) bool.
    """
    for i in np.flatnonzero(alive):
        try:
            states[i], _ = problem.evaluate(states[i], lam, key, False)
        except ShootingError:
            states[i] = np.nan
            alive[i] = False


def trajectories(problem: PeriodicProblem, states: np.ndarray, lam: float, key: Hashable, alive: np.ndarray,
                 periods: int) -> np.ndarray:
    """The alive rows' states after every one of ``periods`` periods: (periods + 1, m, dim), row 0 = states.

    ``states`` is left at the last period; dead rows are nan from their blow-up on.
    """
    out = np.empty((periods + 1, *states.shape))
    out[0] = states
    for j in range(1, periods + 1):
        advance(problem, states, lam, key, alive)
        out[j] = states
    return out
