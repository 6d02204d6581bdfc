"""The clutch-law registry (twospeed.model.parameters.CLUTCH_LAW_REGISTRY): every law's entry and what reads it.

A law is one entry: its engagement rule, whether it ratchets and whether the
constant-speed sweeps take it. These tests run over the registry, so a new
entry is tested by them: the parameter accepts it and describes it, the packed
vector carries its rule and ratchet, the compiled engagement test is the
plain-Python twin's, the FMU's kernel ratchets the spring's zero exactly for
the laws that say so, and the sweeps refuse the laws that are not for constant
speed with a message naming the allowed ones. The oracle comparisons of every
kernel (tests/test_fast_kernels.py, tests/fmu/test_drive.py) run over the laws
too.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from twospeed import Parameters, SweepSettings
from twospeed.analysis.point_runner import StepGrid
from twospeed.core import drive as D
from twospeed.core.chain import clutch_state
from twospeed.model.equations import ENGAGEMENT_CODE, P_ENGAGEMENT, P_RATCHET, P_WINDUP_REF, engaged_py, pack
from twospeed.model.parameters import CLUTCH_LAW, CLUTCH_LAW_REGISTRY, CLUTCH_LAWS, ENGAGEMENT_RULES, PARAMETER_INFO

LAWS = [pytest.param(law, id=law.name) for law in CLUTCH_LAW_REGISTRY]


def test_the_registry_names_each_law_once_with_a_known_rule():
    assert len(set(CLUTCH_LAWS)) == len(CLUTCH_LAWS) == len(CLUTCH_LAW)
    assert all(law.engaged_when in ENGAGEMENT_RULES for law in CLUTCH_LAW_REGISTRY)
    assert CLUTCH_LAWS[0] == Parameters().clutch_law  # the default is the first entry
    assert PARAMETER_INFO["clutch_law"].choices == CLUTCH_LAWS


@pytest.mark.parametrize("law", LAWS)
def test_a_law_is_a_parameter_the_packed_vector_carries(law):
    assert Parameters(clutch_law=law.name).clutch_law == law.name
    assert f"{law.name} ({law.description})" in PARAMETER_INFO["clutch_law"].description
    v = pack(Parameters(clutch_law=law.name))
    assert v[P_ENGAGEMENT] == ENGAGEMENT_CODE[law.engaged_when] and v[P_RATCHET] == float(law.ratchet)


@pytest.mark.parametrize("law", LAWS)
def test_compiled_engagement_is_the_rule_of_the_law(law):
    v = pack(Parameters(clutch_law=law.name))
    for d, dd in itertools.product((-1e-3, 0.0, 1e-3), (-2.0, 0.0, 2.0)):
        torque, engaged = clutch_state(d, dd, v)
        assert engaged == engaged_py(law.engaged_when, d, dd), (d, dd)
        assert (torque != 0.0) == engaged or (d == 0.0 and dd == 0.0)


@pytest.mark.parametrize("law", LAWS)
def test_the_fmu_kernel_ratchets_for_the_laws_that_say_so(law):
    """Power loss (a negative driving torque) overruns the clutch; the spring's zero follows only a ratchet."""
    p = Parameters(clutch_law=law.name)
    v = pack(p)
    x = D.rigid_speeds(v, 150.0)
    x = np.concatenate([np.zeros(6), x])
    assert D.advance(x, v, (-3000.0, 0.0), h_s=1e-5, n_steps=300, statistics=np.zeros(D.S_SIZE),
                     instant=np.zeros(D.O_SIZE)) == 0
    assert (v[P_WINDUP_REF] < 0.0) == law.ratchet
    if law.engaged_when != "always":
        assert v[P_WINDUP_REF] < 0.0 or x[2] - x[3] < 0.0  # it did overrun


@pytest.mark.parametrize("law", LAWS)
def test_constant_speed_sweeps_take_the_laws_for_constant_speed(law):
    p = Parameters(clutch_law=law.name)
    if law.constant_speed:
        StepGrid(p, SweepSettings())
        return
    allowed = ", ".join(other.name for other in CLUTCH_LAW_REGISTRY if other.constant_speed)
    with pytest.raises(ValueError, match=f"clutch_law = '{law.name}' is not supported by constant-speed sweeps; "
                                         f"allowed there: {allowed}"):
        StepGrid(p, SweepSettings())
