"""Compiled numba kernels: the one physics code path of the project.

Every integrator of the project steps the same compiled equations: the
element laws of :mod:`twospeed.model.laws`, the chain of :mod:`twospeed.model.dofs`, the
RK4 step of this module (:func:`_rk4_step`, with its tangent
:func:`_rk4_tangent` for the shooting method of :mod:`twospeed.core.shooting`) and
one time-stepping loop (:func:`_integrate`; :mod:`twospeed.core.ensemble`
steps many states at once with the same step, blow-up test and statistics
:func:`_recorded`). Its two users differ only in how the mesh phases of a
stage are produced:

- constant speed (the sweeps, :func:`integrate_point`,
  :func:`integrate_history`): the excitation comes from a table built once per
  step grid. With ``n`` RK4 steps per pair-12 mesh period and z_3/z_2 = p/q in
  lowest terms, both excitations repeat after q pair-12 periods, so a table of
  ``2 q n`` half-step samples holds every RK4 stage;
- variable speed (torque-driven runs, the FMU, :mod:`twospeed.core.drive`): the
  phases are the rotation angles of the stage, psi_1 = z_1 theta_1 and
  psi_2 = z_3 theta_3 (rad), with mesh frequencies z_1 omega_1 and z_3 omega_3
  (rad/s) in the STE rate; the sprag law's ratchet moves the clutch spring's
  zero (v[P_WINDUP_REF]) after every step that ends overrunning. The loop
  carries (cos psi, sin psi) and rotates them through each stage's angle
  increment (a short series, :func:`_rotation`), so a step needs no
  trigonometry; every PHASE_RESYNC_STEPS steps and at every call they are
  taken afresh from the angles.

The mesh stiffness is evaluated as polynomials in cos psi
(:func:`mesh_constants`, :func:`twospeed.model.laws.mesh_excitation_cs`), the same
numbers for both users.

Conventions: float64 arrays and scalars only, no Python objects; the model is
the packed vector ``v`` of :func:`twospeed.model.equations.pack` and the state is
laid out as in :mod:`twospeed.model.dofs`. Every kernel is ``cache=True`` and runs
unchanged (slowly) under ``NUMBA_DISABLE_JIT=1``; tests compare them with the
plain-Python oracle of :mod:`twospeed.model.equations` (tests/test_equations.py,
tests/test_fast_kernels.py, tests/fmu/test_drive.py).

Relative coordinates. The loop integrates the element deflections ``G theta``
of the incidence matrix G (mesh displacements u_12, u_34 in m, shaft twists
s_1, s_2 and the clutch windup d in rad, measured from the spring's zero)
plus theta_1 as the rigid-body coordinate, as 6-tuples ``(p, w)`` of
positions and rates in the order of :data:`twospeed.model.dofs.ELEMENTS` then
:data:`twospeed.model.dofs.RIGID`. With body accelerations M^-1 (tau - G^T phi)
for element forces phi and external torques tau = (T_D, 0, 0, 0, 0, -T_L),

    p'' = G M^-1 tau - (G M^-1 G^T) phi,   theta_1'' = (T_D - G_00 phi_0) / I_1

and G M^-1 G^T is tridiagonal because each body joins neighbouring elements
of the chain. The transformation is exact and invertible, so the kernels
hold for any T_D and T_L, balanced or not. They are written for speed,
within these rules:

- Helpers of the inner loop are ``inline="always"`` and take scalars and
  tuples only: an array passed to an inlined helper costs atomic reference
  counting on every call. The helpers called at every RK4 stage
  (:func:`_stage`, :func:`_rotated`, :func:`_excitation_at`) are the
  exception: numba's inliner re-translates an inlined function and
  everything it inlines at each call site, which made the cold compile of a
  loop several times longer, while LLVM inlines these separately compiled
  functions anyway (the same run time; both measured in
  benchmarks/bench_core.py). They state the loop's fastmath flags, so they
  compile the same whichever caller needs them first.
- The loop is compiled with ``fastmath={"contract"}`` only (fused
  multiply-add); no reassociation, no finite-math assumptions. Results agree
  with the uncompiled code and the straightforward evaluation to rounding
  (about 1e-12 relative over a short run; 1e-9 is the tested bound).
  The helpers the loops call without inlining (model_constants,
  mesh_constants, _to_relative, _to_absolute) state the same flags: numba
  compiles a callee that sets none with the flags of the caller that first
  needs it and caches that, so the compiled code, and the results in their
  last bits, would depend on which kernel a process ran first.
- The clutch law with the default exponents (a = b = 1, c = 0) compiles to a
  branch-free select; any other exponents compile a second specialisation
  (``general`` not None) that evaluates the power law.
- No division, modulo or array temporaries inside the loop; the blow-up
  test stays per step, so a failure still reports its step and state.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit
from numpy.polynomial import chebyshev, polynomial

from ..model.dofs import E_CLUTCH, E_MESH12, E_MESH34, E_SHAFT1, E_SHAFT2, N_BODIES, N_ELEMENTS, N_STATES, RIGID
from ..model.equations import (
    P_A1,
    P_A2,
    P_B1,
    P_B2,
    P_BOUND1,
    P_BOUND2,
    P_BOUND_WINDUP,
    P_C12,
    P_C34,
    P_CA1,
    P_CA2,
    P_CC,
    P_EA1,
    P_EA2,
    P_EPS1,
    P_EPS2,
    P_EXP_A,
    P_EXP_B,
    P_EXP_C,
    P_G_NEXT,
    P_G_OWN,
    P_I1,
    P_KA1,
    P_KA2,
    P_KC,
    P_KTP1,
    P_KTP2,
    P_LAW,
    P_PHE1,
    P_PHE2,
    P_PHI1,
    P_PHI2,
    P_WINDUP_REF,
    P_Z1,
    P_Z3,
)
from ..model.laws import (
    SPRAG,
    clutch_engaged,
    clutch_torque,
    mesh_excitation,
    mesh_excitation_cs,
    mesh_force,
    shaft_torque,
)
from ..model.parameters import N_HARMONICS

# ---- excitation columns: table columns (STE rates per radian of phase) and stage tuples (rates per second) ----
X_K1, X_E1, X_DE1, X_K2, X_E2, X_DE2 = range(6)
N_EXC = 6

# ---- statistics accumulated over the recorded steps (see metrics.py) ----
(
    S_COUNT,
    S_SHIFT_DTE1, S_SUM_DTE1, S_SQ_DTE1,
    S_SHIFT_DTE2, S_SUM_DTE2, S_SQ_DTE2,
    S_SHIFT_WINDUP, S_SUM_WINDUP, S_SQ_WINDUP,
    S_MAX_F1, S_MIN_F1, S_MAX_F2, S_MIN_F2,
    S_LOSS1, S_LOSS2, S_BACK1, S_BACK2, S_OVERRUN,
    S_SIZE,
) = range(20)

#: Return codes of the integrators (>= 0: finished; a negative code is -(1 + failing step)).
OK = 0

# ---- the model constants of a run, as one tuple of scalars (see model_constants) ----
M_A0 = 0  # G M^-1 tau, one per element (m/s^2 or rad/s^2); nonzero for the end elements only (see _stage)
M_DIAG = M_A0 + N_ELEMENTS  # diagonal of G M^-1 G^T
M_COUPLING = M_DIAG + N_ELEMENTS  # -(G M^-1 G^T)[e, e + 1], one per neighbouring pair
_M_SCALARS = M_COUPLING + N_ELEMENTS - 1
(
    M_RIGID_DRIVE, M_RIGID_FORCE,  # theta_1'' = M_RIGID_DRIVE - M_RIGID_FORCE F_12
    M_B12, M_C12, M_KA1, M_CA1, M_LAW, M_KC, M_CC, M_EXP_A, M_EXP_B, M_EXP_C, M_KA2, M_CA2, M_B34, M_C34,
    M_BOUND12, M_BOUND34, M_BOUND_WINDUP, M_Z1, M_Z3,
) = range(_M_SCALARS, _M_SCALARS + 21)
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
        v[P_B1], v[P_C12], v[P_KA1], v[P_CA1], v[P_LAW], v[P_KC], v[P_CC], v[P_EXP_A], v[P_EXP_B], v[P_EXP_C],
        v[P_KA2], v[P_CA2], v[P_B2], v[P_C34],
        v[P_BOUND1], v[P_BOUND2], v[P_BOUND_WINDUP], v[P_Z1], v[P_Z3],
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
    ktp, eps, amp, phase, ea, phe = ((P_KTP1, P_EPS1, P_A1, P_PHI1, P_EA1, P_PHE1) if pair == 0
                                     else (P_KTP2, P_EPS2, P_A2, P_PHI2, P_EA2, P_PHE2))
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


@njit(cache=True, inline="always")
def _mesh_row(mesh, pair):
    """Row pair of :func:`mesh_array` as the tuple of :func:`mesh_constants`."""
    r = mesh[pair]
    return ((r[0], r[1], r[2], r[3], r[4], r[5]), (r[6], r[7], r[8], r[9], r[10]), r[11], r[12])


@njit(cache=True)
def _is_linear_clutch(v):
    """Whether the clutch law of v has the default exponents a = b = 1, c = 0 (spring and damper linear)."""
    return v[P_EXP_A] == 1.0 and v[P_EXP_B] == 1.0 and v[P_EXP_C] == 0.0


def clutch_specialization(v: np.ndarray) -> bool | None:
    """The ``general`` argument of the compiled loops for v: None for the linear clutch law, else True."""
    return None if _is_linear_clutch(v) else True


# ---- pointwise physics: excitation, element forces, accelerations ----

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


@njit(cache=True, inline="always")
def _element_forces(p, w, ex, c, general):
    """Forces phi (N, N m; element order) at positions p, rates w, excitation ex, and their slopes kp, kw."""
    f12, kp12, kw12 = mesh_force(p[E_MESH12] - ex[X_E1], w[E_MESH12] - ex[X_DE1], ex[X_K1], c[M_B12], c[M_C12])
    ts1, kps1, kws1 = shaft_torque(p[E_SHAFT1], w[E_SHAFT1], c[M_KA1], c[M_CA1])
    tc, kpc, kwc = clutch_torque(p[E_CLUTCH], w[E_CLUTCH], c[M_LAW], c[M_KC], c[M_CC],
                                 c[M_EXP_A], c[M_EXP_B], c[M_EXP_C], general)
    ts2, kps2, kws2 = shaft_torque(p[E_SHAFT2], w[E_SHAFT2], c[M_KA2], c[M_CA2])
    f34, kp34, kw34 = mesh_force(p[E_MESH34] - ex[X_E2], w[E_MESH34] - ex[X_DE2], ex[X_K2], c[M_B34], c[M_C34])
    return (f12, ts1, tc, ts2, f34), (kp12, kps1, kpc, kps2, kp34), (kw12, kws1, kwc, kws2, kw34)


@njit(cache=True, fastmath={"contract"})
def _stage(p, w, ex, c, general):
    """Accelerations (6-tuple: elements, then the rigid body) and the force slopes kp, kw of a stage.

    The external torques act on the end bodies of the chain (gears 1 and 4),
    so G M^-1 tau vanishes for the inner elements and is left out of their rows.
    """
    phi, kp, kw = _element_forces(p, w, ex, c, general)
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


@njit(cache=True)
def rhs(x, k1, e1, de1, k2, e2, de2, torque_drive, torque_load, v, out):
    """Write dx/dt of the six-body model into out for the given excitation: the stage the loops evaluate."""
    c = model_constants(v, torque_drive, torque_load)
    wref = v[P_WINDUP_REF]
    p, w = _to_relative(x, wref, c)
    general = None if _is_linear_clutch(v) else True
    acc, _, _ = _stage(p, w, (k1, e1, de1, k2, e2, de2), c, general)
    rates = _chain_to_bodies(w[RIGID], w, c)
    accelerations = _chain_to_bodies(acc[RIGID], acc, c)
    for i in range(N_BODIES):
        out[i] = rates[i]
        out[N_BODIES + i] = accelerations[i]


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


# ---- excitation of a stage ----

@njit(cache=True, inline="always")
def _row(tab, j, omega_m1, omega_m2):
    """Excitation of table row j as a stage tuple (k1, e1, de1/dt, k2, e2, de2/dt)."""
    return (tab[j, X_K1], tab[j, X_E1], tab[j, X_DE1] * omega_m1,
            tab[j, X_K2], tab[j, X_E2], tab[j, X_DE2] * omega_m2)


@njit(cache=True, inline="always")
def _table_start(tab, j_start, omega_m1, omega_m2):
    """(steps in the table, the table step of overall step j_start, its start excitation): the table wraps."""
    steps_in_table = tab.shape[0] // 2
    j = j_start % steps_in_table
    return steps_in_table, j, _row(tab, 2 * j, omega_m1, omega_m2)


@njit(cache=True, inline="always")
def _step_rows(tab, j, omega_m1, omega_m2):
    """Mid-step and end-of-step excitation of table step j: rows 2 j + 1 and 2 j + 2 (the last wraps to row 0)."""
    j2 = 2 * j + 2
    if j2 == tab.shape[0]:
        j2 = 0
    return _row(tab, 2 * j + 1, omega_m1, omega_m2), _row(tab, j2, omega_m1, omega_m2)


@njit(cache=True, inline="always")
def _gear3(first, q, c):
    """Gear 3's value (angle or rate) from gear 1's value and element values q along the chain (_chain_to_bodies)."""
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
    k1, e1, de1 = mesh_excitation_cs(ph[0], ph[1], m12)
    k2, e2, de2 = mesh_excitation_cs(ph[2], ph[3], m34)
    return k1, e1, de1 * rates[0], k2, e2, de2 * rates[1]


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


@njit(cache=True)
def excitation_table(n_per_period, n_periods, mesh_ratio, v):
    """Excitation at every half step of n_periods pair-12 periods from phases 0: shape (2 n n_periods, 6).

    Columns X_K1, X_E1, X_DE1, X_K2, X_E2, X_DE2; the STE rates are stored per
    radian of mesh phase (de/dpsi, m/rad) so one table serves every speed.
    Row j holds phases psi_1 = j pi / n and psi_2 = mesh_ratio psi_1. Pair 12
    is evaluated over one mesh period (2 n rows) and repeated.
    """
    m = 2 * n_per_period * n_periods
    tab = np.empty((m, N_EXC))
    dpsi = math.pi / n_per_period  # half a step of pair 12, rad
    m1 = min(2 * n_per_period, m)
    _fill_excitation(tab, X_K1, m1, dpsi, mesh_constants(v, 0))
    for j in range(m1, m):
        for col in range(X_K1, X_DE1 + 1):
            tab[j, col] = tab[j - m1, col]
    _fill_excitation(tab, X_K2, m, mesh_ratio * dpsi, mesh_constants(v, 1))
    return tab


@njit(cache=True)
def _fill_excitation(tab, col, rows, dpsi, m):
    """Columns col .. col+2 (k, e, de/dpsi) of tab for phases psi = dpsi * j, j < rows."""
    for j in range(rows):
        tab[j, col], tab[j, col + 1], tab[j, col + 2] = mesh_excitation(dpsi * j, m)


# ---- the RK4 step and its tangent ----

@njit(cache=True, inline="always")
def _axpy6(x, a, y):
    return (x[0] + a * y[0], x[1] + a * y[1], x[2] + a * y[2],
            x[3] + a * y[3], x[4] + a * y[4], x[5] + a * y[5])


@njit(cache=True, inline="always")
def _rk4_sum6(x, a, k1, k2, k3, k4):
    return (
        x[0] + a * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0]),
        x[1] + a * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1]),
        x[2] + a * (k1[2] + 2.0 * k2[2] + 2.0 * k3[2] + k4[2]),
        x[3] + a * (k1[3] + 2.0 * k2[3] + 2.0 * k3[3] + k4[3]),
        x[4] + a * (k1[4] + 2.0 * k2[4] + 2.0 * k3[4] + k4[4]),
        x[5] + a * (k1[5] + 2.0 * k2[5] + 2.0 * k3[5] + k4[5]),
    )


@njit(cache=True, inline="always")
def _rk4_step(p, w, ex1, ex_mid, ex_end, ph, h, c, general, m12, m34, by_angle):
    """One classical RK4 step of (p, w) of size h (s).

    ex1 is the excitation at the step's start. by_angle None (constant speed):
    ex_mid serves stages 2 and 3, ex_end stage 4 and the step's end, ph is
    ignored. Otherwise every stage's excitation comes from its own angles: ph
    holds the phases at the step's start (see _phases) and each stage rotates
    them through its angle increment, the stage's step fraction times the
    previous stage's phase rates (:func:`_rotated`; no trigonometry), the
    step's end through the RK4 increment; ex_mid, ex_end are ignored.
    Returns the new positions, rates, the excitation and phases at the new
    state and the force slopes of the four stages (kp1, kw1, ..., kp4, kw4)
    for :func:`_rk4_tangent`.
    """
    hh = 0.5 * h
    a1, kp1, kw1 = _stage(p, w, ex1, c, general)
    p2 = _axpy6(p, hh, w)
    w2 = _axpy6(w, hh, a1)
    if by_angle is not None:
        r1 = _mesh_rates(w, c)
        r2 = _mesh_rates(w2, c)
        ex_mid = _excitation_at(_rotated(ph, hh, r1), r2, m12, m34)
    a2, kp2, kw2 = _stage(p2, w2, ex_mid, c, general)
    p3 = _axpy6(p, hh, w2)
    w3 = _axpy6(w, hh, a2)
    if by_angle is not None:
        r3 = _mesh_rates(w3, c)
        ex_mid = _excitation_at(_rotated(ph, hh, r2), r3, m12, m34)
    a3, kp3, kw3 = _stage(p3, w3, ex_mid, c, general)
    p4 = _axpy6(p, h, w3)
    w4 = _axpy6(w, h, a3)
    if by_angle is not None:
        r4 = _mesh_rates(w4, c)
        ex_end = _excitation_at(_rotated(ph, h, r3), r4, m12, m34)
    a4, kp4, kw4 = _stage(p4, w4, ex_end, c, general)
    h6 = h / 6.0
    p_new = _rk4_sum6(p, h6, w, w2, w3, w4)
    w_new = _rk4_sum6(w, h6, a1, a2, a3, a4)
    if by_angle is not None:
        # the angles' RK4 increment: h / 6 times the weighted sum of the stages' phase rates
        ph = _rotated(ph, h6, (r1[0] + 2.0 * r2[0] + 2.0 * r3[0] + r4[0], r1[1] + 2.0 * r2[1] + 2.0 * r3[1] + r4[1]))
        ex_end = _excitation_at(ph, _mesh_rates(w_new, c), m12, m34)
    return p_new, w_new, ex_end, ph, (kp1, kw1, kp2, kw2, kp3, kw3, kp4, kw4)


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


@njit(cache=True, inline="always")
def _rk4_tangent(sens, slopes, h, c, ncol, work):
    """Advance the sensitivity sens (10 x >= ncol, element coordinates) through the RK4 step of slopes.

    The exact derivative of the discrete map for constant-speed excitation
    (the slopes are piecewise constant; see :mod:`twospeed.model.laws`). work is
    a tuple of five arrays shaped like sens.
    """
    s2, d1, d2, d3, d4 = work
    rows = 2 * N_ELEMENTS
    hh = 0.5 * h
    _stage_tangent(sens, slopes[0], slopes[1], c, d1, ncol)
    for r in range(rows):
        for col in range(ncol):
            s2[r, col] = sens[r, col] + hh * d1[r, col]
    _stage_tangent(s2, slopes[2], slopes[3], c, d2, ncol)
    for r in range(rows):
        for col in range(ncol):
            s2[r, col] = sens[r, col] + hh * d2[r, col]
    _stage_tangent(s2, slopes[4], slopes[5], c, d3, ncol)
    for r in range(rows):
        for col in range(ncol):
            s2[r, col] = sens[r, col] + h * d3[r, col]
    _stage_tangent(s2, slopes[6], slopes[7], c, d4, ncol)
    h6 = h / 6.0
    for r in range(rows):
        for col in range(ncol):
            sens[r, col] += h6 * (d1[r, col] + 2.0 * d2[r, col] + 2.0 * d3[r, col] + d4[r, col])


@njit(cache=True, inline="always")
def _blown_up(p, w, ex, c):
    """Whether the state is non-finite or beyond the physical bounds (mesh deflections, windup)."""
    if not (abs(p[E_MESH12] - ex[X_E1]) <= c[M_BOUND12] and abs(p[E_MESH34] - ex[X_E2]) <= c[M_BOUND34]):
        return True
    if not (p[E_CLUTCH] <= c[M_BOUND_WINDUP]):
        return True
    # x * 0 is 0 for finite x and NaN otherwise: one test for all twelve.
    z = (p[0] * 0.0 + p[1] * 0.0 + p[2] * 0.0 + p[3] * 0.0 + p[4] * 0.0 + p[5] * 0.0
         + w[0] * 0.0 + w[1] * 0.0 + w[2] * 0.0 + w[3] * 0.0 + w[4] * 0.0 + w[5] * 0.0)
    return z != 0.0


# ---- running statistics of the recorded steps (the S_* layout; metrics.py turns them into a sweep row) ----

#: Statistics before the first recorded step, as the tuple :func:`_recorded` updates.
_NO_RECORD = (0.0,) * S_SIZE
assert S_SIZE == 19, "_statistics_at spells out nineteen statistics"


@njit(cache=True)
def _statistics_at(stats, start, stride):
    """The statistics stored at stats[start + s * stride], s in the S_* order, as the tuple :func:`_recorded`
    updates (stats flat: stride 1 for one accumulator, the lane count for the ensemble's blocks).

    Not inlined by numba: it takes an array (LLVM inlines it, without the reference counting)."""
    return (stats[start], stats[start + stride], stats[start + 2 * stride], stats[start + 3 * stride],
            stats[start + 4 * stride], stats[start + 5 * stride], stats[start + 6 * stride],
            stats[start + 7 * stride], stats[start + 8 * stride], stats[start + 9 * stride],
            stats[start + 10 * stride], stats[start + 11 * stride], stats[start + 12 * stride],
            stats[start + 13 * stride], stats[start + 14 * stride], stats[start + 15 * stride],
            stats[start + 16 * stride], stats[start + 17 * stride], stats[start + 18 * stride])


@njit(cache=True)
def _store_statistics(stats, start, stride, acc):
    """Write the statistics tuple acc to stats[start + s * stride] (see :func:`_statistics_at`)."""
    (stats[start], stats[start + stride], stats[start + 2 * stride], stats[start + 3 * stride],
     stats[start + 4 * stride], stats[start + 5 * stride], stats[start + 6 * stride],
     stats[start + 7 * stride], stats[start + 8 * stride], stats[start + 9 * stride],
     stats[start + 10 * stride], stats[start + 11 * stride], stats[start + 12 * stride],
     stats[start + 13 * stride], stats[start + 14 * stride], stats[start + 15 * stride],
     stats[start + 16 * stride], stats[start + 17 * stride], stats[start + 18 * stride]) = acc


@njit(cache=True, inline="always")
def _recorded(acc, p, w, ex, c, on):
    """The statistics tuple acc (S_* order) with the step ending at (p, w) and excitation ex added when on.

    DTEs and windup are accumulated as sums and squares shifted by their first
    recorded value (no cancellation over long records), the mesh forces (N) by
    their extremes, contact loss (|q| <= b), back-flank contact (q < -b) and
    overrunning (clutch disengaged) as step counts. on False returns acc
    unchanged (an ensemble member that blew up), by selects, not a branch,
    so that a loop over members still vectorises.
    """
    b1 = c[M_B12]
    b2 = c[M_B34]
    q12 = p[E_MESH12] - ex[X_E1]
    q34 = p[E_MESH34] - ex[X_E2]
    f12, _, _ = mesh_force(q12, w[E_MESH12] - ex[X_DE1], ex[X_K1], b1, c[M_C12])
    f34, _, _ = mesh_force(q34, w[E_MESH34] - ex[X_DE2], ex[X_K2], b2, c[M_C34])
    dte1 = p[E_MESH12]
    dte2 = p[E_MESH34]
    windup = p[E_CLUTCH]
    first = acc[S_COUNT] == 0.0
    start = on and first
    sh1 = dte1 if start else acc[S_SHIFT_DTE1]
    sh2 = dte2 if start else acc[S_SHIFT_DTE2]
    shw = windup if start else acc[S_SHIFT_WINDUP]
    a1 = dte1 - sh1 if on else 0.0
    a2 = dte2 - sh2 if on else 0.0
    aw = windup - shw if on else 0.0
    return (
        acc[S_COUNT] + (1.0 if on else 0.0),
        sh1, acc[S_SUM_DTE1] + a1, acc[S_SQ_DTE1] + a1 * a1,
        sh2, acc[S_SUM_DTE2] + a2, acc[S_SQ_DTE2] + a2 * a2,
        shw, acc[S_SUM_WINDUP] + aw, acc[S_SQ_WINDUP] + aw * aw,
        f12 if on and (first or f12 > acc[S_MAX_F1]) else acc[S_MAX_F1],
        f12 if on and (first or f12 < acc[S_MIN_F1]) else acc[S_MIN_F1],
        f34 if on and (first or f34 > acc[S_MAX_F2]) else acc[S_MAX_F2],
        f34 if on and (first or f34 < acc[S_MIN_F2]) else acc[S_MIN_F2],
        acc[S_LOSS1] + (1.0 if on and abs(q12) <= b1 else 0.0),
        acc[S_LOSS2] + (1.0 if on and abs(q34) <= b2 else 0.0),
        acc[S_BACK1] + (1.0 if on and q12 < -b1 else 0.0),
        acc[S_BACK2] + (1.0 if on and q34 < -b2 else 0.0),
        acc[S_OVERRUN] + (1.0 if on and not clutch_engaged(windup, w[E_CLUTCH], c[M_LAW]) else 0.0),
    )


# ---- the time-stepping loop ----

@njit(cache=True, fastmath={"contract"})
def _integrate(x, v, mesh, torque_drive, torque_load, h, n_skip, n_record, stats, history, tab, j_start,
               omega_m1, omega_m2, by_angle, general):
    """The loop behind every time integration: n_skip + n_record RK4 steps of size h (s) from x, in place.

    mesh is :func:`mesh_array` of v.
    by_angle None: constant speed, excitation from tab (rows at half steps,
    wrapping; j_start the first step's index, omega_m1/2 the mesh frequencies
    in rad/s). Otherwise the phases come from the rotation angles and tab,
    j_start, omega_m1/2 are ignored. Under the sprag law the spring's zero
    v[P_WINDUP_REF] is ratcheted down after every step that ends overrunning.
    The n_record last steps are accumulated into stats (when it has S_SIZE
    entries) and every step's absolute state is written to history[i] (when
    history has rows). x holds the state after the last step taken, also on
    blow-up. Returns the next table index (>= 0), or -(1 + i) if step i blew up.
    """
    c = model_constants(v, torque_drive, torque_load)
    m12 = _mesh_row(mesh, 0)
    m34 = _mesh_row(mesh, 1)
    wref = v[P_WINDUP_REF]
    ratchet = v[P_LAW] == SPRAG
    p, w = _to_relative(x, wref, c)
    if by_angle is None:
        steps_in_table, j, ex = _table_start(tab, j_start, omega_m1, omega_m2)
        ph = (0.0, 0.0, 0.0, 0.0)
    else:
        steps_in_table = 1
        j = 0
        ph = _phases(p, wref, c)
        ex = _excitation_at(ph, _mesh_rates(w, c), m12, m34)
    keep_history = history.shape[0] > 0
    keep_stats = stats.shape[0] == S_SIZE
    acc = _statistics_at(stats, 0, 1) if keep_stats else _NO_RECORD
    code = OK
    to_resync = PHASE_RESYNC_STEPS
    n_total = n_skip + n_record
    for i in range(n_total):
        if by_angle is None:
            ex_mid, ex_end = _step_rows(tab, j, omega_m1, omega_m2)
        else:
            ex_mid = ex
            ex_end = ex
        p, w, ex, ph, _ = _rk4_step(p, w, ex, ex_mid, ex_end, ph, h, c, general, m12, m34, by_angle)
        if ratchet and p[E_CLUTCH] < 0.0:  # overrunning: the sprags slip, the spring's zero follows
            wref += p[E_CLUTCH]
            p = (p[0], p[1], 0.0, p[3], p[4], p[5])
        if by_angle is not None:
            to_resync -= 1
            if to_resync == 0:  # phases afresh from the angles (the ratchet keeps theta_3: p[2] + wref)
                to_resync = PHASE_RESYNC_STEPS
                ph = _phases(p, wref, c)
                ex = _excitation_at(ph, _mesh_rates(w, c), m12, m34)
        if _blown_up(p, w, ex, c):
            code = -(1 + i)
            break
        if keep_history:
            _to_absolute(p, w, wref, c, history[i])
        if keep_stats and i >= n_skip:
            acc = _recorded(acc, p, w, ex, c, True)
        j += 1
        if j == steps_in_table:
            j = 0
    _to_absolute(p, w, wref, c, x)
    if ratchet:
        if p[E_CLUTCH] == 0.0:  # ratcheted: the zero as the next call reads the windup back from x, exactly 0
            wref = _to_relative(x, 0.0, c)[0][E_CLUTCH]  # (not the round-off of the angles, +-1e-14 rad: engaged)
        v[P_WINDUP_REF] = wref
    if keep_stats:
        _store_statistics(stats, 0, 1, acc)
    return code if code < 0 else j


_NO_HISTORY = np.empty((0, N_STATES))
_NO_STATISTICS = np.empty(0)


def integrate_point(x, tab, j_start, h, omega_m1, omega_m2, n_skip, n_record, torque_drive, torque_load, v, stats):
    """RK4 at constant speed: n_skip steps of transient, then n_record steps accumulated into stats.

    x (absolute state) is advanced in place; j_start is the step index into the
    excitation table (it wraps). Returns the next step index (>= 0), or
    -(1 + i) if step i blew up (non-finite state or a bound of v exceeded);
    x then holds the state right after that step.

    A plain-Python dispatcher: it compiles (or loads) only the specialisation
    of the clutch law of v (see :func:`clutch_specialization`).
    """
    return _integrate(x, v, mesh_array(v), torque_drive, torque_load, h, n_skip, n_record, stats, _NO_HISTORY, tab,
                      j_start, omega_m1, omega_m2, None, clutch_specialization(v))


def integrate_history(x, tab, j_start, h, omega_m1, omega_m2, n_steps, torque_drive, torque_load, v, out):
    """As :func:`integrate_point` but storing the state after every step in out[i, :] (no statistics)."""
    return _integrate(x, v, mesh_array(v), torque_drive, torque_load, h, n_steps, 0, _NO_STATISTICS, out, tab,
                      j_start, omega_m1, omega_m2, None, clutch_specialization(v))


@njit(cache=True)
def clutch_state(d, dd, v):
    """(T_C in N m, engaged) of the clutch at windup d (rad) and rate dd (rad/s), any exponents."""
    tc, _, _ = clutch_torque(d, dd, v[P_LAW], v[P_KC], v[P_CC], v[P_EXP_A], v[P_EXP_B], v[P_EXP_C], True)
    return tc, clutch_engaged(d, dd, v[P_LAW])
