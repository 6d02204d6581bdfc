"""The transmission FMU's own variables, declared once: name, causality, unit, description, and for an output the
slot of :mod:`twospeed.core.drive`'s window vector that the compiled communication step writes.

The FMI 2.0 slave (``fmu_src/TwoSpeedTransmission.py``) registers these
variables in this order (so the value references follow it), the FMI 3.0
adapter adds :data:`PAIR_ARRAYS`, the FMU driver (:mod:`twospeed.cosim.driver`)
reads the window statistics by :data:`WINDOW_STATISTICS`, and the tests read
their lists from here. The model parameters are not here: they are the fields
of :class:`twospeed.Parameters` (``Parameters.field_info()``: description, unit
and range). ``fmu_src/README.md``'s variable table is generated from the built
FMU (``twospeed fmu build --variables-table``) and checked against it by the
tests. The slave writes a description as ``text [unit]`` (:attr:`Variable.fmi_description`);
the build turns the brackets into the ``unit`` attribute.
"""

from __future__ import annotations

from dataclasses import dataclass

from . import drive as D
from .metrics import WINDOW_FIELDS

__all__ = ["FMU_PARAMETERS", "INPUTS", "OUTPUTS", "PAIR_ARRAYS", "REAL_OUTPUTS", "WINDOW_STATISTICS", "Output",
           "PairArray", "Variable", "output_names"]


@dataclass(frozen=True)
class Variable:
    """A variable of the FMU itself: a parameter of its own (start state, integration; the slave holds its start
    value and range) or an input (the range is the library's, ``Parameters.field_info()[name]``)."""

    name: str
    description: str
    unit: str
    """FMI unit string ("" for a flag or a count)."""

    @property
    def fmi_description(self) -> str:
        """The description as the slave registers it, ``text [unit]`` (the build reads the unit from it)."""
        return f"{self.description} [{self.unit}]" if self.unit else self.description


@dataclass(frozen=True)
class Output(Variable):
    """An output and where the communication step writes it."""

    kind: type
    """float (Real), bool (Boolean: the window holds 1.0/0.0) or int (Integer: a count)."""
    slot: int
    """Index in the window vector of :func:`twospeed.core.drive.communication_step` (the C_* layout)."""
    statistic: str | None = None
    """The :data:`twospeed.core.metrics.WINDOW_FIELDS` field this output carries (statistics over the last
    communication step's internal steps, merged into a point's metrics); None for the others."""


@dataclass(frozen=True)
class PairArray(Variable):
    """An FMI 3.0 array output of two elements, pair 12 then pair 34: two scalar outputs side by side."""

    elements: tuple[str, str]


_LAST_STEP = "over the last communication step"
_STEPS_OF_LAST = "Fraction of internal steps of the last communication step"

FMU_PARAMETERS: tuple[Variable, ...] = (
    Variable("omega_1_start_rad_s", "Initial speed of gear 1 (all bodies in rigid rotation)", "rad/s"),
    Variable("internal_step_s", "Internal RK4 step; 0 = docs/model.md's rule 2 pi/(n omega_m1), "
              "n = max(64, ceil(32 w_max/omega_m1)), for the current speed", "s"),
    Variable("start_static", "Start in the static equilibrium of the initial driving torque (contacts closed, "
              "clutch wound); false = all deflections zero", ""),
    Variable("max_internal_steps", "Work budget of one doStep: a step that needs more internal RK4 steps is "
              "refused with fmi2Discard before it starts", ""),
)
"""In the order the slave registers them, after the model parameters."""

INPUTS: tuple[Variable, ...] = (
    Variable("torque_drive_Nm", "Driving torque on gear 1", "N.m"),
    Variable("torque_load_Nm", "Load torque on gear 4, opposing its rotation", "N.m"),
)

