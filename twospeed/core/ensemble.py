"""The ensemble kernel: many initial states of one parameter set stepped together at constant speed.

An attractor atlas integrates hundreds of starts at every omega_h with the
same parameters, step and excitation table. :func:`integrate_ensemble` steps
them all in one compiled call, the members in the inner loop, while the
excitation of each step is read from the table once for all of them.

Layout. The members are held as a structure of arrays in blocks of
:data:`LANES`: block b holds, row after row, the 6 positions, the 6 rates,
the return code and the S_SIZE running statistics of its LANES members, lane
l of row r at ``work[(b * N_ROWS + r) * LANES + l]`` of one flat array. The
loop over the lanes of a block then reads and writes whole rows at constant
offsets, which the compiler turns into packed vector instructions, one lane
per member (numba's 2-D arrays carry their strides at run time, and rows of
unknown distance made the vectoriser give up on possible aliasing; a flat
array with compile-time offsets leaves it nothing to check). The step loop
sits in the same function as the lane loop, so the model constants it
broadcasts into vector registers are set up once per call, not per step.
On AVX2 (no AVX-512) every multiply-add of the linear clutch law's loop is
packed, 4 lanes per instruction; the power-law clutch (``clutch_exponents``) calls
libm's ``pow`` per lane and stays scalar. benchmarks/bench_ensemble.py
measures the gain, counts the instructions and says what limits it.

Every member takes exactly the steps of the single-state loop
(:data:`twospeed.core.kernels.CONSTANT_SPEED_LOOP`): the same RK4 step
(``twospeed.core.rk4._rk4_step``, its stages and element laws), the same
blow-up test and the same running statistics
(``twospeed.core.statistics._recorded``); no physics is written here. The
per-member control flow becomes masks: a member that blows up keeps the state
after its failing step, its code records that step, and it is carried along
unchanged (its lanes compute, their results are discarded) while the others
go on. The results agree with the single-state loop to rounding, not bit for
bit: the two compiled loops contract their multiply-adds differently (an ulp
per step); a member's results do not depend on the other members.

Conventions of :mod:`twospeed.core.kernels`: float64 arrays and scalars, no
Python objects, ``cache=True``, ``fastmath={"contract"}`` only; the same code
runs under ``NUMBA_DISABLE_JIT=1``. Constant speed only (the sweeps' model):
a ratcheting clutch law (the sprag) acts in torque-driven runs and is rejected here.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from ..model.dofs import N_ELEMENTS, N_STATES
from ..model.equations import P_RATCHET, P_WINDUP_REF
from ..model.parameters import CLUTCH_LAW_REGISTRY
from .chain import _blown_up, _to_absolute, _to_relative
from .excitation import _step_rows, _table_start
from .kernels import OK
from .model_constants import clutch_exponents, model_constants
from .rk4 import _rk4_step
from .shooting import N_REDUCED, NO_MESH_ROWS, NO_PHASES
from .statistics import S_SIZE, _recorded, _statistics_at, _store_statistics

__all__ = ["integrate_ensemble", "section_count"]

#: Members per block: the vector lanes of the member loop (two AVX2 vectors, one AVX-512 vector of float64).
LANES = 8
# ---- rows of a block: lane l of row r of block b is work[(b * N_ROWS + r) * LANES + l] ----
R_POS = 0  # 6 positions (element deflections, then theta_1; m, rad)
R_VEL = R_POS + 6  # 6 rates (m/s, rad/s)
R_CODE = R_VEL + 6  # OK while the member runs, -(1 + i) once step i blew up (the return code, as a float)
R_STATS = R_CODE + 1  # S_SIZE running statistics (the S_* order)
N_ROWS = R_STATS + S_SIZE
BLOCK = N_ROWS * LANES


@njit(cache=True)
def _lane_state(work, o):
    """(positions, rates) of the member at lane offset o of the flat block array work."""
    return ((work[o + (R_POS + 0) * LANES], work[o + (R_POS + 1) * LANES], work[o + (R_POS + 2) * LANES],
             work[o + (R_POS + 3) * LANES], work[o + (R_POS + 4) * LANES], work[o + (R_POS + 5) * LANES]),
            (work[o + (R_VEL + 0) * LANES], work[o + (R_VEL + 1) * LANES], work[o + (R_VEL + 2) * LANES],
             work[o + (R_VEL + 3) * LANES], work[o + (R_VEL + 4) * LANES], work[o + (R_VEL + 5) * LANES]))


@njit(cache=True, fastmath={"contract"})
def _run_members(work, tab, j, ex, first_step, n_steps, h, omega_m1, omega_m2, c, exponents, wref,
                 sections, taken, record):
    """Steps first_step .. first_step + n_steps - 1 of every running member of the block array work, in place.

    j: the table step of the first step, ex its start excitation; sections[taken:] receive the states at the
    table's wrap-arounds. A member whose step i blows up keeps the state after it and the code -(1 + i);
    later steps leave it as it is. record None: no statistics; otherwise the steps that did not blow up are
    added to the member's statistics rows. The lane loop is written without branches on member data and its
    rows sit at constant offsets, so the compiler vectorises it; the step loop is in the same function, so
    the constants it broadcasts into vector registers are hoisted out of both. Returns (j, ex, taken) after
    the last step.
    """
    steps_in_table = tab.shape[0] // 2
    for i in range(first_step, first_step + n_steps):
        ex_mid, ex_end = _step_rows(tab, j, omega_m1, omega_m2)
        failed = -(1.0 + i)
        for b in range(work.shape[0] // BLOCK):
            for lane in range(LANES):
                o = b * BLOCK + lane
                p, w = _lane_state(work, o)
                pn, wn, _, _, _ = _rk4_step(p, w, ex, h, c, exponents, (ex_mid, ex_end), NO_PHASES, NO_MESH_ROWS,
                                            False)
                code = work[o + R_CODE * LANES]
                running = code == OK
                blown = _blown_up(pn, wn, ex_end, c)
                for e in range(6):
                    work[o + (R_POS + e) * LANES] = pn[e] if running else p[e]
                    work[o + (R_VEL + e) * LANES] = wn[e] if running else w[e]
                work[o + R_CODE * LANES] = failed if (running and blown) else code
                if record is not None:
                    acc = _recorded(_statistics_at(work, o + R_STATS * LANES, LANES), pn, wn, ex_end, c,
                                    running and not blown)
                    # work passed in the statement that computes nothing else: the reference count numba takes
                    # for the call is then dropped at once, not held across branches (it blocks vectorisation)
                    _store_statistics(work, o + R_STATS * LANES, LANES, acc)
        ex = ex_end
        j += 1
        if j == steps_in_table:
            j = 0
            if taken < sections.shape[0]:
                _from_blocks(work, wref, c, sections[taken], np.nan)
                taken += 1
    return j, ex, taken


@njit(cache=True, fastmath={"contract"})
def _to_blocks(states, stats, wref, c):
    """The block array of the states (members, 12 absolute or 10 reduced) and their statistics (members,
    S_SIZE; or none). The lanes past the last member (the last block's padding) repeat member 0; their results
    are dropped."""
    n_members = states.shape[0]
    n_blocks = (n_members + LANES - 1) // LANES
    work = np.zeros(n_blocks * BLOCK)
    for slot in range(n_blocks * LANES):
        k = slot if slot < n_members else 0
        o = (slot // LANES) * BLOCK + slot % LANES
        if states.shape[1] == N_REDUCED:  # the shooting map's coordinates; the rigid body at rest
            y = states[k]
            p = (y[0], y[1], y[2], y[3], y[4], 0.0)
            w = (y[5], y[6], y[7], y[8], y[9], 0.0)
        else:
            p, w = _to_relative(states[k], wref, c)
        for e in range(6):
            work[o + (R_POS + e) * LANES] = p[e]
            work[o + (R_VEL + e) * LANES] = w[e]
        if stats.shape[0] == n_members:
            for s in range(S_SIZE):
                work[o + (R_STATS + s) * LANES] = stats[k, s]
    return work


@njit(cache=True, fastmath={"contract"})
def _from_blocks(work, wref, c, out, dead_value):
    """The members' states into out (members, 12 absolute or 10 reduced); members that blew up get
    dead_value, or their state after the failing step when dead_value is None."""
    for k in range(out.shape[0]):
        o = (k // LANES) * BLOCK + k % LANES
        if dead_value is not None and work[o + R_CODE * LANES] != OK:
            out[k, :] = dead_value
        else:
            p, w = _lane_state(work, o)
            if out.shape[1] == N_REDUCED:
                for e in range(N_ELEMENTS):
                    out[k, e] = p[e]
                    out[k, N_ELEMENTS + e] = w[e]
            else:
                _to_absolute(p, w, wref, c, out[k])


@njit(cache=True, fastmath={"contract"})
def _integrate_ensemble(states, v, torque_drive, torque_load, h, n_skip, n_record, stats, sections, codes,
                        tab, j_start, omega_m1, omega_m2, exponents):
    """The loop of :func:`integrate_ensemble` with the clutch law's exponents (laws.clutch_torque)."""
    c = model_constants(v, torque_drive, torque_load)
    wref = v[P_WINDUP_REF]
    work = _to_blocks(states, stats, wref, c)
    _, j, ex = _table_start(tab, j_start, omega_m1, omega_m2)
    keep_stats = stats.shape[0] == states.shape[0]
    n_plain = n_skip if keep_stats else n_skip + n_record
    j, ex, taken = _run_members(work, tab, j, ex, 0, n_plain, h, omega_m1, omega_m2, c, exponents, wref,
                                sections, 0, None)
    if keep_stats:
        j, ex, taken = _run_members(work, tab, j, ex, n_skip, n_record, h, omega_m1, omega_m2, c, exponents,
                                    wref, sections, taken, True)
    _from_blocks(work, wref, c, states, None)
    for k in range(states.shape[0]):
        o = (k // LANES) * BLOCK + k % LANES
        codes[k] = int(work[o + R_CODE * LANES])
        if keep_stats:
            for s in range(S_SIZE):
                stats[k, s] = work[o + (R_STATS + s) * LANES]
    return j


def section_count(j_start: int, n_steps: int, steps_in_table: int) -> int:
    """Excitation-period boundaries (table wrap-arounds) that n_steps steps from table step j_start cross."""
    return (j_start % steps_in_table + n_steps) // steps_in_table


def integrate_ensemble(states: np.ndarray, tab: np.ndarray, j_start: int, h: float, omega_m1: float,
                       omega_m2: float, n_skip: int, n_record: int, torque_drive: float, torque_load: float,
                       v: np.ndarray, *, stats: np.ndarray | None = None,
                       sections: np.ndarray | None = None) -> tuple[int, np.ndarray]:
    """RK4 at constant speed for every row of states, advanced in place.

    states: (members, 12) absolute states (rad, rad/s), or (members, 10) the
    reduced coordinates of :mod:`twospeed.core.shooting` (element deflections
    and rates; the map of its ``chain_period``).

    The arguments are those of :func:`twospeed.core.kernels.integrate_point`,
    shared by all members: the excitation table tab and the first step's index
    j_start into it, the step h (s), the mesh frequencies omega_m1, omega_m2
    (rad/s), n_skip steps of transient then n_record recorded, the torques
    (N m) and the packed parameters v. stats (members, S_SIZE), when given,
    accumulates every member's recorded steps as integrate_point does (row k
    is member k's :func:`twospeed.core.metrics.point_metrics` input). sections (n, members,
    12 or 10), when given, receives the members' states at the first n
    excitation-period boundaries the run crosses (the table's wrap-around:
    both mesh phases 0; :func:`section_count` says how many), NaN for a member
    that blew up before it.

    Returns (the next table index, codes): codes (members,) int64 holds 0 for a
    member that finished and -(1 + i) for one whose step i blew up (its row
    then holds the state right after that step, its statistics the steps
    before it).
    """
    if v[P_RATCHET]:
        ratcheting = " or ".join(repr(law.name) for law in CLUTCH_LAW_REGISTRY if law.ratchet)
        allowed = ", ".join(law.name for law in CLUTCH_LAW_REGISTRY if law.constant_speed)
        raise ValueError(f"clutch_law = {ratcheting} is not supported by the constant-speed ensemble; allowed: "
                         f"{allowed} (its ratchet acts in torque-driven runs)")
    if states.ndim != 2 or states.shape[1] not in (N_STATES, N_REDUCED) or states.dtype != np.float64:
        raise ValueError(f"states must be a float64 array (members, {N_STATES}) or (members, {N_REDUCED}), got "
                         f"{states.dtype} {states.shape}")
    n_members, dim = states.shape
    if stats is None:
        stats = np.empty((0, S_SIZE))
    elif stats.shape != (n_members, S_SIZE):
        raise ValueError(f"stats must have the shape ({n_members}, {S_SIZE}), got {stats.shape}")
    if sections is None:
        sections = np.empty((0, n_members, dim))
    elif sections.shape[1:] != (n_members, dim):
        raise ValueError(f"sections must have the shape (n, {n_members}, {dim}), got {sections.shape}")
    codes = np.zeros(n_members, dtype=np.int64)
    j = _integrate_ensemble(states, v, torque_drive, torque_load, h, n_skip, n_record, stats,
                            sections, codes, tab, j_start, omega_m1, omega_m2, clutch_exponents(v))
    return j, codes
