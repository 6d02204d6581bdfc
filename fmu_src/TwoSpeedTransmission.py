"""FMI 2.0 co-simulation slave of the two-speed transmission (low-gear mode), torque-driven.

Thin: the parameters are the library's :class:`twospeed.Parameters` fields
(validated by it), the integration and every output of a communication step
come from one call of :func:`twospeed.core.drive.communication_step` (RK4 in
absolute angles, mesh phases from the rotation angles, docs/model.md's step size for
the current speed). Inputs are the driving torque on gear 1 and the load torque
on gear 4 (N m). Every variable's description ends with its unit in brackets,
which ``build_fmu.py`` turns into the ``unit`` attribute.

Errors: every bad value raises when it is set (non-finite or outside the
library's range, which modelDescription.xml declares as min/max; the export
library returns fmi2Error with the message and the variable keeps its value).
A doStep whose internal step count exceeds ``max_internal_steps`` is refused
up front with fmi2Discard and the count in the log; a numerical blow-up rolls
the state back to the start of the step, logs time and state, and returns
fmi2Discard. ``__init__`` is cheap (no JIT,
no file I/O): pythonfmu re-creates the slave on fmi2Reset.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from pythonfmu import Boolean, Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real, String
from pythonfmu.enums import Fmi2Status
from twospeed_fmi_support import (
    DEFAULT_STEP_BUDGET,
    LOG_CATEGORIES,
    STEP_BUDGET_LIMIT,
    Range,
    checked,
    load_numba_without_blas_probe,
    require_keys,
    step_budget_refusal,
    write_ranges,
)

load_numba_without_blas_probe()  # before the library's kernels: half a second of this FMU's start-up

from twospeed.core import drive as D  # noqa: E402
from twospeed.core import fmu_variables as V  # noqa: E402
from twospeed.core.step_rule import step_size_s  # noqa: E402
from twospeed.model.dofs import N_STATES, W1  # noqa: E402
from twospeed.model.equations import P_WINDUP_REF  # noqa: E402
from twospeed.model.parameters import FIELD_NAMES, PARAMETER_INFO, Parameters  # noqa: E402

_DEFAULTS = Parameters()

#: Model parameters: library field name -> description [unit], read from the library's field metadata
#: (twospeed.Parameters.field_info(), which also holds the allowed ranges). The torques are inputs instead.
PARAMETERS: dict[str, str] = {
    name: f"{info.description} [{info.unit}]" if info.unit else info.description
    for name, info in Parameters.field_info().items() if name not in ("torque_drive_Nm", "torque_load_Nm")
}

#: Largest |speed| of gear 1 at the start (rad/s): ~95,000 rpm, above any gearbox input shaft.
OMEGA_START_LIMIT_RAD_S = 1.0e4
#: Largest fixed internal step (s): a tenth of the period of a 100 Hz mode; 0 selects the automatic rule.
INTERNAL_STEP_LIMIT_S = 1.0e-3

#: min/max of every numeric parameter and input: the library's validated ranges, plus the FMU's own.
RANGES: dict[str, Range] = {
    **{name: (info.minimum, info.maximum) for name, info in PARAMETER_INFO.items() if info.kind is not str},
    "omega_1_start_rad_s": (-OMEGA_START_LIMIT_RAD_S, OMEGA_START_LIMIT_RAD_S),
    "internal_step_s": (0.0, INTERNAL_STEP_LIMIT_S),
    "max_internal_steps": (1, STEP_BUDGET_LIMIT),
}

#: The FMU's own parameters, inputs and outputs (name, description, unit, window slot) are declared once, in
#: twospeed.core.fmu_variables. The outputs live in the kernel's window vector (twospeed.core.drive.C_*), which
#: the kernel writes in place; the Real ones are its head.
_REAL_OUTPUTS = tuple(o.name for o in V.REAL_OUTPUTS)
_INPUTS = tuple(i.name for i in V.INPUTS)

_STATE_KEYS = ("_clock", "_initialized", *_INPUTS, *(o.name for o in V.OUTPUTS))

#: The slave keeps its Real outputs and inputs in two arrays that the export library reads and writes directly
#: (FastReals.hpp: getReal/setReal without a Python call): the outputs are the head of the kernel's window vector;
#: the inputs with the library's allowed range, checked on the fast path too.
_INPUT_BOUNDS = np.array([[Parameters.field_info()[n].minimum, Parameters.field_info()[n].maximum] for n in _INPUTS])

#: A communication point may differ from the expected one (the slave's integer-count clock) by this fraction of
#: the step: masters that count time exactly (t = t0 + n h, integer nanoseconds) differ from it by rounding, a
#: skipped or repeated step by the whole step.
COMMUNICATION_POINT_TOLERANCE = 1e-6


class TwoSpeedTransmission(Fmi2Slave):
    """Two-speed helicopter transmission, low-gear mode: two spur pairs, two shafts, one-way clutch."""

    author = "twospeed"
    description = ("Torque-driven two-speed helicopter transmission (low-gear mode): two spur gear pairs with "
                   "time-varying stiffness, backlash and STE, two shafts and a one-way sprag clutch; internal "
                   "fixed-step RK4")
    version = "0.1.0"
    license = "MIT"
    log_categories = LOG_CATEGORIES

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self._window = np.zeros(D.C_SIZE)  # every output (zero until computed), written by the kernel
        self._real_outputs = self._window[:len(_REAL_OUTPUTS)]  # the Real outputs: a view the export library reads
        self._inputs = np.zeros(len(_INPUTS))
        for name in PARAMETERS:
            setattr(self, name, getattr(_DEFAULTS, name))
        self.omega_1_start_rad_s = 100.0
        self.internal_step_s = 0.0
        self.start_static = True
        self.max_internal_steps = DEFAULT_STEP_BUDGET
        self.torque_drive_Nm = float(_DEFAULTS.torque_drive_Nm)
        self.torque_load_Nm = float(_DEFAULTS.derived.torque_load_Nm)
        self._initialized = False
        self._start_time = 0.0
        self._clock = (0.0, 0, 0.0)  # communication time = base (s) + count * step (s)
        self._x = np.zeros(N_STATES)
        self._model: Any = None  # _Model, built at exit_initialization_mode
        self._preview_speeds()

        for name, text in PARAMETERS.items():
            self._register_parameter(name, text)
        for parameter in V.FMU_PARAMETERS:
            self._register_parameter(parameter.name, parameter.fmi_description)
        for i in V.INPUTS:
            self.register_variable(Real(i.name, causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                                        description=i.fmi_description, setter=self._input_setter(i.name)))
        for o in V.OUTPUTS:
            cls = {float: Real, bool: Boolean, int: Integer}[o.kind]
            self.register_variable(cls(o.name, causality=Fmi2Causality.output, initial=Fmi2Initial.calculated,
                                       variability=Fmi2Variability.continuous if o.kind is float
                                       else Fmi2Variability.discrete, description=o.fmi_description))
        self._fmi_fast_reals = self._publish_reals()

    # ---- registration helpers ----

    def _register_parameter(self, name: str, text: str) -> None:
        value = getattr(self, name)
        cls = String if isinstance(value, str) else Boolean if isinstance(value, bool) else (
            Integer if isinstance(value, int) else Real)
        self.register_variable(cls(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                                   description=text, setter=self._parameter_setter(name, type(value))))

    def _parameter_setter(self, name: str, kind: type):
        allowed = RANGES.get(name) if kind is not bool else None

        def setter(value: Any) -> None:  # only before fmi2ExitInitializationMode: the export library enforces it
            if name in PARAMETER_INFO:  # the library's check: its range and message
                PARAMETER_INFO[name].check(value)
            elif allowed is not None:
                checked(name, value, allowed)
            setattr(self, name, kind(value))
            self._preview_speeds()
        return setter

    def _input_setter(self, name: str):
        def setter(value: float) -> None:
            PARAMETER_INFO[name].check(value)  # the library's range for the torques
            setattr(self, name, float(value))
        return setter

    def to_xml(self, model_options: dict[str, str] | None = None) -> Any:
        """pythonfmu's model description plus min/max of every parameter and input."""
        return write_ranges(super().to_xml(model_options or {}), RANGES)

    def _preview_speeds(self) -> None:
        """Before initialization, show the start speeds in the outputs (importers may read them then)."""
        ratio = (self.teeth_2 / self.teeth_1) * (self.teeth_4 / self.teeth_3)
        self.omega_1_rad_s = self.omega_rigid_rad_s = float(self.omega_1_start_rad_s)
        self.omega_4_rad_s = float(self.omega_1_start_rad_s) / ratio
        self.mesh_frequency_12_rad_s = self.teeth_1 * float(self.omega_1_start_rad_s)

    # ---- FMI calls ----

    def setup_experiment(self, start_time: float, stop_time: float | None = None,
                         tolerance: float | None = None) -> None:
        """Record the start time (s); the first doStep must start there."""
        if not math.isfinite(start_time):
            raise ValueError(f"start time = {start_time} is not allowed; allowed: finite [s]")
        self._start_time = float(start_time)
        self._clock = (self._start_time, 0, 0.0)

    def exit_initialization_mode(self) -> None:
        """Validate the parameters, build the model (JIT on first use) and set the initial state."""
        try:
            model = _Model.build(self)
        except ValueError as exc:
            self.log(f"initialization failed: {exc}", Fmi2Status.error)
            raise
        self._model = model
        self._x = model.initial_state(self.omega_1_start_rad_s, self.torque_drive_Nm, self.start_static)
        self._clock = (self._start_time, 0, 0.0)
        model.write_instant(self._x, self._window)
        self._initialized = True

    def do_step(self, current_time: float, step_size: float) -> bool:
        """Advance by step_size (s) in internal RK4 steps; False (fmi2Discard) on numerical blow-up.

        One compiled call (:func:`twospeed.core.drive.communication_step`) integrates and writes every output.
        """
        if not self._initialized:
            raise RuntimeError("doStep before fmi2ExitInitializationMode")
        if not (math.isfinite(step_size) and step_size > 0.0):
            raise ValueError(f"communication step size = {step_size!r} is not allowed; allowed: finite and > 0 [s]")
        expected = self._time
        if not (math.isfinite(current_time)
                and abs(current_time - expected) <= COMMUNICATION_POINT_TOLERANCE * step_size):
            raise ValueError(f"communication point t = {current_time!r} s is not the expected one, "
                             f"t = {expected!r} s (previous point + step size)")
        model = self._model
        n_steps, h = model.plan(step_size, self.internal_step_s, self._window[D.C_OMEGA_RIGID])
        refusal = step_budget_refusal(n_steps, self.max_internal_steps, step_size, h)
        if refusal is not None:
            self.log(refusal, Fmi2Status.discard)
            return False
        x = self._x
        code = model.advance(x, n_steps, h, self._inputs, self._window)
        if code < 0:
            failed = -code - 1
            t_fail = current_time + (failed + 1) * h
            state = ", ".join(f"{n}={s:.9g}" for n, s in zip(model.state_names, x))
            self.log(f"numerical blow-up at t = {t_fail:.9g} s (internal step {failed} of {n_steps}, h = {h:.6g} s, "
                     f"torques T_D = {self.torque_drive_Nm:.9g} N.m, T_L = {self.torque_load_Nm:.9g} N.m); "
                     f"state: {state}; the step is rolled back to t = {current_time:.9g} s", Fmi2Status.discard)
            model.roll_back(x)
            return False
        base, count, last = self._clock
        self._clock = (base, count + 1, last) if step_size == last else (current_time, 1, step_size)
        return True

    # ---- FMU state: the full internal state, JSON-serializable ----

    def _get_fmu_state(self) -> dict[str, Any]:
        state = {key: getattr(self, key) for key in _STATE_KEYS}
        state["_x"] = self._x.tolist()
        state["_start_time"] = self._start_time
        state["_parameters"] = {name: getattr(self, name) for name in self._parameter_names()}
        state["_windup_ref"] = float(self._model.v[P_WINDUP_REF]) if self._model is not None else 0.0
        return state

    def _set_fmu_state(self, state: dict[str, Any]) -> None:
        require_keys(state, (*_STATE_KEYS, "_x", "_start_time", "_parameters", "_windup_ref"), type(self).__name__)
        params = state["_parameters"]
        for name in self._parameter_names():
            setattr(self, name, params[name])
        for key in _STATE_KEYS:
            setattr(self, key, state[key])
        self._clock = tuple(self._clock)  # JSON made it a list
        self._x = np.array(state["_x"], dtype=np.float64)
        self._start_time = state["_start_time"]
        self._model = _Model.build(self) if self._initialized else None
        if self._model is not None:
            self._model.v[P_WINDUP_REF] = state["_windup_ref"]

    def _parameter_names(self) -> tuple[str, ...]:
        return (*PARAMETERS, *(parameter.name for parameter in V.FMU_PARAMETERS))

    @property
    def _time(self) -> float:
        """The expected communication point (s): base + count * step of the integer-count clock."""
        base, count, step = self._clock
        return base + count * step

    def _publish_reals(self) -> tuple[np.ndarray, ...]:
        """The arrays FastReals.hpp reads: (outputs, slot of each vr in them, inputs, slots, input bounds)."""
        refs = {variable.name: vr for vr, variable in self.vars.items()}
        output_slot = np.full(len(self.vars), -1, dtype=np.int32)
        input_slot = np.full(len(self.vars), -1, dtype=np.int32)
        output_slot[[refs[name] for name in _REAL_OUTPUTS]] = np.arange(len(_REAL_OUTPUTS))
        input_slot[[refs[name] for name in _INPUTS]] = np.arange(len(_INPUTS))
        return self._real_outputs, output_slot, self._inputs, input_slot, _INPUT_BOUNDS


