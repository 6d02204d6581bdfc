"""Linear eigen-analysis about the static state (clutch engaged, contacts closed, mean stiffness).

The six-body chain has one rigid-body mode (0 rad/s) and five elastic modes.
Each elastic mode is reported with its frequency (rad/s, Hz, and over
omega_n), its shape, its modal damping ratio from the damped state matrix
and the element that stores most of its strain energy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .dofs import BODIES, ELEMENTS, N_BODIES, incidence_matrix
from .equations import static_windup_rad
from .laws import ALWAYS, clutch_torque
from .parameters import Parameters

__all__ = ["ELEMENTS", "Mode", "Modes", "linear_matrices", "modes", "highest_frequency_rad_s"]

def _element_coefficients(p: Parameters) -> tuple[np.ndarray, np.ndarray]:
    """Linearized stiffness and damping of each element at the static state (the clutch engaged, at rest)."""
    d = p.derived
    windup = static_windup_rad(p, d.clutch_torque_static_Nm)
    exponents = (p.clutch_exponent_a, p.clutch_exponent_b, p.clutch_exponent_c)
    _, k_clutch, c_clutch = clutch_torque(windup, 0.0, ALWAYS, p.clutch_stiffness_Nm_per_rad,
                                          d.clutch_damping_Nms_per_rad, exponents)
    k = np.array([d.mean_stiffness_N_per_m[0], d.shaft_stiffness_Nm_per_rad[0], k_clutch,
                  d.shaft_stiffness_Nm_per_rad[1], d.mean_stiffness_N_per_m[1]])
    c = np.array([d.mesh_damping_Ns_per_m[0], d.shaft_damping_Nms_per_rad[0], c_clutch,
                  d.shaft_damping_Nms_per_rad[1], d.mesh_damping_Ns_per_m[1]])
    return k, c


def linear_matrices(p: Parameters) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Mass (kg m^2), damping (N m s/rad) and stiffness (N m/rad) matrices on the six angles."""
    g = incidence_matrix(p.derived.base_radius_m)
    k, c = _element_coefficients(p)
    mass = np.diag(p.derived.inertia_kgm2)
    return mass, g.T @ np.diag(c) @ g, g.T @ np.diag(k) @ g


@dataclass(frozen=True)
class Mode:
    """One elastic mode of the linearized model."""

    omega_rad_s: float
    damping_ratio: float
    shape: tuple[float, ...]
    """Angles of the six bodies (rad), mass-normalized, largest entry positive."""
    strain_energy_fraction: dict[str, float]

    @property
    def frequency_hz(self) -> float:
        return self.omega_rad_s / (2.0 * np.pi)

    @property
    def dominant_element(self) -> str:
        return max(self.strain_energy_fraction, key=self.strain_energy_fraction.__getitem__)


@dataclass(frozen=True)
class Modes:
    """The elastic modes, lowest first, and the normalizing omega_n (rad/s)."""

    modes: tuple[Mode, ...]
    omega_n_rad_s: float

    def table(self) -> list[dict[str, object]]:
        """One row per mode, for printing or a DataFrame."""
        return [
            {
                "mode": i + 1,
                "omega_rad_s": m.omega_rad_s,
                "frequency_hz": m.frequency_hz,
                "omega_over_omega_n": m.omega_rad_s / self.omega_n_rad_s,
                "damping_ratio": m.damping_ratio,
                "dominant_element": m.dominant_element,
                **{f"energy_{e}": m.strain_energy_fraction[e] for e in ELEMENTS},
                **{f"shape_{b}": s for b, s in zip(BODIES, m.shape)},
            }
            for i, m in enumerate(self.modes)
        ]


def modes(p: Parameters) -> Modes:
    """Elastic modes of the model linearized about its static state."""
    mass, damp, stiff = linear_matrices(p)
    # the mass matrix is diagonal: M^-1/2 K M^-1/2 is symmetric, and M^-1/2 y are mass-normalized shapes
    scale = 1.0 / np.sqrt(np.diag(mass))
    w2, y = np.linalg.eigh(scale[:, None] * stiff * scale[None, :])
    vecs = scale[:, None] * y
    order = np.argsort(w2)[1:]  # drop the rigid-body mode
    g = incidence_matrix(p.derived.base_radius_m)
    k, _ = _element_coefficients(p)
    # damped eigenvalues of the first-order system, matched to the undamped modes by frequency
    n = N_BODIES
    minv = np.linalg.inv(mass)
    a = np.block([[np.zeros((n, n)), np.eye(n)], [-minv @ stiff, -minv @ damp]])
    lam = np.linalg.eigvals(a)
    lam = lam[lam.imag > 1e-9]
    result = []
    for idx in order:
        omega = float(np.sqrt(max(w2[idx], 0.0)))
        phi = vecs[:, idx]
        phi = phi * np.sign(phi[np.argmax(np.abs(phi))])
        energy = k * (g @ phi) ** 2
        near = lam[np.argmin(np.abs(np.abs(lam) - omega))] if lam.size else complex(0.0, omega)
        result.append(Mode(
            omega_rad_s=omega,
            damping_ratio=float(-near.real / abs(near)),
            shape=tuple(float(s) for s in phi),
            strain_energy_fraction={e: float(x) for e, x in zip(ELEMENTS, energy / energy.sum())},
        ))
    return Modes(tuple(result), p.derived.omega_n_rad_s)


def highest_frequency_rad_s(p: Parameters) -> float:
    """w_max of the step grid of docs/model.md: the highest linear natural frequency (rad/s)."""
    return modes(p).modes[-1].omega_rad_s
