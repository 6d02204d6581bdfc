"""The packed model as the compiled loops read it: one tuple of scalars per run and the mesh polynomials.

:func:`model_constants` turns the packed vector ``v`` of
:func:`twospeed.model.equations.pack` into one tuple of scalars indexed by the
``M_*`` constants (numba keeps a tuple's entries in registers; an array read
would cost a load per use). An entry that is a value of ``v`` carries the name
of its ``P_*`` index (``M_B12`` is ``v[P_B12]``); the others are derived from
the chain's incidence matrix and the inertias (see :mod:`twospeed.core.chain`).

:func:`mesh_constants` writes the mesh stiffness of a pair as polynomials in
cos psi (the same numbers for the table of the constant-speed runs and the
phases of the variable-speed ones); :func:`mesh_array` keeps both pairs' in one
array for callers that step one parameter set many times.

Conventions: those of :mod:`twospeed.core.kernels` (float64 only; the helpers
the loops call without inlining state the loops' fastmath flags).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.polynomial import chebyshev, polynomial

from ..model.dofs import N_ELEMENTS
from ..model.equations import (
    P_B12,
    P_B34,
    P_BOUND12,
    P_BOUND34,
    P_BOUND_WINDUP,
    P_C12,
    P_C34,
    P_CA1,
    P_CA2,
    P_CC,
    P_ENGAGEMENT,
    P_EXP_A,
    P_EXP_B,
    P_EXP_C,
    P_G_NEXT,
    P_G_OWN,
    P_I1,
    P_KA1,
    P_KA2,
    P_KC,
    P_Z1,
    P_Z3,
    PAIR_EXCITATION,
)
from ..model.parameters import N_HARMONICS

__all__ = ["M_SIZE", "MESH_SIZE", "model_constants", "mesh_constants", "mesh_array", "clutch_exponents"]

# ---- the model constants of a run, as one tuple of scalars (see model_constants) ----
M_A0 = 0  # G M^-1 tau, one per element (m/s^2 or rad/s^2); nonzero for the end elements only (see chain._stage)
M_DIAG = M_A0 + N_ELEMENTS  # diagonal of G M^-1 G^T
M_COUPLING = M_DIAG + N_ELEMENTS  # -(G M^-1 G^T)[e, e + 1], one per neighbouring pair
_M_SCALARS = M_COUPLING + N_ELEMENTS - 1
(
    M_RIGID_DRIVE, M_RIGID_FORCE,  # theta_1'' = M_RIGID_DRIVE - M_RIGID_FORCE F_12
    M_B12, M_C12, M_KA1, M_CA1, M_ENGAGEMENT, M_KC, M_CC, M_KA2, M_CA2, M_B34, M_C34,
    M_BOUND12, M_BOUND34, M_BOUND_WINDUP, M_Z1, M_Z3,
) = range(_M_SCALARS, _M_SCALARS + 18)
M_G_OWN = M_Z3 + 1  # G[e, e]
M_G_NEXT = M_G_OWN + N_ELEMENTS  # G[e, e + 1]
M_INV_G_NEXT = M_G_NEXT + N_ELEMENTS  # -1 / G[e, e + 1]
M_SIZE = M_INV_G_NEXT + N_ELEMENTS

assert N_ELEMENTS == 5 and N_HARMONICS == 5, "the tuples below spell out five elements and five harmonics"


@njit(cache=True, fastmath={"contract"})
def model_constants(v, torque_drive, torque_load):
    """The constants of a run as a tuple indexed by the M_* constants (torques in N m)."""
    i1 = v[P_I1]
    inertia = (v[P_I1], v[P_I1 + 1], v[P_I1 + 2], v[P_I1 + 3], v[P_I1 + 4], v[P_I1 + 5])
    tau = (torque_drive, 0.0, 0.0, 0.0, 0.0, -torque_load)
    own = (v[P_G_OWN], v[P_G_OWN + 1], v[P_G_OWN + 2], v[P_G_OWN + 3], v[P_G_OWN + 4])
    nxt = (v[P_G_NEXT], v[P_G_NEXT + 1], v[P_G_NEXT + 2], v[P_G_NEXT + 3], v[P_G_NEXT + 4])
    a0 = (own[0] * tau[0] / inertia[0] + nxt[0] * tau[1] / inertia[1],
          own[1] * tau[1] / inertia[1] + nxt[1] * tau[2] / inertia[2],
          own[2] * tau[2] / inertia[2] + nxt[2] * tau[3] / inertia[3],
          own[3] * tau[3] / inertia[3] + nxt[3] * tau[4] / inertia[4],
          own[4] * tau[4] / inertia[4] + nxt[4] * tau[5] / inertia[5])
    diag = (own[0] * own[0] / inertia[0] + nxt[0] * nxt[0] / inertia[1],
            own[1] * own[1] / inertia[1] + nxt[1] * nxt[1] / inertia[2],
            own[2] * own[2] / inertia[2] + nxt[2] * nxt[2] / inertia[3],
            own[3] * own[3] / inertia[3] + nxt[3] * nxt[3] / inertia[4],
            own[4] * own[4] / inertia[4] + nxt[4] * nxt[4] / inertia[5])
    coupling = (-(nxt[0] * own[1] / inertia[1]), -(nxt[1] * own[2] / inertia[2]),
                -(nxt[2] * own[3] / inertia[3]), -(nxt[3] * own[4] / inertia[4]))
    return (
        *a0, *diag, *coupling,
        torque_drive / i1, own[0] / i1,
        v[P_B12], v[P_C12], v[P_KA1], v[P_CA1], v[P_ENGAGEMENT], v[P_KC], v[P_CC],
        v[P_KA2], v[P_CA2], v[P_B34], v[P_C34],
        v[P_BOUND12], v[P_BOUND34], v[P_BOUND_WINDUP], v[P_Z1], v[P_Z3],
        *own, *nxt, -1.0 / nxt[0], -1.0 / nxt[1], -1.0 / nxt[2], -1.0 / nxt[3], -1.0 / nxt[4],
    )


#: Monomial coefficients of the Chebyshev polynomials T_i, i = 1 .. N_HARMONICS (rows; columns: degree 0 ..
#: N_HARMONICS): cos(i psi) = T_i(cos psi).
COS_MULTIPLE = np.array([np.pad(chebyshev.cheb2poly(np.eye(i + 1)[i]), (0, N_HARMONICS - i))
                         for i in range(1, N_HARMONICS + 1)])
#: Monomial coefficients of U_{i-1} = T_i' / i (rows i = 1 .. N_HARMONICS; columns: degree 0 .. N_HARMONICS - 1):
#: sin(i psi) = sin psi U_{i-1}(cos psi).
SIN_MULTIPLE = np.array([polynomial.polyder(row)[:N_HARMONICS] / i for i, row in enumerate(COS_MULTIPLE, start=1)])


@njit(cache=True, fastmath={"contract"})
def mesh_constants(v, pair):
    """Constants of mesh pair 0 (gears 1-2) or 1 (gears 3-4) for :func:`twospeed.model.laws.mesh_excitation_cs`.

    k_tp (eps + sum_i A_i cos(i psi - phi_i)) with cos(i psi - phi_i) = cos(i psi) cos phi_i +
    sin(i psi) sin phi_i, written as polynomials in cos psi (:data:`COS_MULTIPLE`, :data:`SIN_MULTIPLE`).
    """
    ktp, eps, amp, phase, ea, phe = PAIR_EXCITATION[pair]
    on_cos = np.zeros(N_HARMONICS + 1)
    on_sin = np.zeros(N_HARMONICS)
    on_cos[0] = v[eps]
    for i in range(N_HARMONICS):
        a_cos = v[amp + i] * math.cos(v[phase + i])
        a_sin = v[amp + i] * math.sin(v[phase + i])
        for j in range(N_HARMONICS + 1):
            on_cos[j] += a_cos * COS_MULTIPLE[i, j]
        for j in range(N_HARMONICS):
            on_sin[j] += a_sin * SIN_MULTIPLE[i, j]
    k = v[ktp]
    return ((k * on_cos[0], k * on_cos[1], k * on_cos[2], k * on_cos[3], k * on_cos[4], k * on_cos[5]),
            (k * on_sin[0], k * on_sin[1], k * on_sin[2], k * on_sin[3], k * on_sin[4]),
            v[ea] * math.cos(v[phe]), v[ea] * math.sin(v[phe]))


#: Length of a row of :func:`mesh_array`: P's N_HARMONICS + 1 and Q's N_HARMONICS coefficients, e_a cos phi_e,
#: e_a sin phi_e (see :func:`twospeed.model.laws.mesh_excitation_cs`).
MESH_SIZE = 2 * N_HARMONICS + 3


@njit(cache=True)
def mesh_array(v):
    """:func:`mesh_constants` of both pairs as the rows of one array (2, MESH_SIZE): kept by callers that step
    the same parameters many times (the FMU), so a communication step spends no trigonometry on them."""
    out = np.empty((2, MESH_SIZE))
    for pair in range(2):
        on_cos, on_sin, ec, es = mesh_constants(v, pair)
        for j in range(N_HARMONICS + 1):
            out[pair, j] = on_cos[j]
        for j in range(N_HARMONICS):
            out[pair, N_HARMONICS + 1 + j] = on_sin[j]
        out[pair, MESH_SIZE - 2] = ec
        out[pair, MESH_SIZE - 1] = es
    return out


#: A row of :func:`_mesh_row` with every constant 0: the mesh-constants argument of a loop that reads a table.
ZERO_MESH_ROW = ((0.0, 0.0, 0.0, 0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0, 0.0), 0.0, 0.0)


@njit(cache=True, inline="always")
def _mesh_row(mesh, pair):
    """Row pair of :func:`mesh_array` as the tuple of :func:`mesh_constants`."""
    r = mesh[pair]
    return ((r[0], r[1], r[2], r[3], r[4], r[5]), (r[6], r[7], r[8], r[9], r[10]), r[11], r[12])


def clutch_exponents(v: np.ndarray) -> tuple[float, float, float] | None:
    """The clutch law's exponents (a, b, c) of v, or None for the linear law a = b = 1, c = 0: the argument
    the loops specialise on (see :func:`twospeed.model.laws.clutch_torque`)."""
    exponents = (float(v[P_EXP_A]), float(v[P_EXP_B]), float(v[P_EXP_C]))
    return None if exponents == (1.0, 1.0, 0.0) else exponents
