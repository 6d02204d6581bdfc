"""The excitation of an RK4 stage: from a table at constant speed, from the rotation angles at variable speed.

A stage's excitation is the tuple ``(k_12, e_12, de_12/dt, k_34, e_34, de_34/dt)``
(N/m, m, m/s; the ``X_*`` columns). The loop's two uses differ only in how it
is produced:

- constant speed (the sweeps): from a table built once per step grid
  (:func:`excitation_table`). With ``n`` RK4 steps per pair-12 mesh period and
  z_3/z_2 = p/q in lowest terms, both excitations repeat after q pair-12
  periods, so a table of ``2 q n`` half-step samples holds every RK4 stage;
- variable speed (torque-driven runs, the FMU): the phases are the rotation
  angles of the stage, psi_1 = z_1 theta_1 and psi_2 = z_3 theta_3 (rad), with
  mesh frequencies z_1 omega_1 and z_3 omega_3 (rad/s) in the STE rate. The
  loop carries (cos psi, sin psi) and rotates them through each stage's angle
  increment (a short series, :func:`_rotation`), so a step needs no
  trigonometry; every PHASE_RESYNC_STEPS steps and at every call they are
  taken afresh from the angles.

The mesh stiffness is evaluated as polynomials in cos psi
(:func:`twospeed.core.model_constants.mesh_constants`,
:func:`twospeed.model.laws.mesh_excitation_cs`), the same numbers for both.
Conventions: those of :mod:`twospeed.core.kernels`.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..model.dofs import RIGID
from ..model.laws import mesh_excitation, mesh_excitation_cs
from .model_constants import M_G_OWN, M_INV_G_NEXT, M_Z1, M_Z3, mesh_constants

__all__ = ["N_EXC", "PHASE_RESYNC_STEPS", "excitation_12", "excitation_34", "excitation_table"]

# ---- excitation columns: table columns (STE rates per radian of phase) and stage tuples (rates per second) ----
X_K12, X_E12, X_DE12, X_K34, X_E34, X_DE34 = range(6)
N_EXC = 6


@njit(cache=True)
def excitation_12(psi, omega_m, v):
    """Pair 12: stiffness k (N/m), STE e (m), de/dt (m/s) at phase psi (rad), mesh frequency omega_m (rad/s)."""
    k, e, de = mesh_excitation(psi, mesh_constants(v, 0))
    return k, e, de * omega_m


@njit(cache=True)
def excitation_34(psi, omega_m, v):
    """Pair 34: as :func:`excitation_12`."""
    k, e, de = mesh_excitation(psi, mesh_constants(v, 1))
    return k, e, de * omega_m


# ---- constant speed: the table ----

@njit(cache=True)
def excitation_table(n_per_period, n_periods, mesh_ratio, v):
    """Excitation at every half step of n_periods pair-12 periods from phases 0: shape (2 n n_periods, 6).

    Columns X_K12, X_E12, X_DE12, X_K34, X_E34, X_DE34; the STE rates are stored per
    radian of mesh phase (de/dpsi, m/rad) so one table serves every speed.
    Row j holds phases psi_1 = j pi / n and psi_2 = mesh_ratio psi_1. Pair 12
    is evaluated over one mesh period (2 n rows) and repeated.
    """
    m = 2 * n_per_period * n_periods
    tab = np.empty((m, N_EXC))
    dpsi = math.pi / n_per_period  # half a step of pair 12, rad
    m1 = min(2 * n_per_period, m)
    _fill_excitation(tab, X_K12, m1, dpsi, mesh_constants(v, 0))
    for j in range(m1, m):
        for col in range(X_K12, X_DE12 + 1):
            tab[j, col] = tab[j - m1, col]
    _fill_excitation(tab, X_K34, m, mesh_ratio * dpsi, mesh_constants(v, 1))
    return tab


@njit(cache=True)
def _fill_excitation(tab, col, rows, dpsi, m):
    """Columns col .. col+2 (k, e, de/dpsi) of tab for phases psi = dpsi * j, j < rows."""
    for j in range(rows):
        tab[j, col], tab[j, col + 1], tab[j, col + 2] = mesh_excitation(dpsi * j, m)


@njit(cache=True, inline="always")
def _row(tab, j, omega_m12, omega_m34):
    """Excitation of table row j as a stage tuple (k_12, e_12, de_12/dt, k_34, e_34, de_34/dt)."""
    return (tab[j, X_K12], tab[j, X_E12], tab[j, X_DE12] * omega_m12,
            tab[j, X_K34], tab[j, X_E34], tab[j, X_DE34] * omega_m34)


@njit(cache=True, inline="always")
def _table_start(tab, j_start, omega_m12, omega_m34):
    """(steps in the table, the table step of overall step j_start, its start excitation): the table wraps."""
    steps_in_table = tab.shape[0] // 2
    j = j_start % steps_in_table
    return steps_in_table, j, _row(tab, 2 * j, omega_m12, omega_m34)


@njit(cache=True, inline="always")
def _step_rows(tab, j, omega_m12, omega_m34):
    """Mid-step and end-of-step excitation of table step j: rows 2 j + 1 and 2 j + 2 (the last wraps to row 0)."""
    j2 = 2 * j + 2
    if j2 == tab.shape[0]:
        j2 = 0
    return _row(tab, 2 * j + 1, omega_m12, omega_m34), _row(tab, j2, omega_m12, omega_m34)


# ---- variable speed: the phases of the rotation angles ----

@njit(cache=True, inline="always")
def _gear3(first, q, c):
    """Gear 3's value (angle or rate) from gear 1's value and element values q along the chain
    (:func:`twospeed.core.chain._chain_to_bodies` up to gear 3, with the inverses of G[e, e + 1] kept)."""
    inv = M_INV_G_NEXT
    b1 = (c[M_G_OWN] * first - q[0]) * c[inv]
    b2 = (c[M_G_OWN + 1] * b1 - q[1]) * c[inv + 1]
    b3 = (c[M_G_OWN + 2] * b2 - q[2]) * c[inv + 2]
    return (c[M_G_OWN + 3] * b3 - q[3]) * c[inv + 3]


@njit(cache=True, inline="always")
def _mesh_rates(w, c):
    """Rates of the mesh phases (z_1 omega_1, z_3 omega_3 in rad/s) at the rates w of a stage."""
    return c[M_Z1] * w[RIGID], c[M_Z3] * _gear3(w[RIGID], w, c)


@njit(cache=True, inline="always")
def _phases(p, wref, c):
    """(cos psi_1, sin psi_1, cos psi_2, sin psi_2) of the mesh phases psi_1 = z_1 theta_1, psi_2 = z_3 theta_3."""
    th3 = _gear3(p[RIGID], (p[0], p[1], p[2] + wref, p[3]), c)
    psi1 = c[M_Z1] * p[RIGID]
    psi2 = c[M_Z3] * th3
    return math.cos(psi1), math.sin(psi1), math.cos(psi2), math.sin(psi2)


@njit(cache=True, fastmath={"contract"})
def _excitation_at(ph, rates, m12, m34):
    """Stage excitation at phases ph (see _phases) and phase rates (see _mesh_rates) for the STE rates."""
    k12, e12, de12 = mesh_excitation_cs(ph[0], ph[1], m12)
    k34, e34, de34 = mesh_excitation_cs(ph[2], ph[3], m34)
    return k12, e12, de12 * rates[0], k34, e34, de34 * rates[1]


#: Largest phase increment (rad) rotated by the series of _rotation, the rest by libm: a step of the FMU's step
#: rule advances the pair-12 phase by 2 pi / 64 = 0.098 rad at most. The first omitted terms at this bound,
#: 0.125^12 / 12! (cosine) and 0.125^10 / 11! (sine, relative), are 3e-20 and 2e-17: below half an ulp.
ROTATION_SERIES_MAX_RAD = 0.125


@njit(cache=True, inline="always")
def _rotation(delta):
    """(cos delta, sin delta) of a phase increment within one step: Taylor series to delta^10 and delta^9."""
    if abs(delta) > ROTATION_SERIES_MAX_RAD:
        return math.cos(delta), math.sin(delta)
    d2 = delta * delta
    cd = 1.0 + d2 * (-1.0 / 2.0 + d2 * (1.0 / 24.0 + d2 * (-1.0 / 720.0 + d2 * (
        1.0 / 40320.0 + d2 * (-1.0 / 3628800.0)))))
    sd = delta * (1.0 + d2 * (-1.0 / 6.0 + d2 * (1.0 / 120.0 + d2 * (-1.0 / 5040.0 + d2 * (1.0 / 362880.0)))))
    return cd, sd


@njit(cache=True, fastmath={"contract"})
def _rotated(ph, dt, rates):
    """Phases ph (see _phases) advanced by dt (s) at the phase rates (rad/s): the angles move by dt times the rates."""
    cd1, sd1 = _rotation(dt * rates[0])
    cd2, sd2 = _rotation(dt * rates[1])
    return (ph[0] * cd1 - ph[1] * sd1, ph[1] * cd1 + ph[0] * sd1,
            ph[2] * cd2 - ph[3] * sd2, ph[3] * cd2 + ph[2] * sd2)


#: Steps after which the variable-speed loop takes the phases afresh from the angles (two sincos per mesh) instead
#: of rotating them on: each rotation may add an ulp of error to the phase, so they stay within 64 ulp (1e-14).
PHASE_RESYNC_STEPS = 64


@njit(cache=True, inline="always")
def _angle_excitation(p, w, wref, c, m12, m34):
    """Excitation at the phases of the rotation angles of (p, w): psi_1 = z_1 theta_1, psi_2 = z_3 theta_3."""
    return _excitation_at(_phases(p, wref, c), _mesh_rates(w, c), m12, m34)
