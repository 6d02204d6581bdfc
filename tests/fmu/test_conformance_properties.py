"""Property tests: random FMI 2.0 call sequences and random values through the three real FMUs.

hypothesis draws a call sequence (legal and illegal orders, NaN, inf, 1e300,
negative, INT_MAX, tiny and huge steps, unknown value references, saved and
freed FMU states); conformance_host.run_calls runs it in a fresh fmpy process
with a time limit. Asserted for every sequence: the process exits with 0 (no
crash, clean unload), no call returns fmi2Fatal, every call returns within
``CALL_SECONDS``, every refused call logs a message under a declared category
(run_calls), and every accepted output read is finite. A second property:
restoring a saved FMU state, directly or through its serialized bytes, and
repeating the same steps gives bit-identical outputs.

The examples are derandomized (the suite stays deterministic) and few: each is
one process start (about 1-2 s with the warm numba cache).
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest
from conformance_host import DISCARD, ERROR, FMUS, INT_MAX, NULL, OK, SKIPPED, model_description_of_unzip, run_calls
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

#: Time limit of one sequence's process (s): a hang guard, not a measurement. The work of one call is bounded by
#: counts instead (a doStep takes at most max_internal_steps RK4 steps: test_conformance.py).
SEQUENCE_SECONDS = 240.0
EXAMPLES = {"TwoSpeedTransmission": 6, "TurboshaftEngine": 6, "MainRotor": 6}

SPECIAL_REALS = [math.nan, math.inf, -math.inf, 1e300, -1e300, 1e14, -1.0, 0.0, -0.0, 5e-324, 1e-12, 0.5, 60.0]
SPECIAL_INTS = [0, 1, -1, 10, 1000, INT_MAX, -INT_MAX - 1]
STEPS = [1e-300, 1e-12, 1e-9, 1e-6, 1e-4, 1e-3, 1e-2, 0.1, 1.0, 1e6, 0.0, -1e-3, math.nan, math.inf]


def _variables(unzip: Path) -> dict[str, list[str]]:
    """Variable names by type (outputs included: setting them must be refused)."""
    names: dict[str, list[str]] = {"Real": [], "Integer": [], "Boolean": []}
    for sv in model_description_of_unzip(unzip).iter("ScalarVariable"):
        kind = next(iter(sv)).tag
        if kind in names:
            names[kind].append(sv.get("name"))
    return names


def _call(draw: st.DrawFn, names: dict[str, list[str]]) -> list[Any]:
    reals = st.one_of(st.sampled_from(SPECIAL_REALS), st.floats(allow_nan=True, allow_infinity=True))
    ints = st.one_of(st.sampled_from(SPECIAL_INTS), st.integers(-(2**31), INT_MAX))
    kind = draw(st.sampled_from(["setReal"] * 4 + ["setInteger", "setBoolean", "getReal", "outputs", "doStepNext",
                                 "doStepNext", "doStep", "setupExperiment", "enterInitializationMode",
                                 "exitInitializationMode", "terminate", "reset", "getFMUstate", "setFMUstate",
                                 "freeFMUstate", "serializeFMUstate", "deSerializeFMUstate", "lastSuccessfulTime",
                                 "terminated", "cancelStep", "setRealUnknown"]))
    if kind == "setReal":
        return ["setReal", draw(st.sampled_from(names["Real"])), draw(reals)]
    if kind == "setRealUnknown":
        return ["setReal", draw(st.sampled_from([1066, INT_MAX, 2**32 - 1])), draw(reals)]
    if kind == "setInteger":
        return ["setInteger", draw(st.sampled_from(names["Integer"] or names["Real"])), draw(ints)]
    if kind == "setBoolean":
        return ["setBoolean", draw(st.sampled_from(names["Boolean"] or names["Real"])), draw(st.booleans())]
    if kind == "getReal":
        return ["getReal", draw(st.sampled_from(names["Real"]))]
    if kind == "doStepNext":
        return ["doStepNext", draw(st.sampled_from(STEPS))]
    if kind == "doStep":
        return ["doStep", draw(st.sampled_from([0.0, -1.0, 1e300, math.nan])), draw(st.sampled_from(STEPS))]
    if kind == "setupExperiment":
        return ["setupExperiment", draw(st.sampled_from([0.0, 1.0, -5.0, 1e300, math.nan]))]
    if kind in ("setFMUstate", "freeFMUstate", "serializeFMUstate", "deSerializeFMUstate"):
        return [kind, draw(st.integers(0, 3))]
    return [kind]


@st.composite
def call_sequences(draw: st.DrawFn, names: dict[str, list[str]]) -> list[list[Any]]:
    """instantiate, usually a proper initialization (with random values set in it), then random calls."""
    calls: list[list[Any]] = [["instantiate", {"logging": draw(st.booleans())}]]
    if draw(st.integers(0, 9)) < 7:
        calls += [["setupExperiment", 0.0], ["enterInitializationMode"]]
        calls += [_call(draw, names) for _ in range(draw(st.integers(0, 3)))]
        calls += [["exitInitializationMode"]]
    calls += [_call(draw, names) for _ in range(draw(st.integers(3, 20)))]
    return calls + [["outputs"]]


@pytest.mark.slow
@pytest.mark.parametrize("name", FMUS)
def test_random_call_sequences_never_crash_and_every_refusal_is_logged(unzipped, name):
    unzip = unzipped[name]
    names = _variables(unzip)

    @settings(max_examples=EXAMPLES[name], deadline=None, derandomize=True, database=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
    @given(calls=call_sequences(names))
    def one_sequence(calls: list[list[Any]]) -> None:
        records = run_calls(unzip, calls, timeout=SEQUENCE_SECONDS)
        for r in records:
            assert r["status"] in (OK, DISCARD, ERROR, NULL, SKIPPED), r  # never fmi2Fatal or a warning
            if r["call"][0] == "outputs" and r["status"] == OK:
                assert all(isinstance(v, (bool, int)) or math.isfinite(v) for v in r["value"].values()), r
            if r["call"][0] in ("getReal", "lastSuccessfulTime") and r["status"] == OK:
                assert math.isfinite(r["value"]), r

    one_sequence()


INPUT_VALUES = {  # within the declared ranges
    "TwoSpeedTransmission": ("torque_drive_Nm", st.floats(0.0, 3000.0)),
    "TurboshaftEngine": ("omega_rad_s", st.floats(0.0, 200.0)),
    "MainRotor": ("collective", st.floats(0.0, 1.0)),
}


@pytest.mark.slow
@pytest.mark.parametrize("name", FMUS)
def test_restoring_a_state_repeats_the_steps_bit_for_bit(unzipped, name):
    unzip = unzipped[name]
    variable, values = INPUT_VALUES[name]

    @settings(max_examples=3, deadline=None, derandomize=True, database=None,
              suppress_health_check=[HealthCheck.too_slow])
    @given(steps=st.lists(st.tuples(st.sampled_from([1e-4, 1e-3, 2.5e-3]), values), min_size=1, max_size=5))
    def one_run(steps: list[tuple[float, float]]) -> None:
        replay = [c for h, u in steps for c in (["setReal", variable, u], ["doStepNext", h])] + [["outputs"]]
        calls = [["instantiate"], ["setupExperiment", 0.0], ["enterInitializationMode"], ["exitInitializationMode"],
                 ["doStepNext", 1e-3], ["getFMUstate"], ["serializeFMUstate", 0], *replay,
                 ["setFMUstate", 0], *replay, ["deSerializeFMUstate", 0], ["setFMUstate", 1], *replay]
        records = run_calls(unzip, calls, timeout=SEQUENCE_SECONDS)
        runs = [r["value"] for r in records if r["call"] == ["outputs"]]
        assert all(r["status"] == OK for r in records), [r for r in records if r["status"] != OK]
        assert runs[0] == runs[1] == runs[2]  # exact equality: the JSON text of every double

    one_run()
