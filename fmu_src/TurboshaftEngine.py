"""FMI 2.0 co-simulation slave: turboshaft engine with a PI speed governor (twospeed.model.components).

Input: the output-shaft speed (rad/s) and the power available (W); output:
the shaft torque (N m) for the transmission's driving-torque input. Thin: the
model is :class:`twospeed.model.components.TurboshaftEngine`. Every parameter and
input has a range (``RANGES``, min/max in modelDescription.xml); a non-finite
or out-of-range value raises ValueError when it is set, which the export
library returns as fmi2Error (the variable keeps its value).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Real
from twospeed_fmi_support import LOG_CATEGORIES, Range, ranged_setter, require_keys, write_ranges

from twospeed.model.components import EngineSettings, check_communication_step
from twospeed.model.components import TurboshaftEngine as EngineModel

PARAMETERS = {
    "speed_idle_rad_s": "Governor reference at idle [rad/s]",
    "speed_cruise_rad_s": "Governor reference at cruise [rad/s]",
    "ramp_start_s": "Start of the idle-to-cruise reference ramp [s]",
    "ramp_time_s": "Duration of the reference ramp, 0 = cruise reference throughout [s]",
    "gain_p_Nms_per_rad": "Proportional gain of the speed governor [N.m.s/rad]",
    "gain_i_Nm_per_rad": "Integral gain of the speed governor [N.m/rad]",
    "lag_time_constant_s": "Time constant of the first-order torque lag (gas generator) [s]",
    "torque_max_Nm": "Torque limit of the engine [N.m]",
    "drag_Nms_per_rad": "Drag of the engine side, torque = drag * speed [N.m.s/rad]",
    "torque_start_Nm": "Shaft torque at the start, drag included (governor integral set to match) [N.m]",
}


#: Largest |shaft speed| (rad/s): ~95,000 rpm, above any turboshaft output shaft.
SPEED_LIMIT_RAD_S = 1.0e4
#: Largest torque (N m) and power (W): well above the largest helicopter engines (~10 MW, ~0.1 MN m).
TORQUE_LIMIT_NM = 1.0e6
POWER_LIMIT_W = 1.0e8
#: Longest time parameter (s): one day.
TIME_LIMIT_S = 86400.0

#: min/max of every parameter and input.
RANGES: dict[str, Range] = {
    "speed_idle_rad_s": (0.0, SPEED_LIMIT_RAD_S),
    "speed_cruise_rad_s": (0.0, SPEED_LIMIT_RAD_S),
    "ramp_start_s": (0.0, TIME_LIMIT_S),
    "ramp_time_s": (0.0, TIME_LIMIT_S),
    "gain_p_Nms_per_rad": (0.0, 1.0e6),
    "gain_i_Nm_per_rad": (0.0, 1.0e7),
    "lag_time_constant_s": (1.0e-4, 100.0),
    "torque_max_Nm": (1.0, TORQUE_LIMIT_NM),
    "drag_Nms_per_rad": (0.0, 1.0e4),
    "torque_start_Nm": (-TORQUE_LIMIT_NM, TORQUE_LIMIT_NM),
    "omega_start_rad_s": (0.0, SPEED_LIMIT_RAD_S),
    "omega_rad_s": (-SPEED_LIMIT_RAD_S, SPEED_LIMIT_RAD_S),
    "power_available_W": (0.0, POWER_LIMIT_W),
}


class TurboshaftEngine(Fmi2Slave):
    """Turboshaft engine: PI speed governor, torque and power limits, first-order lag, shaft drag."""

    author = "twospeed"
    description = "Turboshaft engine with PI speed governor, torque limit, power-available limit and torque lag"
    log_categories = LOG_CATEGORIES

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        defaults = EngineSettings()
        for name in PARAMETERS:
            setattr(self, name, getattr(defaults, name))
        self.omega_start_rad_s = defaults.speed_cruise_rad_s
        self.omega_rad_s = defaults.speed_cruise_rad_s
        self.power_available_W = 2.0e5
        self.torque_Nm = defaults.torque_start_Nm
        self.speed_reference_rad_s = defaults.speed_cruise_rad_s
        self._engine: EngineModel | None = None
        self._time = 0.0
        for name, text in {**PARAMETERS, "omega_start_rad_s": "Shaft speed at the start [rad/s]"}.items():
            self.register_variable(Real(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                                        description=text, setter=self._parameter_setter(name)))
        for name, text in (("omega_rad_s", "Output-shaft speed (gear 1 of the transmission) [rad/s]"),
                           ("power_available_W", "Power available from the gas generator, 0 = flame-out [W]")):
            self.register_variable(Real(name, causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                                        description=text, setter=ranged_setter(name, RANGES[name],
                                                                               self._assigner(name))))
        for name, text in (("torque_Nm", "Shaft torque delivered to the transmission (drag included) [N.m]"),
                           ("speed_reference_rad_s", "Governor speed reference [rad/s]")):
            self.register_variable(Real(name, causality=Fmi2Causality.output, initial=Fmi2Initial.calculated,
                                        variability=Fmi2Variability.continuous, description=text))

    def _parameter_setter(self, name: str):
        def assign(value: float) -> None:  # only before fmi2ExitInitializationMode: the export library enforces it
            setattr(self, name, value)
            self.torque_Nm = float(self.torque_start_Nm)  # what an importer reads before initialization ends
        return ranged_setter(name, RANGES[name], assign)

    def _assigner(self, name: str):
        return lambda value: setattr(self, name, value)

    def to_xml(self, model_options: dict[str, str] | None = None) -> Any:
        """pythonfmu's model description plus min/max of every parameter and input."""
        return write_ranges(super().to_xml(model_options or {}), RANGES)

    def setup_experiment(self, start_time: float, stop_time: float | None = None,
                         tolerance: float | None = None) -> None:
        self._time = float(start_time)

    def exit_initialization_mode(self) -> None:
        settings = EngineSettings(**{name: float(getattr(self, name)) for name in PARAMETERS})
        if not (math.isfinite(self.omega_start_rad_s) and self.omega_start_rad_s >= 0):
            raise ValueError(f"omega_start_rad_s = {self.omega_start_rad_s} is out of range; allowed: >= 0")
        self._engine = EngineModel(settings, float(self.omega_start_rad_s))
        self._write(float(self.omega_start_rad_s))

    def _write(self, omega: float) -> None:
        assert self._engine is not None
        self.torque_Nm = self._engine.shaft_torque_Nm(omega)
        self.speed_reference_rad_s = self._engine.reference_rad_s(self._time)

    def do_step(self, current_time: float, step_size: float) -> bool:
        check_communication_step(current_time, step_size, self._time)
        for name in ("omega_rad_s", "power_available_W"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"input {name} = {getattr(self, name)} is not finite")
        assert self._engine is not None
        self._engine.step(current_time, step_size, float(self.omega_rad_s), float(self.power_available_W))
        self._time = current_time + step_size
        self._write(float(self.omega_rad_s))
        return True

    def _get_fmu_state(self) -> dict[str, Any]:
        state = {name: getattr(self, name) for name in (*PARAMETERS, "omega_start_rad_s", "omega_rad_s",
                                                        "power_available_W", "torque_Nm", "speed_reference_rad_s")}
        state["_time"] = self._time
        if self._engine is not None:
            state["_engine"] = {"torque": self._engine.torque_Nm, "integral": self._engine.integral,
                                "omega": self._engine.omega, "settings": dataclasses.asdict(self._engine.s)}
        return state

    def _set_fmu_state(self, state: dict[str, Any]) -> None:
        require_keys(state, (*PARAMETERS, "omega_start_rad_s", "_time"), type(self).__name__)
        for name, value in state.items():
            if not name.startswith("_"):
                setattr(self, name, value)
        self._time = state["_time"]
        if "_engine" in state:
            e = state["_engine"]
            self._engine = EngineModel(EngineSettings(**e["settings"]), e["omega"])
            self._engine.torque_Nm, self._engine.integral = e["torque"], e["integral"]

