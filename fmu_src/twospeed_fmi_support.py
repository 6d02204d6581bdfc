"""What the slaves share: value ranges, their min/max in modelDescription.xml, log categories, units.

Carried in each FMU's ``resources/`` next to the slave (``build_fmu.py``). The
module name is this project's own, so no other vendor's FMU shadows it; our
three FMUs in one process share the first one's copy (Python caches modules by
name), which is the same file when they come from one build. The export library (``buildtools/pythonfmu-export``)
enforces the FMI 2.0 call sequence and who may set what; this module refuses
values: a setter raises ValueError naming the variable, its value and the
allowed range, which the export library returns as fmi2Error with the message
in the log, and the variable keeps its old value.
"""

from __future__ import annotations

import math
import re
import sys
from collections.abc import Callable, Mapping
from typing import Any
from xml.etree.ElementTree import Element

#: The unit at the end of a variable's description, "text [unit]" (the slaves' convention; group 1 is the unit).
UNIT_PATTERN = re.compile(r"\[([^\[\]]+)\]\s*$")


def unit_of(description: str | None) -> str | None:
    """The unit of a description written "text [unit]", None when it names none."""
    match = UNIT_PATTERN.search(description or "")
    return match.group(1) if match else None


#: The FMU's LogCategories (category -> description); the export library files every message under one.
LOG_CATEGORIES: dict[str, str] = {
    "logStatusWarning": "Messages with status fmi2Warning.",
    "logStatusDiscard": "Messages with status fmi2Discard (a step refused or rolled back, and why).",
    "logStatusError": "Messages with status fmi2Error (a refused call or value, and why).",
    "logStatusFatal": "Messages with status fmi2Fatal.",
    "logEvents": "Informational messages (initialization, clutch law).",
    "logAll": "All messages.",
}

#: Default of the ``max_internal_steps`` parameter: the RK4 steps one doStep may take (~0.4 s of work).
DEFAULT_STEP_BUDGET = 1_000_000
#: Largest allowed ``max_internal_steps`` (a few tens of seconds of work per doStep; fits an fmi2Integer).
STEP_BUDGET_LIMIT = 100_000_000

Range = tuple[float, float]


def range_text(low: float, high: float, unit: str = "") -> str:
    """``[low, high] unit`` as the messages print it."""
    return f"[{low:.10g}, {high:.10g}]" + (f" {unit}" if unit and unit != "1" else "")


def checked(name: str, value: Any, allowed: Range, unit: str = "") -> float:
    """value as a float if it is finite and within allowed; else ValueError naming name, value and range."""
    low, high = allowed
    number = float(value)
    if not math.isfinite(number):
        raise ValueError(f"{name} = {value!r} is not finite; allowed: {range_text(low, high, unit)}")
    if not low <= number <= high:
        raise ValueError(f"{name} = {value!r} is out of range; allowed: {range_text(low, high, unit)}")
    return number


def ranged_setter(name: str, allowed: Range, assign: Callable[[Any], None], *, kind: type = float,
                  unit: str = "") -> Callable[[Any], None]:
    """A pythonfmu setter that refuses non-finite and out-of-range values, then calls assign(kind(value))."""

    def setter(value: Any) -> None:
        checked(name, value, allowed, unit)
        assign(kind(value))

    return setter


def step_budget_refusal(internal_steps: int, budget: int, step_size_s: float, internal_step_s: float) -> str | None:
    """The Discard message if a doStep of internal_steps RK4 steps exceeds the budget, else None."""
    if internal_steps <= budget:
        return None
    return (f"doStep refused: a communication step of {step_size_s:.9g} s needs {internal_steps} internal RK4 steps "
            f"of {internal_step_s:.6g} s, more than max_internal_steps = {budget}; use a shorter communication "
            "step or raise max_internal_steps")


def require_keys(state: Mapping[str, Any], keys: tuple[str, ...], model: str) -> None:
    """ValueError naming what is missing unless the FMU state (a dict) holds every key."""
    missing = [key for key in keys if key not in state]
    if missing:
        raise ValueError(f"the FMU state is not an FMU state of {model}: it lacks {', '.join(missing)}")


def write_ranges(root: Element, ranges: Mapping[str, Range]) -> Element:
    """Set min/max of the variables named in ranges in a pythonfmu model description (ElementTree root)."""
    for sv in root.iter("ScalarVariable"):
        allowed = ranges.get(sv.get("name", ""))
        if allowed is None:
            continue
        typed = next(iter(sv))
        integer = typed.tag == "Integer"
        for key, bound in zip(("min", "max"), allowed):
            typed.set(key, str(int(bound)) if integer else f"{bound:.16g}")
    return root


def load_numba_without_blas_probe() -> None:
    """Import numba's array-math registry without its BLAS probe, unless scipy.linalg is loaded already.

    On first use of its CPU target numba imports ``numba.np.arraymath``, which
    probes for BLAS by importing ``scipy.linalg`` (about 0.5 s, the largest
    part of this FMU's start-up). Our kernels use no BLAS, so the probe is
    answered "none" (a ``None`` entry in ``sys.modules`` makes that one import
    fail, as Python documents), and the entry is removed again. What the probe
    decides is only how numba compiles ``np.correlate``/``np.convolve`` in this
    process (a plain loop instead of BLAS); ``np.dot`` and ``np.linalg`` still
    find scipy when something compiles them.
    """
    probe = "scipy.linalg.cython_blas"
    if "scipy.linalg" in sys.modules or probe in sys.modules:
        return
    sys.modules[probe] = None  # type: ignore[assignment]
    try:
        import numba.np.arraymath  # noqa: F401
    finally:
        del sys.modules[probe]
