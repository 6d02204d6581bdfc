"""Equations of motion of the low-gear transmission (docs/model.md), and their plain-Python oracle.

Symbols (SI units)::

    theta_i, omega_i   angle (rad) and speed (rad/s) of body i (dofs.BODIES)
    I_i                inertia (kg m^2);  R_bi base radius (m)
    q_12 = R_b1 th1 - R_b2 th2 - e_12(t)    mesh deflection (m); e = STE (m)
    F_12 = k_12(t) f(q_12; b_1) + c_12 q_12'   mesh force (N), damping always acts
    f(q; b) = q - clip(q, -b, b)             backlash (b = half backlash, m)
    T_s1 = k_a1 (th2 - thc1) + c_a1 (w2 - wc1)  shaft torques (N m); T_s2 likewise
    d = thc1 - thc2                          clutch windup (rad)
    T_C = K_c d^a + C_c sign(d')|d'|^b d^c   while engaged, else 0 (N m)
    k(psi) = k_tp [eps + sum_i A_i cos(i psi - phi_i)],  e(psi) = e_a cos(psi + phi_e)

    I_1  th1''  = T_D        - R_b1 F_12
    I_2  th2''  = R_b2 F_12  - T_s1
    I_c1 thc1'' = T_s1       - T_C
    I_c2 thc2'' = T_C        - T_s2
    I_3  th3''  = T_s2       - R_b3 F_34
    I_4  th4''  = R_b4 F_34  - T_L

The compiled kernels (:mod:`twospeed.core.kernels`) read the model from one float64
vector whose layout is declared here (``P_*`` indices) and built by
:func:`pack`. The ``*_py`` functions are the plain-Python twins that tests
compare the kernels against; they are written independently of the kernels.
"""

from __future__ import annotations

import math

import numpy as np

from .dofs import N_BODIES, N_ELEMENTS, N_STATES, incidence_matrix
from .parameters import CLUTCH_LAW, ENGAGEMENT_RULES, N_HARMONICS, Parameters

__all__ = ["pack", "static_state", "static_windup_rad", "excitation_py", "pair_excitation_py", "engaged_py",
           "forces_py", "rhs_py", "energy_py", "ENGAGEMENT_CODE", "PAIR_EXCITATION"]

# ---- layout of the packed parameter vector -------------------------------------------------
(
    P_RB1, P_RB2, P_RB3, P_RB4,
    P_I1, P_I2, P_IC1, P_IC2, P_I3, P_I4,
    P_KA1, P_CA1, P_KA2, P_CA2,
    P_KC, P_CC, P_EXP_A, P_EXP_B, P_EXP_C, P_ENGAGEMENT, P_RATCHET,
    P_C12, P_C34, P_B12, P_B34,
    P_KTP12, P_EPS12, P_KTP34, P_EPS34,
    P_EA12, P_PHE12, P_EA34, P_PHE34,
    P_TD, P_TL, P_Z1, P_Z3,
    P_BOUND12, P_BOUND34, P_BOUND_WINDUP,
    P_HARM,
) = range(41)
P_A12 = P_HARM
P_PHI12 = P_HARM + N_HARMONICS
P_A34 = P_HARM + 2 * N_HARMONICS
P_PHI34 = P_HARM + 3 * N_HARMONICS
P_WINDUP_REF = P_HARM + 4 * N_HARMONICS
"""Zero of the clutch spring (rad): 0, except that a ratcheting law (the sprag) moves it down while overrunning."""
#: The indices of each mesh pair's excitation in v, pair 12 then pair 34: k_tp, eps, the first of the harmonic
#: amplitudes A_i and of their phases phi_i, e_a, phi_e (docs/model.md, "Excitation").
PAIR_EXCITATION = ((P_KTP12, P_EPS12, P_A12, P_PHI12, P_EA12, P_PHE12),
                   (P_KTP34, P_EPS34, P_A34, P_PHI34, P_EA34, P_PHE34))
# the chain's incidence matrix (dofs.incidence_matrix): element e's deflection is
# v[P_G_OWN + e] theta_e + v[P_G_NEXT + e] theta_(e+1)
P_G_OWN = P_WINDUP_REF + 1
P_G_NEXT = P_G_OWN + N_ELEMENTS
P_SIZE = P_G_NEXT + N_ELEMENTS

#: Code of each engagement rule (parameters.ENGAGEMENT_RULES) in v[P_ENGAGEMENT]; v[P_RATCHET] is 1.0 for a law
#: that ratchets (parameters.ClutchLawInfo).
ENGAGEMENT_CODE = {rule: float(i) for i, rule in enumerate(ENGAGEMENT_RULES)}
#: Largest positive windup (rad) before the integration counts as blown up.
WINDUP_BOUND_RAD = math.pi


