"""The time-stepping loop: the one physics code path every integration of the project runs.

Every integrator steps the same compiled equations: the element laws of
:mod:`twospeed.model.laws`, the chain of :mod:`twospeed.model.dofs` in element
coordinates (:mod:`twospeed.core.chain`), the excitation of a stage
(:mod:`twospeed.core.excitation`), the RK4 step and its tangent
(:mod:`twospeed.core.rk4`) and the statistics of the recorded steps
(:mod:`twospeed.core.statistics`). This module holds the loop
(:func:`_time_stepping_loop`) and its constant-speed entry points for the sweeps
(:func:`integrate_point`, :func:`integrate_history`); the torque-driven FMU
runs it through :mod:`twospeed.core.drive`, shooting steps its RK4 map in
:mod:`twospeed.core.shooting`.

Conventions: float64 arrays and scalars only, no Python objects; the model is
the packed vector ``v`` of :func:`twospeed.model.equations.pack` and the state is
laid out as in :mod:`twospeed.model.dofs`. Every kernel is ``cache=True`` and runs
unchanged (slowly) under ``NUMBA_DISABLE_JIT=1``; tests compare them with the
plain-Python oracle of :mod:`twospeed.model.equations` (tests/test_equations.py,
tests/test_fast_kernels.py, tests/fmu/test_drive.py).

Arguments. A kernel takes its inputs in groups, each a tuple whose fields are
those of a named tuple (:class:`Steps`, :class:`ExcitationTable`,
:class:`twospeed.core.drive.DriveModel`, ...): the callers build the named
tuples, and the compiled entry points receive them as plain tuples, because
numba types a plain tuple of scalars and arrays in C but a named tuple in
Python (3 us a call, measured: as much as a short FMU communication step).

Compile-time specialisation. The loop exists twice, built by
:func:`_time_stepping_loop` for ``follow_angles`` False
(:data:`CONSTANT_SPEED_LOOP`, the sweeps: the excitation comes from the table)
and True (:data:`VARIABLE_SPEED_LOOP`, the FMU: the phases follow the rotation
angles). numba reads a closure's captured value as a constant and drops the
other branch before typing, through every inlined helper
(numba.core.analysis.dead_branch_prune); the cache keys each closure by that
value. The clutch law is specialised by data: ``clutch_exponents`` is the
power law's (a, b, c), or None for the linear law a = b = 1, c = 0 (a
branch-free select); numba compiles one specialisation per argument type and
drops a branch that tests a None argument. No argument exists only to switch.
A named bool passed as an
argument, even a numba.literally one, would leave both branches to be typed
and lowered: the cold compile of the sweep kernel took 48 s instead of 33 s
that way (measured, one run each at load 9), and a literal from Python is
compiled anew at every call (20 ms).

The kernels are written for speed, within these rules:

- Helpers of the inner loop are ``inline="always"`` and take scalars and
  tuples only: an array passed to an inlined helper costs atomic reference
  counting on every call. The helpers called at every RK4 stage
  (:func:`twospeed.core.chain._stage`, ``excitation._rotated``,
  ``excitation._excitation_at``) and the running statistics of a recorded
  step (``statistics._recorded``) are the exception: numba's inliner
  re-translates an inlined function and everything it inlines at each call
  site, which made the cold compile of a loop several times longer, while
  LLVM inlines these separately compiled functions anyway (the same run
  time; both measured in benchmarks/bench_core.py). They state the loop's
  fastmath flags, so they compile the same whichever caller needs them first.
- The loop is compiled with ``fastmath={"contract"}`` only (fused
  multiply-add); no reassociation, no finite-math assumptions. Results agree
  with the uncompiled code and the straightforward evaluation to rounding
  (about 1e-12 relative over a short run; 1e-9 is the tested bound).
  The helpers the loops call without inlining (model_constants,
  mesh_constants, _to_relative, _to_absolute, summarize) state their flags:
  numba compiles a callee that sets none with the flags of the caller that
  first needs it and caches that, so the compiled code, and the results in
  their last bits, would depend on which kernel a process ran first.
- No division, modulo or array temporaries inside the loop; the blow-up
  test stays per step, so a failure still reports its step and state.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import NamedTuple

import numpy as np
from numba import njit

from ..model.dofs import E_CLUTCH, N_STATES
from ..model.equations import P_RATCHET, P_TD, P_TL, P_WINDUP_REF
from .chain import _blown_up, _to_absolute, _to_relative
from .excitation import PHASE_RESYNC_STEPS, _excitation_at, _mesh_rates, _phases, _step_rows, _table_start
from .model_constants import ZERO_MESH_ROW, _mesh_row, clutch_exponents, model_constants
from .rk4 import _rk4_step
from .statistics import _NO_RECORD, S_SIZE, _recorded, _statistics_at, _store_statistics

__all__ = ["OK", "CONSTANT_SPEED_LOOP", "VARIABLE_SPEED_LOOP", "ExcitationTable", "Steps", "integrate_history",
           "integrate_point"]

#: Return codes of the integrators (>= 0: finished; a negative code is -(1 + failing step)).
OK = 0


class Steps(NamedTuple):
    """The RK4 steps of one kernel call: n_skip steps of transient, then n_record recorded, each h_s (s) long."""

    h_s: float
    n_skip: int
    n_record: int


class ExcitationTable(NamedTuple):
    """Constant-speed excitation: a table of :func:`twospeed.core.excitation.excitation_table` read from step
    first_step on (it wraps), its STE rates scaled by the mesh frequencies omega_m1, omega_m2 of docs/model.md
    (pairs 12 and 34, rad/s)."""

    table: np.ndarray
    first_step: int
    omega_m12_rad_s: float
    omega_m34_rad_s: float


_NO_HISTORY = np.empty((0, N_STATES))
_NO_STATISTICS = np.empty(0)


def _time_stepping_loop(follow_angles: bool) -> Callable[..., int]:
    """The loop behind every time integration, compiled for one value of follow_angles (see the module's
    docstring): ``loop(x, v, mesh, torques, steps, excitation, record, clutch_exponents)``."""

    @njit(cache=True, fastmath={"contract"})
    def loop(x, v, mesh, torques, steps, excitation, record, clutch_exponents):
        """n_skip + n_record RK4 steps from x, in place.

        torques = (T_D, T_L) in N m; steps, excitation are the fields of :class:`Steps`, :class:`ExcitationTable`;
        record = (statistics, history); clutch_exponents: see laws.clutch_torque. follow_angles False:
        constant speed, the excitation from the table (rows at half steps, wrapping); mesh is not read.
        True: the phases come from the rotation angles, the excitation from mesh = mesh_array(v); the table
        is not read. Under a ratcheting law (the sprag; parameters.ClutchLawInfo) the spring's zero
        v[P_WINDUP_REF] is ratcheted down after every step that ends overrunning. The n_record last steps
        are accumulated into statistics (when it has S_SIZE entries) and every step's absolute state is
        written to history[i] (when history has rows). x holds the state after the last step taken, also on
        blow-up. Returns the next table step (>= 0),
        or -(1 + i) if step i blew up.
        """
        h, n_skip, n_record = steps
        table, first_step, omega_m12, omega_m34 = excitation
        stats, history = record
        c = model_constants(v, torques[0], torques[1])
        wref = v[P_WINDUP_REF]
        ratchet = v[P_RATCHET] != 0.0
        p, w = _to_relative(x, wref, c)
        mesh_rows = (_mesh_row(mesh, 0), _mesh_row(mesh, 1)) if follow_angles else (ZERO_MESH_ROW, ZERO_MESH_ROW)
        if follow_angles:
            steps_in_table = 1
            j = 0
            ph = _phases(p, wref, c)
            ex = _excitation_at(ph, _mesh_rates(w, c), mesh_rows[0], mesh_rows[1])
        else:
            steps_in_table, j, ex = _table_start(table, first_step, omega_m12, omega_m34)
            ph = (0.0, 0.0, 0.0, 0.0)
        keep_history = history.shape[0] > 0
        keep_stats = stats.shape[0] == S_SIZE
        s = _statistics_at(stats, 0, 1) if keep_stats else _NO_RECORD  # running statistics, in registers
        code = 0
        to_resync = PHASE_RESYNC_STEPS
        for i in range(n_skip + n_record):
            rows = (ex, ex) if follow_angles else _step_rows(table, j, omega_m12, omega_m34)
            p, w, ex, ph, _ = _rk4_step(p, w, ex, h, c, clutch_exponents, rows, ph, mesh_rows, follow_angles)
            if ratchet and p[E_CLUTCH] < 0.0:  # overrunning: the sprags slip, the spring's zero follows
                wref += p[E_CLUTCH]
                p = (p[0], p[1], 0.0, p[3], p[4], p[5])
            if follow_angles:
                to_resync -= 1
                if to_resync == 0:  # phases afresh from the angles (the ratchet keeps theta_3: p[2] + wref)
                    to_resync = PHASE_RESYNC_STEPS
                    ph = _phases(p, wref, c)
                    ex = _excitation_at(ph, _mesh_rates(w, c), mesh_rows[0], mesh_rows[1])
            if _blown_up(p, w, ex, c):
                code = -(1 + i)
                break
            if keep_history:
                _to_absolute(p, w, wref, c, history[i])
            if keep_stats and i >= n_skip:
                s = _recorded(s, p, w, ex, c, True)
            j += 1
            if j == steps_in_table:
                j = 0
        _to_absolute(p, w, wref, c, x)
        if ratchet:
            if p[E_CLUTCH] == 0.0:  # ratcheted: the zero as the next call reads the windup back from x, exactly 0
                wref = _to_relative(x, 0.0, c)[0][E_CLUTCH]  # (not the round-off of the angles, +-1e-14 rad: engaged)
            v[P_WINDUP_REF] = wref
        if keep_stats:
            _store_statistics(stats, 0, 1, s)
        return code if code < 0 else j

    return loop


#: The loop of the sweeps: the excitation from a table.
CONSTANT_SPEED_LOOP = _time_stepping_loop(follow_angles=False)
#: The loop of the torque-driven runs (the FMU): the phases follow the rotation angles.
VARIABLE_SPEED_LOOP = _time_stepping_loop(follow_angles=True)


def integrate_point(x: np.ndarray, v: np.ndarray, excitation: ExcitationTable, *, steps: Steps,
                    statistics: np.ndarray) -> int:
    """RK4 at constant speed with v's torques: steps.n_skip steps of transient, then steps.n_record steps
    accumulated into statistics (S_SIZE; see :mod:`twospeed.core.statistics`).

    x (absolute state) is advanced in place. Returns the next step index into the excitation table (>= 0),
    or -(1 + i) if step i blew up (non-finite state or a bound of v exceeded); x then holds the state right
    after that step. Compiles (or loads) only the specialisation of the clutch law of v.
    """
    return CONSTANT_SPEED_LOOP(x, v, None, (float(v[P_TD]), float(v[P_TL])), tuple(steps), tuple(excitation),
                               (statistics, _NO_HISTORY), clutch_exponents(v))


def integrate_history(x: np.ndarray, v: np.ndarray, excitation: ExcitationTable, *, h_s: float,
                      history: np.ndarray) -> int:
    """As :func:`integrate_point` for len(history) steps of h_s (s), storing the state after step i in
    history[i, :] (no statistics)."""
    return CONSTANT_SPEED_LOOP(x, v, None, (float(v[P_TD]), float(v[P_TL])), (h_s, history.shape[0], 0),
                               tuple(excitation), (_NO_STATISTICS, history), clutch_exponents(v))