def _array_element(array: str, index: int, kind: type = float) -> property:
    """An attribute of type kind (float, bool for a 1.0/0.0 flag, int for a count) that lives in element index of
    the slave's array (so the export library and the kernel see it)."""
    def get(self: TwoSpeedTransmission) -> Any:
        return kind(getattr(self, array)[index])

    def put(self: TwoSpeedTransmission, value: Any) -> None:
        getattr(self, array)[index] = value

    return property(get, put)


for _output in V.OUTPUTS:
    setattr(TwoSpeedTransmission, _output.name, _array_element("_window", _output.slot, _output.kind))
for _slot, _name in enumerate(_INPUTS):
    setattr(TwoSpeedTransmission, _name, _array_element("_inputs", _slot))


class _Model:
    """What exit_initialization_mode derives from the parameters: packed vector, mesh constants, w_max, buffers."""

    _derived_cache: dict[tuple, tuple[np.ndarray, float]] = {}
    """Packed vector and w_max (rad/s) per parameter set, shared by the instances of a process."""

    def __init__(self, p: Parameters, key: tuple) -> None:
        from twospeed.model.dofs import STATE_NAMES
        from twospeed.model.eigen import highest_frequency_rad_s
        from twospeed.model.equations import pack, static_state

        self.params = p
        if key not in self._derived_cache:
            self._derived_cache[key] = (pack(p), highest_frequency_rad_s(p))
        cached_v, self.w_max = self._derived_cache[key]
        self.v = cached_v.copy()  # the sprag law keeps its ratchet in v: one copy per instance
        self.kept = D.drive_model(self.v)  # v with its mesh constants and speed weights
        self.buffers = D.drive_buffers()  # holds the state and clutch ratchet before the last doStep (roll-back)
        self.z1 = float(p.teeth_1)
        self.state_names = STATE_NAMES
        self._static_state = static_state

    @classmethod
    def build(cls, slave: TwoSpeedTransmission) -> _Model:
        """Validate the slave's parameters (ValueError naming parameter, value and range) and build the model."""
        values = {name: getattr(slave, name) for name in PARAMETERS}
        values["torque_drive_Nm"] = slave.torque_drive_Nm
        values["torque_load_Nm"] = slave.torque_load_Nm
        for name in ("omega_1_start_rad_s", "internal_step_s"):
            checked(name, getattr(slave, name), RANGES[name])
        unknown = set(values) - set(FIELD_NAMES)
        assert not unknown, unknown
        p = Parameters(**values)
        key = tuple(sorted((k, v) for k, v in values.items() if not k.startswith("torque")))
        return cls(p, key)

    def initial_state(self, omega_1: float, torque_drive: float, static: bool) -> np.ndarray:
        """Absolute state at t = start: rigid rotation at omega_1 (rad/s) plus the static deflections."""
        x = self._static_state(self.params, torque_drive) if static else np.zeros(N_STATES)
        x[W1:] = D.rigid_speeds(self.v, omega_1)
        return x

    def plan(self, step: float, h_override: float, omega_rigid: float) -> tuple[int, float]:
        """(number of internal steps, their size in s) for a communication step of step s from a state whose
        rigid-body speed is omega_rigid (rad/s)."""
        if h_override > 0.0:
            h_target = h_override
        else:
            h_target = step_size_s(self.z1 * omega_rigid, self.w_max)
        ratio = step / h_target * (1.0 - 1e-12)
        n = max(1, math.ceil(ratio)) if math.isfinite(ratio) else STEP_BUDGET_LIMIT + 1
        return n, step / n

    def advance(self, x: np.ndarray, n: int, h: float, torques: np.ndarray, window: np.ndarray) -> int:
        """Integrate x (the current state) over n internal steps of h s at torques (T_D, T_L in N m); every
        output into window. Returns the kernel code (< 0: blow-up; :meth:`roll_back` restores the start)."""
        return D.communication_step(x, torques, window, self.kept, self.buffers, h, n)

    def roll_back(self, x: np.ndarray) -> None:
        """Restore x and the clutch ratchet (v[P_WINDUP_REF]) to their values before the last advance."""
        D.roll_back(x, self.kept, self.buffers)

    def write_instant(self, x: np.ndarray, window: np.ndarray) -> None:
        """Outputs of state x as a one-sample window (used at initialization)."""
        D.communication_step(x, np.zeros(2), window, self.kept, self.buffers, 0.0, 0)