def pack(p: Parameters) -> np.ndarray:
    """The packed float64 parameter vector the kernels read."""
    d = p.derived
    v = np.zeros(P_SIZE)
    v[P_RB1:P_RB4 + 1] = d.base_radius_m
    v[P_I1:P_I4 + 1] = d.inertia_kgm2
    v[P_KA1], v[P_KA2] = d.shaft_stiffness_Nm_per_rad
    v[P_CA1], v[P_CA2] = d.shaft_damping_Nms_per_rad
    v[P_KC] = p.clutch_stiffness_Nm_per_rad
    v[P_CC] = d.clutch_damping_Nms_per_rad
    v[P_EXP_A], v[P_EXP_B], v[P_EXP_C] = p.clutch_exponent_a, p.clutch_exponent_b, p.clutch_exponent_c
    law = CLUTCH_LAW[p.clutch_law]
    v[P_ENGAGEMENT] = ENGAGEMENT_CODE[law.engaged_when]
    v[P_RATCHET] = 1.0 if law.ratchet else 0.0
    v[P_C12], v[P_C34] = d.mesh_damping_Ns_per_m
    v[P_B12], v[P_B34] = p.backlash_half_1_m, p.backlash_half_2_m
    v[P_KTP12], v[P_KTP34] = d.single_pair_stiffness_N_per_m
    v[P_EPS12], v[P_EPS34] = d.contact_ratio
    v[P_EA12], v[P_PHE12] = p.ste_amplitude_1_m, p.ste_phase_1_rad
    v[P_EA34], v[P_PHE34] = p.ste_amplitude_2_m, p.ste_phase_2_rad
    v[P_TD], v[P_TL] = p.torque_drive_Nm, d.torque_load_Nm
    v[P_Z1], v[P_Z3] = p.teeth_1, p.teeth_3
    v[P_BOUND12], v[P_BOUND34] = d.mesh_deflection_bound_m
    v[P_BOUND_WINDUP] = WINDUP_BOUND_RAD
    v[P_A12:P_A12 + N_HARMONICS] = np.asarray(d.harmonic_amplitude[0]) * p.stiffness_variation
    v[P_PHI12:P_PHI12 + N_HARMONICS] = d.harmonic_phase_rad[0]
    v[P_A34:P_A34 + N_HARMONICS] = np.asarray(d.harmonic_amplitude[1]) * p.stiffness_variation
    v[P_PHI34:P_PHI34 + N_HARMONICS] = d.harmonic_phase_rad[1]
    g = incidence_matrix(d.base_radius_m)
    v[P_G_OWN:P_G_OWN + N_ELEMENTS] = np.diag(g)
    v[P_G_NEXT:P_G_NEXT + N_ELEMENTS] = np.diag(g, 1)
    return v


def static_state(p: Parameters, torque_drive_Nm: float | None = None) -> np.ndarray:
    """Analytic static equilibrium for T_D (contacts closed, clutch wound, mean stiffness).

    Angles are vibration angles with gear 1 at 0; mesh phases are 0, so the
    relative displacement of each mesh includes the STE at phase 0:
    R_b1 th1 - R_b2 th2 = e_12(0) + b_1 + F_12/k_01. Velocities are zero.
    """
    d = p.derived
    t_d = p.torque_drive_Nm if torque_drive_Nm is None else torque_drive_Nm
    rb1, rb2, rb3, rb4 = d.base_radius_m
    k01, k02 = d.mean_stiffness_N_per_m
    f12 = t_d / rb1
    t_shaft = rb2 * f12
    f34 = t_shaft / rb3
    x = np.zeros(N_STATES)
    dte1 = p.ste_amplitude_1_m * math.cos(p.ste_phase_1_rad) + math.copysign(p.backlash_half_1_m, f12) + f12 / k01
    x[1] = (rb1 * x[0] - dte1) / rb2
    x[2] = x[1] - t_shaft / d.shaft_stiffness_Nm_per_rad[0]
    x[3] = x[2] - static_windup_rad(p, t_shaft)
    x[4] = x[3] - t_shaft / d.shaft_stiffness_Nm_per_rad[1]
    dte2 = p.ste_amplitude_2_m * math.cos(p.ste_phase_2_rad) + math.copysign(p.backlash_half_2_m, f34) + f34 / k02
    x[5] = (rb3 * x[4] - dte2) / rb4
    return x


def static_windup_rad(p: Parameters, torque_Nm: float) -> float:
    """Windup (rad) at which the clutch spring carries torque_Nm (N m): K_c d^a = T; a clutch that engages
    only forwards carries no negative torque (windup 0)."""
    if torque_Nm <= 0.0:
        two_way = CLUTCH_LAW[p.clutch_law].engaged_when == "always"
        return torque_Nm / p.clutch_stiffness_Nm_per_rad if two_way else 0.0
    return (torque_Nm / p.clutch_stiffness_Nm_per_rad) ** (1.0 / p.clutch_exponent_a)


# ---- plain-Python oracle ---------------------------------------------------------------------

def excitation_py(psi: float, omega_m: float, ktp: float, eps: float, amp, phase, ea: float,
                  phe: float) -> tuple[float, float, float]:
    """Mesh stiffness k (N/m), STE e (m) and its rate de/dt (m/s) at mesh phase psi (rad)."""
    k = ktp * (eps + sum(amp[i] * math.cos((i + 1) * psi - phase[i]) for i in range(len(amp))))
    return k, ea * math.cos(psi + phe), -ea * math.sin(psi + phe) * omega_m


