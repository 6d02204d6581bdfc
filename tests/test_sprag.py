"""The sprag clutch law in a torque-driven run (the FMU's kernel, twospeed.core.drive): open while it overruns,
engaged again at the speed reversal across the clutch (docs/model.md eq. 16), at every communication step."""

from __future__ import annotations

import math

import numpy as np

from twospeed import Parameters
from twospeed.core import drive as D
from twospeed.core.statistics import S_COUNT, S_OVERRUN
from twospeed.core.step_rule import step_size_s
from twospeed.model.dofs import N_BODIES
from twospeed.model.eigen import highest_frequency_rad_s
from twospeed.model.equations import pack, static_state

COMMUNICATION_STEP_S = 1e-4
OVERRUN_STEPS = 300
"""No drive torque and a load that pulls the output ahead (T_L < 0): the output side runs away, the clutch overruns."""
CATCH_UP_STEPS = 150
"""Then the drive torque returns and the load brakes: the input side catches up and the clutch must re-engage."""
CLUTCH_IN, CLUTCH_OUT = N_BODIES + 2, N_BODIES + 3  # rates of the clutch sides in the absolute state


def _run() -> np.ndarray:
    """Per communication step: (engaged flag, clutch torque N m, overrun fraction, clutch slip rad/s at the end)."""
    p = Parameters(clutch_law="sprag")
    v, w_max = pack(p), highest_frequency_rad_s(p)
    x = static_state(p)
    x[N_BODIES:] = D.rigid_speeds(v, 85.0)
    acc, out = np.zeros(D.S_SIZE), np.zeros(D.O_SIZE)
    rows = []
    for k in range(OVERRUN_STEPS + CATCH_UP_STEPS):
        torques = (0.0, -1500.0) if k < OVERRUN_STEPS else (3000.0, 1500.0)
        n = max(1, math.ceil(COMMUNICATION_STEP_S / step_size_s(p.teeth_1 * x[N_BODIES], w_max)))
        assert D.advance(x, v, torques, h_s=COMMUNICATION_STEP_S / n, n_steps=n, statistics=acc, instant=out) == 0
        rows.append((out[D.O_ENGAGED], out[D.O_TC], acc[S_OVERRUN] / acc[S_COUNT], x[CLUTCH_IN] - x[CLUTCH_OUT]))
    return np.array(rows)


def test_sprag_is_open_while_overrunning_and_engages_at_the_reversal():
    engaged, torque, overrun, slip = _run().T
    opened = int(np.flatnonzero(overrun == 1.0)[0])
    assert opened < 50, "the static windup unwinds within a few ms"
    # the ratcheted windup is exactly zero: no step reports engagement (before the fix, the round-off of the
    # absolute angles, +-1e-14 rad, read as engaged at a third of the steps, with the damper pulling, -300 N m)
    assert slip[opened:OVERRUN_STEPS].max() < -1.0
    assert not engaged[opened:OVERRUN_STEPS].any()
    assert not torque[opened:OVERRUN_STEPS].any()
    assert (overrun[opened:OVERRUN_STEPS] == 1.0).all()
    # re-engagement in the communication step in which the input side catches up, not before
    first = OVERRUN_STEPS + int(np.flatnonzero(engaged[OVERRUN_STEPS:])[0])
    assert slip[first - 1] < 0.0 < slip[first]
    assert torque[first] > 0.0
