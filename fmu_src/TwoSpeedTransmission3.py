"""FMI 3.0 co-simulation export of the two-speed transmission: a thin adapter around the FMI 2.0 slave.

One slave logic, two exports. Every call (parameters, inputs, outputs,
initialization, doStep, FMU state) goes to an instance of the FMI 2.0 class
:class:`TwoSpeedTransmission.TwoSpeedTransmission`, whose registered variables
are the one source of names, causalities, variabilities, descriptions (with
the unit in brackets) and start values; min/max come from that class's model
description. So the two FMUs compute with the same code and the same
arithmetic. FMI 3.0 adds:

- the independent variable ``time`` (s), the expected communication point;
- array outputs of the per-step statistics
  (:data:`twospeed.core.fmu_variables.PAIR_ARRAYS`: one array per statistic,
  element 1 = pair 12, element 2 = pair 34), beside the scalars;
- FMI 3.0's own types: Real -> Float64, Integer -> Int32.

The checks that the FMI 2.0 export library makes in C++ (outputs and ``time``
are never set, fixed parameters only before exitInitializationMode) are made
here and raise, which our FMI 3.0 export library (buildtools/pythonfmu3-export/)
returns as fmi3Error with the message in the log. The FMI 2.0 slave's log
queue is this slave's: its messages (numerical blow-up, step budget, bad
values) reach the FMI 3.0 logger with the same status numbers (pythonfmu's and
pythonfmu3's status enumerations coincide, OK = 0 ... Fatal = 4).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Callable
from typing import Any

import numpy as np
import pythonfmu as fmi2
from pythonfmu3 import (
    Boolean,
    Dimension,
    Float64,
    Fmi3Causality,
    Fmi3Initial,
    Fmi3Slave,
    Fmi3Variability,
    Int32,
    String,
)
from twospeed_fmi_support import unit_of
from TwoSpeedTransmission import TwoSpeedTransmission

from twospeed.core.fmu_variables import PAIR_ARRAYS

#: FMI 2.0 variable class -> FMI 3.0 variable class.
_TYPES: dict[type, type] = {fmi2.Real: Float64, fmi2.Integer: Int32, fmi2.Boolean: Boolean, fmi2.String: String}

TIME_DESCRIPTION = "Simulation time: the expected communication point [s]"


class TwoSpeedTransmission3(Fmi3Slave):
    """Two-speed helicopter transmission, low-gear mode, as an FMI 3.0 co-simulation slave."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        core = TwoSpeedTransmission(**kwargs)
        self._core = core
        self.author, self.license, self.version = core.author, core.license, core.version
        self.description = core.description
        self.modelName = type(self).__name__
        self.log_categories = dict(core.log_categories)
        self.log_queue = core.log_queue  # one queue: the C++ side reads the core's messages
        self.register_variable(Float64("time", causality=Fmi3Causality.independent,
                                       variability=Fmi3Variability.continuous, description=TIME_DESCRIPTION,
                                       unit="s", getter=lambda: core._time,
                                       setter=self._refusal("time", "the independent variable")))
        for variable in core.vars.values():
            self.register_variable(self._translate(variable))
        for array in PAIR_ARRAYS:
            self.register_variable(Float64(
                array.name, causality=Fmi3Causality.output, variability=Fmi3Variability.continuous,
                initial=Fmi3Initial.calculated, description=array.fmi_description, unit=array.unit,
                dimensions=[Dimension(start="2")], getter=self._pair_getter(*array.elements),
                setter=self._refusal(array.name, "an output")))
        self._fmi_fast_reals = self._publish_reals()

    def _publish_reals(self) -> tuple[np.ndarray, ...]:
        """The FMI 2.0 slave's published arrays (FastReals.hpp) with the slots indexed by this FMU's value
        references: the same outputs, inputs and bounds arrays, so fmi3GetFloat64/fmi3SetFloat64 of the
        published scalars are answered in C++ as in FMI 2.0 (the arrays and ``time`` go through Python)."""
        outputs, output_slot, inputs, input_slot, bounds = self._core._fmi_fast_reals
        refs = {variable.name: vr for vr, variable in self.vars.items()}
        output_slot3 = np.full(max(refs.values()) + 1, -1, dtype=np.int32)
        input_slot3 = np.full(max(refs.values()) + 1, -1, dtype=np.int32)
        for vr, variable in self._core.vars.items():
            output_slot3[refs[variable.name]] = output_slot[vr]
            input_slot3[refs[variable.name]] = input_slot[vr]
        return outputs, output_slot3, inputs, input_slot3, bounds

    def _translate(self, variable: Any) -> Any:
        """The FMI 3.0 variable of an FMI 2.0 one: same name, causality, variability, initial, description."""
        cls = _TYPES[type(variable)]
        causality = Fmi3Causality[variable.causality.name]
        extra = {"unit": unit_of(variable.description)} if cls is Float64 else {}
        if variable.causality is fmi2.Fmi2Causality.output:
            setter = self._refusal(variable.name, "an output")
        elif variable.variability is fmi2.Fmi2Variability.fixed:
            setter = self._before_initialization(variable.name, variable.setter)
        else:
            setter = variable.setter
        return cls(variable.name, causality=causality, variability=Fmi3Variability[variable.variability.name],
                   initial=Fmi3Initial[variable.initial.name] if variable.initial is not None else None,
                   description=variable.description, getter=variable.getter, setter=setter, **extra)

    def _pair_getter(self, first: str, second: str) -> Callable[[], list[float]]:
        core = self._core
        return lambda: [float(getattr(core, first)), float(getattr(core, second))]

    def _before_initialization(self, name: str, setter: Callable[[Any], None]) -> Callable[[Any], None]:
        def checked_setter(value: Any) -> None:
            if self._core._initialized:
                raise RuntimeError(f"{name} is a fixed parameter: it can be set only before "
                                   "fmi3ExitInitializationMode (or after fmi3Reset)")
            setter(value)
        return checked_setter

    @staticmethod
    def _refusal(name: str, what: str) -> Callable[[Any], None]:
        def refuse(value: Any) -> None:
            raise RuntimeError(f"{name} is {what} and cannot be set (value {value!r} refused)")
        return refuse

    # ---- model description ----

    def to_xml(self, model_options: dict[str, str] | None = None) -> ET.Element:
        """pythonfmu3's model description plus min/max of every variable the FMI 2.0 description bounds."""
        root = super().to_xml(model_options or {})
        bounds = {}
        for sv in self._core.to_xml({}).iter("ScalarVariable"):
            kind = next(iter(sv))
            bounds[sv.get("name")] = {key: kind.get(key) for key in ("min", "max") if kind.get(key) is not None}
        variables = root.find("ModelVariables")
        assert variables is not None, "pythonfmu3 writes ModelVariables"
        for element in variables:
            for key, value in bounds.get(element.get("name"), {}).items():
                element.set(key, value)
        return root

    # ---- FMI calls: the FMI 2.0 slave's ----

    def setup_experiment(self, start_time: float) -> None:
        """Start time (s) from fmi3EnterInitializationMode (our export library passes it)."""
        self._core.setup_experiment(start_time)

    def enter_initialization_mode(self) -> None:
        self._core.enter_initialization_mode()

    def exit_initialization_mode(self) -> None:
        self._core.exit_initialization_mode()

    def do_step(self, current_time: float, step_size: float) -> bool:
        """The FMI 2.0 slave's doStep: False (fmi3Discard) on a refused budget or a numerical blow-up."""
        return self._core.do_step(current_time, step_size)

    def terminate(self) -> None:
        self._core.terminate()

    def _get_fmu_state(self) -> dict[str, Any]:
        return self._core._get_fmu_state()

    def _set_fmu_state(self, state: dict[str, Any]) -> None:
        self._core._set_fmu_state(state)