OUTPUTS: tuple[Output, ...] = (
    Output("mesh_force_12_N", "Mesh force of pair 12 (damping included, may dip below 0)", "N", float, D.C_F12),
    Output("mesh_force_34_N", "Mesh force of pair 34", "N", float, D.C_F34),
    Output("dte_12_m", "Dynamic transmission error R_b1 theta_1 - R_b2 theta_2", "m", float, D.C_DTE12),
    Output("dte_34_m", "Dynamic transmission error R_b3 theta_3 - R_b4 theta_4", "m", float, D.C_DTE34),
    Output("clutch_windup_rad", "Clutch windup theta_c1 - theta_c2", "rad", float, D.C_WINDUP),
    Output("clutch_torque_Nm", "Torque transmitted by the one-way clutch", "N.m", float, D.C_TC),
    Output("clutch_engaged", "Clutch engaged (transmits torque) under the chosen law", "", bool, D.C_ENGAGED),
    Output("contact_lost_12", "Pair 12 out of contact, |mesh deflection| <= half backlash", "", bool, D.C_LOSS12),
    Output("contact_lost_34", "Pair 34 out of contact, |mesh deflection| <= half backlash", "", bool, D.C_LOSS34),
    Output("omega_1_rad_s", "Speed of gear 1", "rad/s", float, D.C_OMEGA1),
    Output("omega_4_rad_s", "Speed of gear 4", "rad/s", float, D.C_OMEGA4),
    Output("theta_1_rad", "Rotation angle of gear 1", "rad", float, D.C_THETA1),
    Output("theta_4_rad", "Rotation angle of gear 4", "rad", float, D.C_THETA4),
    Output("mesh_frequency_12_rad_s", "Mesh frequency of pair 12, z_1 omega_1", "rad/s", float,
           D.C_MESH_FREQUENCY12),
    Output("omega_rigid_rad_s", "Rigid-body speed referred to gear 1, sum(I_i r_i omega_i)/I_eff; "
           "I_eff d/dt of it = T_D - r_4 T_L exactly", "rad/s", float, D.C_OMEGA_RIGID),
    Output("mesh_force_12_max_N", f"Largest mesh force of pair 12 {_LAST_STEP}", "N", float, D.C_F12_MAX,
           "max_force12_N"),
    Output("mesh_force_12_min_N", f"Smallest mesh force of pair 12 {_LAST_STEP}", "N", float, D.C_F12_MIN,
           "min_force12_N"),
    Output("mesh_force_34_max_N", f"Largest mesh force of pair 34 {_LAST_STEP}", "N", float, D.C_F34_MAX,
           "max_force34_N"),
    Output("mesh_force_34_min_N", f"Smallest mesh force of pair 34 {_LAST_STEP}", "N", float, D.C_F34_MIN,
           "min_force34_N"),
    Output("dte_12_rms_m", f"RMS of the pair-12 DTE {_LAST_STEP}", "m", float, D.C_DTE12_RMS, "rms_dte12_m"),
    Output("dte_34_rms_m", f"RMS of the pair-34 DTE {_LAST_STEP}", "m", float, D.C_DTE34_RMS, "rms_dte34_m"),
    Output("clutch_windup_rms_rad", f"RMS of the clutch windup {_LAST_STEP}", "rad", float, D.C_WINDUP_RMS,
           "rms_windup_rad"),
    Output("dte_12_mean_m", f"Mean of the pair-12 DTE {_LAST_STEP}", "m", float, D.C_DTE12_MEAN, "mean_dte12_m"),
    Output("dte_34_mean_m", f"Mean of the pair-34 DTE {_LAST_STEP}", "m", float, D.C_DTE34_MEAN, "mean_dte34_m"),
    Output("clutch_windup_mean_rad", f"Mean of the clutch windup {_LAST_STEP}", "rad", float, D.C_WINDUP_MEAN,
           "mean_windup_rad"),
    Output("contact_loss_fraction_12", f"{_STEPS_OF_LAST} with pair 12 out of contact", "1", float,
           D.C_LOSS_FRACTION12, "contact_loss12"),
    Output("contact_loss_fraction_34", f"{_STEPS_OF_LAST} with pair 34 out of contact", "1", float,
           D.C_LOSS_FRACTION34, "contact_loss34"),
    Output("overrun_fraction", f"{_STEPS_OF_LAST} with the clutch overrunning", "1", float, D.C_OVERRUN_FRACTION,
           "overrun"),
    Output("internal_steps", "Number of internal RK4 steps in the last communication step", "", int, D.C_STEPS),
    Output("internal_step_size_s", "Internal RK4 step size used in the last communication step", "s", float,
           D.C_STEP_SIZE),
    Output("back_contact_fraction_12", f"{_STEPS_OF_LAST} with pair 12 in back-flank contact, mesh deflection "
           "< -half backlash", "1", float, D.C_BACK_FRACTION12, "back_contact12"),
    Output("back_contact_fraction_34", f"{_STEPS_OF_LAST} with pair 34 in back-flank contact, mesh deflection "
           "< -half backlash", "1", float, D.C_BACK_FRACTION34, "back_contact34"),
)
"""In the order the slave registers them (after the inputs): its value references follow this order."""

