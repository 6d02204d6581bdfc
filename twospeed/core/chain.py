"""The chain in element coordinates: element forces, the stage's accelerations and its tangent, coordinate maps.

The loops integrate the element deflections ``p = G theta`` of the incidence
matrix G of :func:`twospeed.model.dofs.incidence_matrix` (mesh displacements
u_12, u_34 in m, shaft twists s_1, s_2 and the clutch windup d in rad,
measured from the spring's zero) plus theta_1 as the rigid-body coordinate, as
6-tuples ``(p, w)`` of positions and rates in the order of
:data:`twospeed.model.dofs.ELEMENTS` then :data:`twospeed.model.dofs.RIGID`.
With body accelerations M^-1 (tau - G^T phi) for element forces phi and
external torques tau = (T_D, 0, 0, 0, 0, -T_L),

    p'' = G M^-1 tau - (G M^-1 G^T) phi,   theta_1'' = (T_D - G_00 phi_0) / I_1

and G M^-1 G^T is tridiagonal because element e joins bodies e and e + 1
(the chain of dofs). The transformation is exact and invertible, so the
kernels hold for any T_D and T_L, balanced or not. The tuples below spell the
tridiagonal rows and the chain's inverse out for five elements (numba keeps
them in registers); tests/test_chain.py checks each against G itself.

Conventions: those of :mod:`twospeed.core.kernels`.
"""

from __future__ import annotations

from numba import njit

from ..model.dofs import E_CLUTCH, E_MESH12, E_MESH34, E_SHAFT1, E_SHAFT2, N_BODIES, N_ELEMENTS, RIGID
from ..model.equations import P_CC, P_ENGAGEMENT, P_EXP_A, P_EXP_B, P_EXP_C, P_KC, P_WINDUP_REF
from ..model.laws import clutch_engaged, clutch_torque, mesh_force, shaft_torque
from .excitation import X_DE12, X_DE34, X_E12, X_E34, X_K12, X_K34
from .model_constants import (
    M_A0,
    M_B12,
    M_B34,
    M_BOUND12,
    M_BOUND34,
    M_BOUND_WINDUP,
    M_C12,
    M_C34,
    M_CA1,
    M_CA2,
    M_CC,
    M_COUPLING,
    M_DIAG,
    M_ENGAGEMENT,
    M_G_NEXT,
    M_G_OWN,
    M_KA1,
    M_KA2,
    M_KC,
    M_RIGID_DRIVE,
    M_RIGID_FORCE,
    model_constants,
)

__all__ = ["rhs", "clutch_state"]


@njit(cache=True, inline="always")
def _element_forces(p, w, ex, c, exponents):
    """Forces phi (N, N m; element order) at positions p, rates w, excitation ex, and their slopes kp, kw."""
    f12, kp12, kw12 = mesh_force(p[E_MESH12] - ex[X_E12], w[E_MESH12] - ex[X_DE12], ex[X_K12], c[M_B12], c[M_C12])
    ts1, kps1, kws1 = shaft_torque(p[E_SHAFT1], w[E_SHAFT1], c[M_KA1], c[M_CA1])
    tc, kpc, kwc = clutch_torque(p[E_CLUTCH], w[E_CLUTCH], c[M_ENGAGEMENT], c[M_KC], c[M_CC], exponents)
    ts2, kps2, kws2 = shaft_torque(p[E_SHAFT2], w[E_SHAFT2], c[M_KA2], c[M_CA2])
    f34, kp34, kw34 = mesh_force(p[E_MESH34] - ex[X_E34], w[E_MESH34] - ex[X_DE34], ex[X_K34], c[M_B34], c[M_C34])
    return (f12, ts1, tc, ts2, f34), (kp12, kps1, kpc, kps2, kp34), (kw12, kws1, kwc, kws2, kw34)


@njit(cache=True, fastmath={"contract"})
def _stage(p, w, ex, c, exponents):
    """Accelerations (6-tuple: elements, then the rigid body) and the force slopes kp, kw of a stage.

    exponents: the clutch law's (a, b, c), or None for the linear law (see laws.clutch_torque).

    The external torques act on the end bodies of the chain (gears 1 and 4),
    so G M^-1 tau vanishes for the inner elements and is left out of their rows.
    """
    phi, kp, kw = _element_forces(p, w, ex, c, exponents)
    d = M_DIAG
    n = M_COUPLING
    a = M_A0
    acc = (
        (c[a] + c[n] * phi[1]) - c[d] * phi[0],
        (c[n + 1] * phi[2] - c[d + 1] * phi[1]) + c[n] * phi[0],
        (c[n + 1] * phi[1] + c[n + 2] * phi[3]) - c[d + 2] * phi[2],
        (c[n + 2] * phi[2] - c[d + 3] * phi[3]) + c[n + 3] * phi[4],
        (c[a + 4] + c[n + 3] * phi[3]) - c[d + 4] * phi[4],
        c[M_RIGID_DRIVE] - c[M_RIGID_FORCE] * phi[0],
    )
    return acc, kp, kw


