"""The compiled chain against its declared topology: the stage, its tangent and the coordinate maps from G.

twospeed.core.chain spells the chain out for five elements (tridiagonal
G M^-1 G^T, the inverse of G along the chain) for speed; here every one of
those kernels is checked against the incidence matrix of
twospeed.model.dofs.incidence_matrix and the inertias, with numpy, for the
standard set and two others with different radii and inertias. The kernels
round a handful of operations per entry: 1e-12 relative to the entry's scale is
a bound with margin, while a wrong index or sign is off by order one.
"""

from __future__ import annotations

import numpy as np
import pytest

from twospeed import Parameters
from twospeed.core.chain import _bodies_to_chain, _chain_to_bodies, _element_forces, _stage, _stage_tangent
from twospeed.core.excitation import _gear3
from twospeed.core.model_constants import clutch_exponents, model_constants
from twospeed.model.dofs import N_BODIES, N_ELEMENTS, RIGID, incidence_matrix
from twospeed.model.equations import pack

RTOL = 1e-12
PARAMETER_SETS = {
    "standard": {},
    "other radii": {"module_m": 3e-3, "teeth_1": 41, "teeth_2": 97, "teeth_3": 53, "teeth_4": 89},
    "power-law clutch, unbalanced": {"clutch_exponent_a": 1.3, "clutch_exponent_b": 0.7, "clutch_exponent_c": 0.5,
                                     "torque_load_Nm": 1500.0, "clutch_law": "velocity"},
}


@pytest.fixture(params=list(PARAMETER_SETS), scope="module")
def chain(request):
    """(G, body inertias, T_D, T_L, packed vector, model constants) of one parameter set."""
    p = Parameters(**PARAMETER_SETS[request.param])
    v = pack(p)
    torque_drive, torque_load = p.torque_drive_Nm, p.derived.torque_load_Nm
    return (incidence_matrix(p.derived.base_radius_m), np.asarray(p.derived.inertia_kgm2), torque_drive,
            torque_load, v, model_constants(v, torque_drive, torque_load))


def _close(actual, expected):
    actual, expected = np.asarray(actual, dtype=float), np.asarray(expected, dtype=float)
    assert np.all(np.abs(actual - expected) <= RTOL * np.max(np.abs(expected))), (actual, expected)


def _random_stage(rng, c):
    """Element positions, rates (6-tuples with the rigid-body coordinate last) and a stage excitation."""
    p = tuple(rng.normal(0.0, 1.0, N_ELEMENTS + 1) * [3e-5, 1e-3, 1e-3, 1e-3, 3e-5, 1.0])
    w = tuple(rng.normal(0.0, 1.0, N_ELEMENTS + 1) * [1e-2, 1e-1, 1e-1, 1e-1, 1e-2, 100.0])
    ex = (8e8, 1e-5, 1e-3, 9e8, -1e-5, 2e-3)
    return p, w, ex


def test_stage_accelerations_are_those_of_the_incidence_matrix(chain):
    """p'' = G M^-1 (tau - G^T phi) for the element rows, theta_1'' = (T_D - (G^T phi)_0) / I_1."""
    g, inertia, torque_drive, torque_load, v, c = chain
    rng = np.random.default_rng(5)
    tau = np.array([torque_drive, 0.0, 0.0, 0.0, 0.0, -torque_load])
    for _ in range(20):
        p, w, ex = _random_stage(rng, c)
        acc, kp, kw = _stage(p, w, ex, c, clutch_exponents(v))
        phi, kp_ref, kw_ref = _element_forces(p, w, ex, c, clutch_exponents(v))
        bodies = (tau - g.T @ np.array(phi)) / inertia
        _close(acc[:N_ELEMENTS], g @ bodies)
        _close(acc[RIGID], bodies[0])
        assert kp == kp_ref and kw == kw_ref


def test_stage_tangent_is_the_derivative_of_the_incidence_form(chain):
    """J s: rows 0..4 the rates of s, rows 5..9 -(G M^-1 G^T)(kp dp + kw dw)."""
    g, inertia, _, _, _, c = chain
    rng = np.random.default_rng(6)
    coupling = g @ np.diag(1.0 / inertia) @ g.T
    for _ in range(10):
        kp, kw = tuple(rng.uniform(0.0, 1e9, N_ELEMENTS)), tuple(rng.uniform(0.0, 1e3, N_ELEMENTS))
        s = rng.normal(size=(2 * N_ELEMENTS, 3))
        out = np.empty_like(s)
        _stage_tangent(s, kp, kw, c, out, s.shape[1])
        _close(out[:N_ELEMENTS], s[N_ELEMENTS:])
        _close(out[N_ELEMENTS:], -coupling @ (np.array(kp)[:, None] * s[:N_ELEMENTS] +
                                              np.array(kw)[:, None] * s[N_ELEMENTS:]))


def test_coordinate_maps_invert_the_incidence_matrix(chain):
    """G b of the body values, and the bodies of element values q with gear 1 given: G b = q; gear 3 alone too."""
    g, _, _, _, _, c = chain
    rng = np.random.default_rng(7)
    for _ in range(20):
        b = tuple(rng.normal(size=N_BODIES))
        _close(_bodies_to_chain(b, c), g @ np.array(b))
        q = tuple(rng.normal(size=N_ELEMENTS) * 1e-3)
        bodies = _chain_to_bodies(b[0], q, c)
        assert bodies[0] == b[0]
        _close(g @ np.array(bodies), q)
        _close(_gear3(b[0], q, c), bodies[4])
