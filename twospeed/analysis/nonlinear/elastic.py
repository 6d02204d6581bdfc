"""The elastic coordinates of the transmission and their energy norm (rigid-body rotation excluded)."""

from __future__ import annotations

import numpy as np

from ...model.dofs import ELEMENT_STATE_NAMES, N_BODIES, incidence_matrix
from ...model.eigen import linear_matrices, modes
from ...model.parameters import Parameters

__all__ = ["ELASTIC_NAMES", "ElasticNorm", "least_damped_decay_rate_per_s"]

#: Elastic coordinates (deflections of the elements in power-path order, then their rates).
ELASTIC_NAMES: tuple[str, ...] = ELEMENT_STATE_NAMES


class ElasticNorm:
    """Energy norm of the elastic motion (m of pair-12 deflection equivalent) and the elastic coordinates."""

    def __init__(self, p: Parameters):
        rb = p.derived.base_radius_m
        g = incidence_matrix(rb)
        self.geometry = g
        """Element deflections (mesh 12, shaft 1, clutch windup, shaft 2, mesh 34) from the six angles."""
        mass, _, stiff = linear_matrices(p)
        rigid = np.linalg.solve(np.vstack([g, np.eye(1, N_BODIES)]), np.eye(N_BODIES, 1)[::-1].ravel())
        m_r = mass @ rigid
        k01 = p.derived.mean_stiffness_N_per_m[0]
        self.stiffness = stiff / k01
        self.mass = (mass - np.outer(m_r, m_r) / float(rigid @ m_r)) / k01
        self.rigid = rigid
        """The rigid-body mode (angles, gear 1 = 1 rad)."""
        self.lift = np.vstack([np.zeros((1, 5)), np.linalg.inv(g[:, 1:])])
        """Angles (gear 1 fixed) of given element deflections: geometry @ lift = identity."""
        k_elements = np.diag(self.lift.T @ self.stiffness @ self.lift)
        self._position_weight = np.sqrt(np.maximum(k_elements, 0.0))
        self._rate_factor = np.linalg.cholesky(self.lift.T @ self.mass @ self.lift).T

    def coordinates(self, states: np.ndarray) -> np.ndarray:
        """Elastic coordinates (..., 10) of absolute states (..., 12), in :data:`ELASTIC_NAMES` order."""
        s = np.asarray(states)
        return np.concatenate([s[..., :N_BODIES] @ self.geometry.T, s[..., N_BODIES:] @ self.geometry.T], axis=-1)

    def from_elastic(self, elastic: np.ndarray) -> np.ndarray:
        """An absolute state difference (12,) with the given elastic coordinates and no rigid-body part."""
        e = np.asarray(elastic, dtype=float)
        return np.concatenate([self.lift @ e[:5], self.lift @ e[5:]])

    def whiten(self, states: np.ndarray) -> np.ndarray:
        """Coordinates (..., 10) of states (..., 12) in which the energy norm is the Euclidean one (m)."""
        e = self.coordinates(states)
        return np.concatenate([e[..., :5] * self._position_weight, e[..., 5:] @ self._rate_factor.T], axis=-1)

    def norms(self, dx: np.ndarray) -> np.ndarray:
        """Energy norms (m) of state differences (..., 12), through the element deflections (no cancellation)."""
        w = self.whiten(dx)
        return np.sqrt(np.sum(w * w, axis=-1))

    def norm(self, dx: np.ndarray) -> float:
        return float(self.norms(dx))


def least_damped_decay_rate_per_s(p: Parameters) -> float:
    """Smallest modal decay rate zeta omega (1/s) of the linearized model: minus its largest elastic exponent."""
    return min(m.damping_ratio * m.omega_rad_s for m in modes(p).modes)