@njit(cache=True, inline="always")
def _stage_tangent(s, kp, kw, c, out, ncol):
    """out = J s for the stage Jacobian J of the element coordinates (rows: 5 deflections, 5 rates).

    d(p'') = -(G M^-1 G^T)(kp dp + kw dw): tridiagonal, see :func:`_stage`.
    """
    d = M_DIAG
    n = M_COUPLING
    for col in range(ncol):
        f0 = kp[0] * s[0, col] + kw[0] * s[5, col]
        f1 = kp[1] * s[1, col] + kw[1] * s[6, col]
        f2 = kp[2] * s[2, col] + kw[2] * s[7, col]
        f3 = kp[3] * s[3, col] + kw[3] * s[8, col]
        f4 = kp[4] * s[4, col] + kw[4] * s[9, col]
        for r in range(N_ELEMENTS):
            out[r, col] = s[N_ELEMENTS + r, col]
        out[5, col] = c[n] * f1 - c[d] * f0
        out[6, col] = c[n] * f0 - c[d + 1] * f1 + c[n + 1] * f2
        out[7, col] = c[n + 1] * f1 - c[d + 2] * f2 + c[n + 2] * f3
        out[8, col] = c[n + 2] * f2 - c[d + 3] * f3 + c[n + 3] * f4
        out[9, col] = c[n + 3] * f3 - c[d + 4] * f4


# ---- coordinates ----

@njit(cache=True, inline="always")
def _chain_to_bodies(first, q, c):
    """Body values (6-tuple) from the first body's value and element values q: inverse of G along the chain."""
    b1 = (c[M_G_OWN] * first - q[0]) / (-c[M_G_NEXT])
    b2 = (c[M_G_OWN + 1] * b1 - q[1]) / (-c[M_G_NEXT + 1])
    b3 = (c[M_G_OWN + 2] * b2 - q[2]) / (-c[M_G_NEXT + 2])
    b4 = (c[M_G_OWN + 3] * b3 - q[3]) / (-c[M_G_NEXT + 3])
    b5 = (c[M_G_OWN + 4] * b4 - q[4]) / (-c[M_G_NEXT + 4])
    return first, b1, b2, b3, b4, b5


@njit(cache=True, inline="always")
def _bodies_to_chain(b, c):
    """Element values G b (5-tuple) of body values b."""
    return (c[M_G_OWN] * b[0] + c[M_G_NEXT] * b[1], c[M_G_OWN + 1] * b[1] + c[M_G_NEXT + 1] * b[2],
            c[M_G_OWN + 2] * b[2] + c[M_G_NEXT + 2] * b[3], c[M_G_OWN + 3] * b[3] + c[M_G_NEXT + 3] * b[4],
            c[M_G_OWN + 4] * b[4] + c[M_G_NEXT + 4] * b[5])


@njit(cache=True, fastmath={"contract"})
def _to_relative(x, wref, c):
    """Positions and rates (6-tuples) of the absolute state x; the windup is measured from wref (rad)."""
    q = _bodies_to_chain((x[0], x[1], x[2], x[3], x[4], x[5]), c)
    r = _bodies_to_chain((x[6], x[7], x[8], x[9], x[10], x[11]), c)
    return (q[0], q[1], q[2] - wref, q[3], q[4], x[0]), (r[0], r[1], r[2], r[3], r[4], x[N_BODIES])


@njit(cache=True, fastmath={"contract"})
def _to_absolute(p, w, wref, c, x):
    """Write the absolute state of relative positions p and rates w (windup from wref, rad) into x."""
    th = _chain_to_bodies(p[RIGID], (p[0], p[1], p[2] + wref, p[3], p[4]), c)
    om = _chain_to_bodies(w[RIGID], w, c)
    for i in range(N_BODIES):
        x[i] = th[i]
        x[N_BODIES + i] = om[i]


@njit(cache=True, inline="always")
def _blown_up(p, w, ex, c):
    """Whether the state is non-finite or beyond the physical bounds (mesh deflections, windup)."""
    if not (abs(p[E_MESH12] - ex[X_E12]) <= c[M_BOUND12] and abs(p[E_MESH34] - ex[X_E34]) <= c[M_BOUND34]):
        return True
    if not (p[E_CLUTCH] <= c[M_BOUND_WINDUP]):
        return True
    # x * 0 is 0 for finite x and NaN otherwise: one test for all twelve.
    z = (p[0] * 0.0 + p[1] * 0.0 + p[2] * 0.0 + p[3] * 0.0 + p[4] * 0.0 + p[5] * 0.0
         + w[0] * 0.0 + w[1] * 0.0 + w[2] * 0.0 + w[3] * 0.0 + w[4] * 0.0 + w[5] * 0.0)
    return z != 0.0


# ---- the stage as the tests call it ----

@njit(cache=True)
def rhs(x, excitation, torques, v, out):
    """Write dx/dt of the six-body model into out: the stage the loops evaluate, in absolute coordinates.

    excitation = (k_12, e_12, de_12/dt, k_34, e_34, de_34/dt) in N/m, m, m/s; torques = (T_D, T_L) in N m.
    """
    c = model_constants(v, torques[0], torques[1])
    wref = v[P_WINDUP_REF]
    p, w = _to_relative(x, wref, c)
    if v[P_EXP_A] == 1.0 and v[P_EXP_B] == 1.0 and v[P_EXP_C] == 0.0:
        acc, _, _ = _stage(p, w, excitation, c, None)
    else:
        acc, _, _ = _stage(p, w, excitation, c, (v[P_EXP_A], v[P_EXP_B], v[P_EXP_C]))
    rates = _chain_to_bodies(w[RIGID], w, c)
    accelerations = _chain_to_bodies(acc[RIGID], acc, c)
    for i in range(N_BODIES):
        out[i] = rates[i]
        out[N_BODIES + i] = accelerations[i]


@njit(cache=True)
def clutch_state(d, dd, v):
    """(T_C in N m, engaged) of the clutch at windup d (rad) and rate dd (rad/s), any exponents."""
    tc, _, _ = clutch_torque(d, dd, v[P_ENGAGEMENT], v[P_KC], v[P_CC], (v[P_EXP_A], v[P_EXP_B], v[P_EXP_C]))
    return tc, clutch_engaged(d, dd, v[P_ENGAGEMENT])
