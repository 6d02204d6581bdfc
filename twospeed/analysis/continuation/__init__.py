"""Periodic orbits of the discretized model: shooting, pseudo-arclength continuation, Floquet stability.

The discretized model is the RK4 map of the step grid of docs/model.md (section 7.2). A periodic
response is a fixed point y = P(y; lam) of that map over one excitation period
- the common period of both meshes, ``q`` pair-12 mesh periods with
z_3/z_2 = p/q in lowest terms (16 for the standard set) - or over ``k`` such
periods for subharmonics. The orbit is solved in the 10 reduced coordinates of
:mod:`twospeed.core.shooting` (element deflections and rates): the rigid-body
angle and rate carry two multipliers exactly 1 that are no property of the
orbit, and leaving them out keeps Newton's matrix regular.

- **Shooting**: multiple shooting - the orbit is cut into segments (one per
  pair-12 mesh period by default) with unknown start states y_k, and Newton
  solves P_k(y_k) = y_{k+1} (cyclic) with the exact Jacobians of the discrete
  map (:func:`twospeed.core.shooting.chain_segments` propagates the 10 x 10
  sensitivity through every RK4 stage). A single segment is single shooting,
  G(y) = P(y) - y; it fails on strongly unstable orbits (multipliers of 1e8 and
  more on the middle branches of the standard set), where the map over a whole
  period bends on scales far below any useful Newton step.
- **Continuation**: pseudo-arclength in omega_h (or any numeric field of
  :class:`~twospeed.model.parameters.Parameters`), with step-size control from the
  Newton iteration count; turning points are passed.
- **Stability**: the multipliers are the eigenvalues of the monodromy matrix
  dP/dy at the orbit; an orbit is stable when all lie inside the unit circle.
- **Bifurcations** between two points of a branch, located by bisection along
  the arclength: ``fold`` (omega_h turns back, a multiplier passes +1: the
  jumps of the sweeps), ``branch_point`` (a multiplier passes +1 without a
  fold), ``period_doubling`` (-1; the doubled-period branch is followed when
  asked) and ``neimark_sacker`` (a complex pair leaves the unit circle).
  The backlash and the one-way clutch make the map piecewise smooth: a
  multiplier may also jump across the circle at a grazing orbit; such events
  are classified the same way by the multiplier that left.

The step grid follows the sweeps: n = max(64, ceil(32 w_max / omega_m1)) steps
per pair-12 mesh period, so n is piecewise constant in omega_h. Each corrector
runs at the n of its predictor's omega_h (reported per orbit as
``steps_per_period``); across a change of n the branch moves by the RK4 error,
O(h^4).

The machinery is generic: any object with the :class:`PeriodicProblem` methods
can be continued; :class:`TransmissionProblem` is the six-body model and
:class:`BacklashOscillator` a single-degree-of-freedom check.

- **Events**: the event signature of an orbit (:mod:`.events`): along its RK4 steps, the intervals of contact
  loss and back-flank contact at each mesh and of clutch overrun, from the problems' ``switching`` samples;
  :func:`transitions` names the switching events that appear or vanish between two orbits (grazing of the
  backlash or the back flank, clutch switching).

Modules: :mod:`.problem` (the contract), :mod:`.transmission` and :mod:`.oscillator` (the models), :mod:`.events`,
:mod:`.settings`, :mod:`.results` (orbits, branches, tables), :mod:`.shooting` (Newton),
:mod:`.branches` (branch following, bifurcations). The whole-range frequency response of the transmission
(sweep and attractor seeds) is :mod:`twospeed.analysis.frequency_response`.
"""

from .branches import continue_branch
from .events import EventSignature, SwitchingSamples, Transition, event_signature, transitions
from .oscillator import BacklashOscillator
from .problem import PeriodicProblem, ShootingError
from .results import BIFURCATION_KINDS, Bifurcation, BifurcationKind, Branch, ContinuationResult, OrbitPoint
from .settings import ContinuationSettings
from .shooting import DENSE_SOLVE_MAX, floquet_multipliers, solve_orbit
from .transmission import REDUCED_NAMES, TransmissionProblem, to_absolute, to_reduced

__all__ = [
    "BifurcationKind",
    "BIFURCATION_KINDS",
    "ShootingError",
    "PeriodicProblem",
    "TransmissionProblem",
    "BacklashOscillator",
    "ContinuationSettings",
    "OrbitPoint",
    "Bifurcation",
    "Branch",
    "ContinuationResult",
    "solve_orbit",
    "continue_branch",
    "floquet_multipliers",
    "SwitchingSamples",
    "EventSignature",
    "Transition",
    "event_signature",
    "transitions",
    "to_reduced",
    "to_absolute",
    "REDUCED_NAMES",
    "DENSE_SOLVE_MAX",
]
