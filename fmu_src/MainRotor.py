"""FMI 2.0 co-simulation slave: main rotor on an elastic mast (twospeed.model.components.MainRotor).

Inputs: the transmission output angle and speed (gear 4, rad and rad/s) and
the collective pitch (0..1); output: the mast torque (N m) for the
transmission's load-torque input, and the rotor speed. Thin: the model is
:class:`twospeed.model.components.MainRotor`. Every parameter and input has a range
(``RANGES``, min/max in modelDescription.xml); a non-finite or out-of-range
value raises ValueError when it is set (fmi2Error, the variable keeps its value).
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from pythonfmu import Fmi2Causality, Fmi2Initial, Fmi2Slave, Fmi2Variability, Integer, Real
from pythonfmu.enums import Fmi2Status
from twospeed_fmi_support import DEFAULT_STEP_BUDGET, LOG_CATEGORIES, Range, ranged_setter, require_keys, write_ranges

from twospeed.model.components import MainRotor as RotorModel
from twospeed.model.components import RotorSettings, check_communication_step

PARAMETERS = {
    "inertia_kgm2": "Rotor inertia [kg.m2]",
    "mast_stiffness_Nm_per_rad": "Torsional stiffness of the mast [N.m/rad]",
    "mast_damping_ratio": "Damping ratio of the mast on the rotor inertia [1]",
    "drag_profile_Nms2": "Aerodynamic torque coefficient k_0, torque = (k_0 + k_1 collective) omega^2 [N.m.s2]",
    "drag_collective_Nms2": "Aerodynamic torque coefficient k_1 per unit collective [N.m.s2]",
}
INPUTS = {
    "theta_in_rad": "Angle of the transmission output, gear 4 [rad]",
    "omega_in_rad_s": "Speed of the transmission output, gear 4 [rad/s]",
    "collective": "Collective pitch, 0..1 [1]",
}


#: Largest |speed| (rad/s) of the rotor and the transmission output: far above any rotor or gearbox output.
SPEED_LIMIT_RAD_S = 1.0e4
#: Largest |angle| (rad) of the transmission output: 1e4 rad/s for a day.
ANGLE_LIMIT_RAD = 1.0e9

#: Largest RK4 sub-step times the rotor's fastest rate (mast frequency + aerodynamic damping rate, 1/s):
#: RK4 is stable for an undamped oscillator below 2.83; at 1 it loses 0.5 % amplitude per sub-step.
STABLE_STEP_RATE = 1.0

#: min/max of every parameter and input.
RANGES: dict[str, Range] = {
    "inertia_kgm2": (1.0e-3, 1.0e6),
    "mast_stiffness_Nm_per_rad": (1.0e2, 1.0e9),
    "mast_damping_ratio": (0.0, 1.0),
    "drag_profile_Nms2": (0.0, 1.0e3),
    "drag_collective_Nms2": (0.0, 1.0e3),
    "omega_start_rad_s": (-SPEED_LIMIT_RAD_S, SPEED_LIMIT_RAD_S),
    "substeps": (1, DEFAULT_STEP_BUDGET),
    "theta_in_rad": (-ANGLE_LIMIT_RAD, ANGLE_LIMIT_RAD),
    "omega_in_rad_s": (-SPEED_LIMIT_RAD_S, SPEED_LIMIT_RAD_S),
    "collective": (0.0, 1.0),
}


class MainRotor(Fmi2Slave):
    """Main rotor inertia with aerodynamic torque, driven through an elastic mast."""

    author = "twospeed"
    description = "Main rotor: inertia, aerodynamic torque ~ speed^2 with collective pitch, elastic mast"
    log_categories = LOG_CATEGORIES

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        defaults = RotorSettings()
        for name in PARAMETERS:
            setattr(self, name, getattr(defaults, name))
        self.substeps = defaults.substeps
        self.omega_start_rad_s = 60.0
        self.theta_in_rad = 0.0
        self.omega_in_rad_s = 60.0
        self.collective = 0.5
        self.torque_mast_Nm = 0.0
        self.omega_rotor_rad_s = 60.0
        self.torque_aero_Nm = 0.0
        self._rotor: RotorModel | None = None
        self._time = 0.0
        for name, text in {**PARAMETERS, "omega_start_rad_s": "Rotor speed at the start [rad/s]"}.items():
            self.register_variable(Real(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed,
                                        description=text, setter=self._start_setter(name)))
        self.register_variable(Integer("substeps", causality=Fmi2Causality.parameter,
                                       variability=Fmi2Variability.fixed,
                                       description="RK4 sub-steps per communication step (bounded: at most "
                                                   f"{DEFAULT_STEP_BUDGET} per doStep)",
                                       setter=ranged_setter("substeps", RANGES["substeps"],
                                                            self._start_setter("substeps"), kind=int)))
        for name, text in INPUTS.items():
            self.register_variable(Real(name, causality=Fmi2Causality.input, variability=Fmi2Variability.continuous,
                                        description=text, setter=self._start_setter(name)))
        for name, text in (("torque_mast_Nm", "Mast torque: the load torque on the transmission output [N.m]"),
                           ("omega_rotor_rad_s", "Rotor speed [rad/s]"),
                           ("torque_aero_Nm", "Aerodynamic torque on the rotor [N.m]")):
            self.register_variable(Real(name, causality=Fmi2Causality.output, initial=Fmi2Initial.calculated,
                                        variability=Fmi2Variability.continuous, description=text))

    def _start_setter(self, name: str):
        def assign(value: float) -> None:  # fixed parameters: only before initialization (the export library)
            setattr(self, name, value)
            if self._rotor is None:  # before initialization: the outputs an importer may read then
                omega = float(self.omega_start_rad_s)
                self.omega_rotor_rad_s = omega
                self.torque_aero_Nm = self.torque_mast_Nm = (
                    (self.drag_profile_Nms2 + self.drag_collective_Nms2 * self.collective) * omega * abs(omega))
        return assign if name == "substeps" else ranged_setter(name, RANGES[name], assign)

    def to_xml(self, model_options: dict[str, str] | None = None) -> Any:
        """pythonfmu's model description plus min/max of every parameter and input."""
        return write_ranges(super().to_xml(model_options or {}), RANGES)

    def setup_experiment(self, start_time: float, stop_time: float | None = None,
                         tolerance: float | None = None) -> None:
        self._time = float(start_time)

    def exit_initialization_mode(self) -> None:
        settings = RotorSettings(**{name: float(getattr(self, name)) for name in PARAMETERS},
                                 substeps=int(self.substeps))
        self._check_inputs()
        self._rotor = RotorModel(settings, float(self.theta_in_rad), float(self.omega_start_rad_s),
                                 float(self.collective))
        self._write()

    def _check_inputs(self) -> None:
        for name in INPUTS:
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"input {name} = {getattr(self, name)} is not finite")
        if not 0.0 <= self.collective <= 1.0:
            raise ValueError(f"input collective = {self.collective} is out of range; allowed: [0, 1]")

    def _write(self) -> None:
        assert self._rotor is not None
        self.torque_mast_Nm = self._rotor.mast_torque
        self.omega_rotor_rad_s = self._rotor.omega
        self.torque_aero_Nm = self._rotor.aero_torque_Nm(self._rotor.omega, float(self.collective))

    def do_step(self, current_time: float, step_size: float) -> bool:
        """Advance by step_size (s); False (fmi2Discard, nothing changed) if the RK4 sub-step is too long."""
        check_communication_step(current_time, step_size, self._time)
        self._check_inputs()
        rotor = self._rotor
        assert rotor is not None  # the export library allows fmi2DoStep only after initialization
        s = rotor.s
        drag = s.drag_profile_Nms2 + s.drag_collective_Nms2 * float(self.collective)
        rate = math.sqrt(s.mast_stiffness_Nm_per_rad / s.inertia_kgm2) + 2.0 * drag * abs(rotor.omega) / s.inertia_kgm2
        sub_step = step_size / s.substeps
        if sub_step * rate > STABLE_STEP_RATE:
            needed = math.ceil(step_size * rate / STABLE_STEP_RATE)
            self.log(f"doStep refused: a communication step of {step_size:.9g} s in {s.substeps} RK4 sub-steps of "
                     f"{sub_step:.6g} s exceeds {STABLE_STEP_RATE / rate:.6g} s (1 / {rate:.6g} rad/s, the mast "
                     f"frequency plus the aerodynamic damping rate); use a shorter communication step or "
                     f"substeps >= {needed}", Fmi2Status.discard)
            return False
        rotor.step(step_size, float(self.theta_in_rad), float(self.omega_in_rad_s), float(self.collective))
        self._time = current_time + step_size
        self._write()
        return True

    def _get_fmu_state(self) -> dict[str, Any]:
        state = {name: getattr(self, name) for name in (*PARAMETERS, *INPUTS, "substeps", "omega_start_rad_s",
                                                        "torque_mast_Nm", "omega_rotor_rad_s", "torque_aero_Nm")}
        state["_time"] = self._time
        if self._rotor is not None:
            state["_rotor"] = {"theta": self._rotor.theta, "omega": self._rotor.omega,
                               "mast": self._rotor.mast_torque, "settings": dataclasses.asdict(self._rotor.s)}
        return state

    def _set_fmu_state(self, state: dict[str, Any]) -> None:
        require_keys(state, (*PARAMETERS, *INPUTS, "substeps", "omega_start_rad_s", "_time"), type(self).__name__)
        for name, value in state.items():
            if not name.startswith("_"):
                setattr(self, name, value)
        self._time = state["_time"]
        if "_rotor" in state:
            r = state["_rotor"]
            rotor = RotorModel.__new__(RotorModel)
            rotor.s = RotorSettings(**r["settings"])
            rotor.theta, rotor.omega, rotor.mast_torque = r["theta"], r["omega"], r["mast"]
            self._rotor = rotor