def pair_excitation_py(v: np.ndarray, pair: int, psi: float, omega_m: float) -> tuple[float, float, float]:
    """:func:`excitation_py` of mesh pair 0 (gears 1-2) or 1 (gears 3-4) with the constants of v."""
    ktp, eps, amp, phase, ea, phe = PAIR_EXCITATION[pair]
    return excitation_py(psi, omega_m, v[ktp], v[eps], v[amp:amp + N_HARMONICS], v[phase:phase + N_HARMONICS],
                         v[ea], v[phe])


def _backlash_py(q: float, b: float) -> float:
    if q > b:
        return q - b
    if q < -b:
        return q + b
    return 0.0


def engaged_py(rule: str, d: float, dd: float) -> bool:
    """Whether a clutch of engagement rule (parameters.ENGAGEMENT_RULES) transmits torque at windup d (rad) and
    windup rate dd (rad/s)."""
    return {"windup": d > 0.0, "windup_rate": dd > 0.0, "always": True}[rule]


def _clutch_torque_py(d: float, dd: float, v: np.ndarray) -> float:
    if not engaged_py(ENGAGEMENT_RULES[int(v[P_ENGAGEMENT])], d, dd):
        return 0.0
    a, b, c = v[P_EXP_A], v[P_EXP_B], v[P_EXP_C]
    spring = v[P_KC] * math.copysign(abs(d) ** a, d)
    damper = v[P_CC] * (math.copysign(abs(dd) ** b, dd) if dd != 0.0 else 0.0) * abs(d) ** c
    return spring + damper


def forces_py(x, exc1, exc2, v: np.ndarray):
    """Mesh forces F_12, F_34 (N), shaft torques T_s1, T_s2 and clutch torque T_C (N m)."""
    th = x[:N_BODIES]
    w = x[N_BODIES:]
    k1, e1, de1 = exc1
    k2, e2, de2 = exc2
    q12 = v[P_RB1] * th[0] - v[P_RB2] * th[1] - e1
    dq12 = v[P_RB1] * w[0] - v[P_RB2] * w[1] - de1
    q34 = v[P_RB3] * th[4] - v[P_RB4] * th[5] - e2
    dq34 = v[P_RB3] * w[4] - v[P_RB4] * w[5] - de2
    f12 = k1 * _backlash_py(q12, v[P_B12]) + v[P_C12] * dq12
    f34 = k2 * _backlash_py(q34, v[P_B34]) + v[P_C34] * dq34
    ts1 = v[P_KA1] * (th[1] - th[2]) + v[P_CA1] * (w[1] - w[2])
    ts2 = v[P_KA2] * (th[3] - th[4]) + v[P_CA2] * (w[3] - w[4])
    tc = _clutch_torque_py(th[2] - th[3] - v[P_WINDUP_REF], w[2] - w[3], v)
    return f12, f34, ts1, ts2, tc


def rhs_py(x, exc1, exc2, v: np.ndarray, torque_drive_Nm: float, torque_load_Nm: float) -> np.ndarray:
    """State derivative of the six-body model for given excitation tuples (k, e, de/dt)."""
    f12, f34, ts1, ts2, tc = forces_py(x, exc1, exc2, v)
    acc = [
        (torque_drive_Nm - v[P_RB1] * f12) / v[P_I1],
        (v[P_RB2] * f12 - ts1) / v[P_I2],
        (ts1 - tc) / v[P_IC1],
        (tc - ts2) / v[P_IC2],
        (ts2 - v[P_RB3] * f34) / v[P_I3],
        (v[P_RB4] * f34 - torque_load_Nm) / v[P_I4],
    ]
    return np.concatenate([np.asarray(x[N_BODIES:], dtype=float), np.asarray(acc)])


def energy_py(x, v: np.ndarray, k1: float, k2: float) -> float:
    """Total energy (J) for constant stiffnesses, no STE, linear clutch (a = 1), engaged, contacts closed.

    Kinetic + spring energy + the potential of the constant torques; conserved
    by the undamped equations, used for the integrator's energy check.
    """
    th = x[:N_BODIES]
    w = x[N_BODIES:]
    inertia = v[P_I1:P_I4 + 1]
    kinetic = 0.5 * float(np.sum(inertia * w * w))
    q12 = _backlash_py(v[P_RB1] * th[0] - v[P_RB2] * th[1], v[P_B12])
    q34 = _backlash_py(v[P_RB3] * th[4] - v[P_RB4] * th[5], v[P_B34])
    springs = 0.5 * (
        k1 * q12**2 + k2 * q34**2
        + v[P_KA1] * (th[1] - th[2]) ** 2 + v[P_KA2] * (th[3] - th[4]) ** 2 + v[P_KC] * (th[2] - th[3]) ** 2
    )
    return kinetic + springs - v[P_TD] * th[0] + v[P_TL] * th[5]
