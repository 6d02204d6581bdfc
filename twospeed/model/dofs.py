"""The degrees of freedom and the topology of the low-gear transmission, declared once.

Six rotating bodies, each angle positive in its own direction of rotation
(rad), and their angular velocities (rad/s). The state vector is
``[angles..., velocities...]`` in the order of :data:`BODIES`; every module
addresses it through the indices defined here.

Five elastic elements join them in a chain along the power path
(:data:`ELEMENTS`). Element ``e`` joins bodies ``e`` and ``e + 1``; its
deflection is ``G[e] @ theta`` with the incidence matrix ``G`` of
:func:`incidence_matrix` (m for the meshes, rad for the shafts and the
clutch). The linear stiffness matrix is ``G^T diag(k) G``; the reduced
(element) coordinates of the shooting method and the relative coordinates
the kernels integrate in are ``G theta`` and ``G omega``.
"""

from __future__ import annotations

import numpy as np

__all__ = [
    "BODIES", "N_BODIES", "N_STATES", "ANGLE", "VELOCITY", "STATE_NAMES",
    "ELEMENTS", "N_ELEMENTS", "ELEMENT_UNITS", "ELEMENT_STATE_NAMES", "incidence_matrix",
]

#: Bodies in the order of the power path: gear 1, gear 2, clutch input c1,
#: clutch output c2, gear 3, gear 4.
BODIES: tuple[str, ...] = ("gear1", "gear2", "clutch1", "clutch2", "gear3", "gear4")
N_BODIES = len(BODIES)
N_STATES = 2 * N_BODIES

#: Index of each body's angle (rad) in the state vector.
ANGLE: dict[str, int] = {name: i for i, name in enumerate(BODIES)}
#: Index of each body's angular velocity (rad/s) in the state vector.
VELOCITY: dict[str, int] = {name: N_BODIES + i for i, name in enumerate(BODIES)}

STATE_NAMES: tuple[str, ...] = tuple(f"theta_{b}" for b in BODIES) + tuple(f"omega_{b}" for b in BODIES)

# Integer constants for the compiled kernels (numba reads module globals as constants).
TH1, TH2, THC1, THC2, TH3, TH4 = range(N_BODIES)
W1, W2, WC1, WC2, W3, W4 = range(N_BODIES, N_STATES)

#: Elastic elements in the order of the power path; element e joins bodies e and e + 1.
ELEMENTS: tuple[str, ...] = ("mesh12", "shaft1", "clutch", "shaft2", "mesh34")
N_ELEMENTS = len(ELEMENTS)
#: Unit of each element's deflection.
ELEMENT_UNITS: tuple[str, ...] = ("m", "rad", "rad", "rad", "m")
E_MESH12, E_SHAFT1, E_CLUTCH, E_SHAFT2, E_MESH34 = range(N_ELEMENTS)
#: Index of the rigid-body coordinate (the angle of gear 1) after the element coordinates.
RIGID = N_ELEMENTS
#: The element coordinates (deflections in :data:`ELEMENTS` order, then their rates): the elastic state of
#: the nonlinear tools and the reduced state of shooting and continuation, one name each.
ELEMENT_STATE_NAMES: tuple[str, ...] = (
    "dte1_m", "shaft1_rad", "windup_rad", "shaft2_rad", "dte2_m",
    "dte1_rate_m_s", "shaft1_rate_rad_s", "windup_rate_rad_s", "shaft2_rate_rad_s", "dte2_rate_m_s",
)


def incidence_matrix(base_radius_m) -> np.ndarray:
    """G (5 x 6): element deflections per body angle (m/rad for the meshes, 1 for shafts and clutch).

    Mesh 12: q = R_b1 th1 - R_b2 th2; shaft 1: th2 - thc1; clutch: thc1 - thc2;
    shaft 2: thc2 - th3; mesh 34: R_b3 th3 - R_b4 th4 (base radii in metres,
    in gear order 1..4).
    """
    rb1, rb2, rb3, rb4 = (float(r) for r in base_radius_m)
    scale = {E_MESH12: (rb1, rb2), E_MESH34: (rb3, rb4)}
    g = np.zeros((N_ELEMENTS, N_BODIES))
    for e in range(N_ELEMENTS):
        a, b = scale.get(e, (1.0, 1.0))
        g[e, e], g[e, e + 1] = a, -b
    return g
