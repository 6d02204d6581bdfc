"""Element laws of the transmission, written once: every compiled integrator calls these.

Each law maps an element's deflection and deflection rate to its force (N) or
torque (N m) and returns the two local slopes with it, ``(force, dF/dq, dF/dq')``;
the time-stepping loops use the force, the shooting tangent (the Jacobian of
the RK4 map) uses the slopes. The equations and symbols are those of
docs/model.md ("Equations of motion", "Excitation").

Conventions of the compiled kernels (see :mod:`twospeed.core.kernels`): float64
scalars and tuples of scalars only, every law ``inline="always"`` (an array
argument to an inlined helper costs reference counting on every call), no
Python objects; the same code runs uncompiled under ``NUMBA_DISABLE_JIT=1``.

Slopes at a switching point (the dead-zone edge ``|q| = b``, a clutch
engagement surface) are those of the branch the law evaluates there; a power
law whose slope is infinite at zero deflection (exponent below 1) reports 0
there. Both are sets of measure zero that no step lands on in practice.
"""

from __future__ import annotations

import math

from numba import njit

from .equations import ENGAGEMENT_CODE
from .parameters import N_HARMONICS

__all__ = [
    "WINDUP", "WINDUP_RATE", "ALWAYS",
    "dead_zone", "mesh_force", "mesh_excitation", "mesh_excitation_cs", "shaft_torque", "clutch_engaged",
    "clutch_torque",
]

#: Engagement rule codes (equations.ENGAGEMENT_CODE; which law follows which rule is parameters'
#: CLUTCH_LAW_REGISTRY), as module constants numba folds into the code.
WINDUP = ENGAGEMENT_CODE["windup"]
WINDUP_RATE = ENGAGEMENT_CODE["windup_rate"]
ALWAYS = ENGAGEMENT_CODE["always"]

assert N_HARMONICS == 5, "mesh_excitation_cs spells out the polynomials of five harmonics"


@njit(cache=True, inline="always")
def dead_zone(q, b):
    """Backlash f(q; b) = q - clip(q, -b, b) (m) for deflection q and half backlash b (m), branch-free."""
    return q - min(max(q, -b), b)


@njit(cache=True, inline="always")
def mesh_force(q, dq, k, b, c):
    """Mesh force F = k f(q; b) + c q' (N) and its slopes dF/dq (N/m), dF/dq' (N s/m).

    q: mesh deflection (m) including the STE, dq its rate (m/s), k the mesh
    stiffness at this instant (N/m), b the half backlash (m), c the mesh
    damping (N s/m; it acts in the dead zone too, docs/model.md).
    """
    return k * dead_zone(q, b) + c * dq, (k if abs(q) > b else 0.0), c


@njit(cache=True, inline="always")
def mesh_excitation(psi, m):
    """Mesh stiffness k (N/m), STE e (m) and its phase derivative de/dpsi (m/rad) at mesh phase psi (rad).

    k = k_tp (eps + sum_i A_i cos(i psi - phi_i)), e = e_a cos(psi + phi_e);
    m holds them as polynomials in cos psi (see :func:`mesh_excitation_cs` and
    :func:`twospeed.core.kernels.mesh_constants`).
    """
    return mesh_excitation_cs(math.cos(psi), math.sin(psi), m)


@njit(cache=True, inline="always")
def mesh_excitation_cs(c1, s1, m):
    """:func:`mesh_excitation` from c1 = cos(psi), s1 = sin(psi), without further trigonometry.

    With cos(i psi) = T_i(c1) and sin(i psi) = s1 U_{i-1}(c1) (Chebyshev
    polynomials of the first and second kind) the stiffness is
    k = P(c1) + s1 Q(c1), P of degree N_HARMONICS and Q of degree N_HARMONICS - 1;
    m = (P's coefficients, Q's coefficients (N/m, lowest degree first), e_a cos phi_e, e_a sin phi_e (m)).
    Both polynomials are evaluated in Estrin's scheme (c1^2, c1^4 shared).
    """
    p = m[0]
    q = m[1]
    c2 = c1 * c1
    c4 = c2 * c2
    k_cos = (p[0] + p[1] * c1) + c2 * (p[2] + p[3] * c1) + c4 * (p[4] + p[5] * c1)
    k_sin = (q[0] + q[1] * c1) + c2 * (q[2] + q[3] * c1) + c4 * q[4]
    ec = m[2]
    es = m[3]
    return k_cos + s1 * k_sin, c1 * ec - s1 * es, -(s1 * ec + c1 * es)


@njit(cache=True, inline="always")
def shaft_torque(s, ds, k, c):
    """Shaft torque T = k s + c s' (N m) of twist s (rad) and rate ds (rad/s), and its slopes k, c."""
    return k * s + c * ds, k, c


@njit(cache=True, inline="always")
def clutch_engaged(d, dd, rule):
    """Whether the one-way clutch transmits torque at windup d (rad), windup rate dd (rad/s) under the
    engagement rule code rule: WINDUP d > 0, WINDUP_RATE d' > 0, ALWAYS (a ratcheting law applies its rule to
    the ratcheted windup; the loop moves the spring's zero while overrunning)."""
    if rule == WINDUP_RATE:
        return dd > 0.0
    if rule == ALWAYS:
        return True
    return d > 0.0


@njit(cache=True, inline="always")
def _power(x, e):
    """x**e for x >= 0, exact for the exponents 1 and 0 (0**0 = 1)."""
    if e == 1.0:
        return x
    if e == 0.0:
        return 1.0
    return x**e


@njit(cache=True, inline="always")
def _power_slope(x, e):
    """d(x**e)/dx = e x**(e-1) for x >= 0; 0 where it is infinite (x = 0, e < 1)."""
    if e == 1.0:
        return 1.0
    if e == 0.0 or (x == 0.0 and e < 1.0):
        return 0.0
    return e * x ** (e - 1.0)


@njit(cache=True, inline="always")
def clutch_torque(d, dd, rule, kc, cc, exponents):
    """Clutch torque T_C (N m) and its slopes dT/dd (N m/rad), dT/dd' (N m s/rad).

    While engaged (:func:`clutch_engaged` under rule) T_C = K_c sign(d)|d|^a +
    C_c sign(d')|d'|^b |d|^c, else 0 (K_c in N m/rad, C_c in N m s/rad).
    exponents = (a, b, c), or None for the linear law a = b = 1, c = 0, which
    compiles to a branch-free select: numba compiles one specialisation per
    argument type and, for a None argument, drops the power law's code
    before typing (see :mod:`twospeed.core.kernels`).
    """
    if exponents is None:
        on = clutch_engaged(d, dd, rule)
        return (kc * d + cc * dd if on else 0.0), (kc if on else 0.0), (cc if on else 0.0)
    exp_a, exp_b, exp_c = exponents
    if not clutch_engaged(d, dd, rule):
        return 0.0, 0.0, 0.0
    ad = abs(d)
    add = abs(dd)
    spring = kc * math.copysign(_power(ad, exp_a), d)
    k_spring = kc * _power_slope(ad, exp_a)
    damper = 0.0
    k_damper_d = 0.0
    gain = _power(ad, exp_c)
    k_damper_w = cc * _power_slope(add, exp_b) * gain
    if dd != 0.0:
        rate = math.copysign(_power(add, exp_b), dd)
        damper = cc * rate * gain
        k_damper_d = cc * rate * math.copysign(_power_slope(ad, exp_c), d)
    return spring + damper, k_spring + k_damper_d, k_damper_w
