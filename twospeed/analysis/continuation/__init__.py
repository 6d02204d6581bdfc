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
  fold), ``subharmonic_doubling`` (such a crossing because a pattern the orbit
  repeats every d mesh periods doubles: its multiplier over d mesh periods
  passes -1), ``period_doubling`` (-1; the doubled-period branch is followed)
  and ``neimark_sacker`` (a complex pair leaves the unit circle).
- **Non-smooth transitions**: the backlash and the one-way clutch make the map
  piecewise smooth. Every orbit's event signature (:mod:`.events`: the intervals
  of contact loss and back-flank contact at each mesh and of clutch overrun
  along its RK4 steps) is compared with its neighbour's; a switching event that
  appears or vanishes between them (``grazing``, ``back_flank_grazing``,
  ``clutch_switching``) is located by regula falsi on its grazing test function
  along the arclength and named (:mod:`.nonsmooth`); a +1 crossing without a
  fold in the same step is that event's and is reported as one transition.
  The branch goes on past it (the map holds every event sequence), and where a
  +1 crossing lets new orbits off the branch they are followed too
  (:mod:`.switching`: the pitchfork direction, or the attractor a perturbed
  unstable orbit settles on).

The step grid follows the sweeps: n = max(64, ceil(32 w_max / omega_m1)) steps
per pair-12 mesh period, so n is piecewise constant in omega_h. Each corrector
runs at the n of its predictor's omega_h (reported per orbit as
``steps_per_period``); across a change of n the branch moves by the RK4 error,
O(h^4).

The machinery is generic: any object with the :class:`PeriodicProblem` methods
can be continued; :class:`TransmissionProblem` is the six-body model and
:class:`BacklashOscillator` a single-degree-of-freedom check.

Modules: :mod:`.problem` (the contract), :mod:`.transmission` and :mod:`.oscillator` (the models),
:mod:`.events` (event signatures), :mod:`.settings`, :mod:`.results` (orbits, branches, tables),
:mod:`.shooting` (Newton), :mod:`.branches` (branch following, bifurcations), :mod:`.nonsmooth` (switching
events along a branch), :mod:`.switching` (branch switching, :func:`continue_branch`). The whole-range
frequency response of the transmission (sweep and attractor seeds) is
:mod:`twospeed.analysis.frequency_response`.
"""

from .events import EventSignature, SwitchingSamples, Transition, event_signature, transitions
from .oscillator import BacklashOscillator
from .problem import PeriodicProblem, ShootingError
from .results import BIFURCATION_KINDS, Bifurcation, BifurcationKind, Branch, ContinuationResult, OrbitPoint
from .settings import ContinuationSettings
from .shooting import DENSE_SOLVE_MAX, floquet_multipliers, solve_orbit
from .switching import continue_branch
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
