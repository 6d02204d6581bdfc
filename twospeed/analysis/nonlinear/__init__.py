"""Nonlinear-dynamics tools: Poincare sections, the period of the response, the largest Lyapunov exponent
and bifurcation diagrams against omega_h.

Sections
--------
The *mesh section* samples the state at the end of every pair-12 mesh period
(pair-12 mesh phase psi_1 = 0 mod 2 pi). The two excitations together repeat
only after the *common period* of q pair-12 mesh periods, z_3/z_2 = p/q in
lowest terms (q = 16 for 95/80; :attr:`twospeed.analysis.sweep.StepGrid.common_periods`).
The *common section* keeps the mesh-section samples taken where the period
index (pair-12 periods since both mesh phases were 0, modulo q) is 0, so both
mesh phases are 0 mod 2 pi there. A response synchronous with the excitation
("period-1") repeats after one common period: its common section is
one point, its mesh section up to q points (q = 16 distinct points when pair
34's forcing is felt, fewer when it is not).

Period and kind
---------------
A section is k-periodic when every point of the test window lies within
``tol`` of the mean of its residue class modulo k (k clusters of radius
<= tol); ``period_mesh`` is the smallest such k on the mesh section (pair-12
mesh periods), ``period_common`` on the common section (common periods). A
slowly decaying free vibration whose frequency is nearly commensurate with the
section (the lightly damped clutch mode of the standard set) can pass that test
at some k >= 2 while it decays; so a subharmonic (k >= 2) is accepted only
when its cluster means are at least ``min_separation`` times tol apart, and
otherwise the integration goes on (at the end of the settle budget the plain
test decides). The kind follows from ``period_common`` and, for non-periodic
responses, from the largest Lyapunov exponent lambda:

- ``"periodic"``: period_common = 1, synchronous with the excitation;
- ``"subharmonic"``: period_common = k >= 2 (k q mesh periods, period-k);
- ``"quasi-periodic"``: no period up to ``max_subharmonic`` and |lambda| <= tol;
- ``"chaotic"``: no period and lambda > +tol;
- ``"unresolved"``: no period but lambda < -tol: the response still contracts
  (a transient slower than the settle budget, or a period beyond
  ``max_subharmonic``); reported as such rather than guessed.

Distances
---------
States are compared in the energy norm of the elastic motion,
``||dx||^2 = (dth' K dth + dw' M_el dw) / k_01`` (metres of pair-12
deflection equivalent), with K and M the linear stiffness and mass matrices of
:func:`twospeed.model.eigen.linear_matrices` and M_el the mass matrix with the
rigid-body mode projected out. The rigid-body rotation, neutral with balanced
torques (exponent 0), is thus excluded from distances and from the exponent.
Tolerances are relative to the RMS oscillation of the response in the same
norm, measured on the full time history of one common period.

Lyapunov exponent
-----------------
Two trajectories of the same discrete RK4 map (the kernels' fixed step grid),
the second displaced by ``separation_m`` along an elastic direction, are
advanced together; after every common period the separation (energy norm) is
measured, its logarithm accumulated, and the second trajectory put back at
``separation_m`` along the new direction (Benettin's renormalization). The
estimate is the accumulated log growth over the time it was accumulated (1/s);
:func:`classify_response` uses the second half of the time after the transient,
so the settling part does not bias it. For a linear system it is minus the
decay rate zeta omega of the least damped mode, zero on a torus (the
finite-time value fluctuates about zero: about +-0.1/s over 15 s on the
standard set), positive for chaos (100-300/s, 0.05-0.15 per mesh period, in
the standard set's chaotic band). The tolerance on "zero" defaults to half the
least damped linear decay rate (0.45/s for the standard set, whose clutch mode
has zeta = 0.0022 at 414 rad/s), so a periodic orbit that has not yet settled
(lambda about -0.9/s) is told from a torus. A weakly contracting orbit (a
focus whose slowest multiplier is close to the unit circle, near a torus
bifurcation) can still read as quasi-periodic when it has not settled within
``max_settle_s``; its section then spirals inwards instead of tracing a curve.

Slow transients
---------------
The standard set's clutch mode decays with zeta omega = 0.91/s, i.e. by 1/e
in about 1.1 s, which is 190 (omega_h = 0.1) to 4,900 (omega_h = 2.5) mesh
periods: longer than a sweep point's 100 transient periods everywhere. The settle budget is
therefore set in simulated seconds, not in periods.

Continuation
------------
:func:`bifurcation_diagram` runs the points of a sweep grid as
:func:`twospeed.analysis.sweep.sweep` does: the first point starts from the static state
with both mesh phases 0, every later point from the state and period index the
previous one ended in (phase-continuous), each after ``transient_periods``
(``first_transient_periods`` at the first point). Then, unlike a sweep, it
keeps integrating in windows of ``window_common_periods`` common periods until
the response repeats (or ``max_settle_s`` of simulated time has passed), and
finally records ``record_periods`` mesh periods of the sweep metrics.

Modules: :mod:`.maps` (model-free: any map), :mod:`.elastic` (coordinates and norm of the transmission),
:mod:`.transmission` (the tools on the transmission), :mod:`.results` (their result objects).
"""

from .elastic import ELASTIC_NAMES, ElasticNorm, least_damped_decay_rate_per_s
from .maps import (
    KINDS,
    Kind,
    LyapunovEstimate,
    MapClassification,
    classify_map,
    decide_kind,
    find_period,
    largest_lyapunov_map,
)
from .results import BifurcationResult, Classification, PoincareSection, Section, TimeHistory
from .transmission import (
    SectionSettings,
    bifurcation_diagram,
    classify_response,
    largest_lyapunov,
    poincare_section,
    time_history,
)

__all__ = [
    "Kind",
    "KINDS",
    "Section",
    "ELASTIC_NAMES",
    "SectionSettings",
    "ElasticNorm",
    "TimeHistory",
    "PoincareSection",
    "LyapunovEstimate",
    "MapClassification",
    "Classification",
    "BifurcationResult",
    "find_period",
    "decide_kind",
    "largest_lyapunov_map",
    "classify_map",
    "least_damped_decay_rate_per_s",
    "time_history",
    "poincare_section",
    "largest_lyapunov",
    "classify_response",
    "bifurcation_diagram",
]