PAIR_ARRAYS: tuple[PairArray, ...] = (
    PairArray("mesh_force_max_N", f"Largest mesh force of pairs 12 and 34 {_LAST_STEP}", "N",
              ("mesh_force_12_max_N", "mesh_force_34_max_N")),
    PairArray("mesh_force_min_N", f"Smallest mesh force of pairs 12 and 34 {_LAST_STEP}", "N",
              ("mesh_force_12_min_N", "mesh_force_34_min_N")),
    PairArray("dte_rms_m", f"RMS of the DTE of pairs 12 and 34 {_LAST_STEP}", "m", ("dte_12_rms_m", "dte_34_rms_m")),
    PairArray("dte_mean_m", f"Mean of the DTE of pairs 12 and 34 {_LAST_STEP}", "m",
              ("dte_12_mean_m", "dte_34_mean_m")),
    PairArray("contact_loss_fraction", f"{_STEPS_OF_LAST} with pair 12 / pair 34 out of contact", "1",
              ("contact_loss_fraction_12", "contact_loss_fraction_34")),
    PairArray("back_contact_fraction", f"{_STEPS_OF_LAST} with pair 12 / pair 34 in back-flank contact", "1",
              ("back_contact_fraction_12", "back_contact_fraction_34")),
)
"""The FMI 3.0 FMU's array outputs (after its scalars)."""

#: The Real outputs in window order: they are the head of the window, ``window[:len(REAL_OUTPUTS)]``.
REAL_OUTPUTS: tuple[Output, ...] = tuple(sorted((o for o in OUTPUTS if o.kind is float), key=lambda o: o.slot))

#: Output name -> the metrics window field it carries (twospeed.core.metrics.merge_window).
WINDOW_STATISTICS: dict[str, str] = {o.name: o.statistic for o in OUTPUTS if o.statistic is not None}

_OUTPUT_NAMES = frozenset(o.name for o in OUTPUTS)


def output_names(*names: str) -> tuple[str, ...]:
    """names, checked to be declared outputs (ValueError naming the unknown ones and the allowed names)."""
    unknown = [n for n in names if n not in _OUTPUT_NAMES]
    if unknown:
        raise ValueError(f"not an output of the transmission FMU: {', '.join(unknown)}; "
                         f"allowed: {', '.join(o.name for o in OUTPUTS)}")
    return names


def _check_layout() -> None:
    """Every window slot written by exactly one output, the Real ones first; each window field carried once;
    the pair arrays made of declared outputs of one unit."""
    if sorted(o.slot for o in OUTPUTS) != list(range(D.C_SIZE)):
        raise AssertionError("the outputs do not cover drive's window slots one to one")
    if [o.slot for o in REAL_OUTPUTS] != list(range(D.C_ENGAGED)):
        raise AssertionError("the Real outputs are not the head of drive's window")
    if sorted(WINDOW_STATISTICS.values()) != sorted(WINDOW_FIELDS):
        raise AssertionError("the window statistics are not metrics.WINDOW_FIELDS one to one")
    units = {o.name: o.unit for o in OUTPUTS}
    for array in PAIR_ARRAYS:
        if {units[e] for e in output_names(*array.elements)} != {array.unit}:
            raise AssertionError(f"{array.name}: its elements have another unit")


_check_layout()
