"""Parameter set of the transmission: primary inputs, validation, derived values, TOML.

:class:`Parameters` holds only primary inputs in SI units (the standard set of
docs/model.md as defaults); each field carries its description, unit and
allowed range (:class:`ParameterInfo`, read by the validation, the command
line and the FMU). Everything else - radii, contact ratios, inertias, ISO 6336
stiffness, damping coefficients, omega_n, static forces - is computed by
:func:`derive` into a :class:`Derived` object and never typed in.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from functools import cached_property
from pathlib import Path
from types import MappingProxyType
from typing import Any, Literal, get_args

import numpy as np

__all__ = [
    "ClutchLaw",
    "ClutchLawInfo",
    "CLUTCH_LAW",
    "CLUTCH_LAW_REGISTRY",
    "CLUTCH_LAWS",
    "ENGAGEMENT_RULES",
    "Parameters",
    "Derived",
    "FIELD_NAMES",
    "PARAMETER_INFO",
    "ParameterInfo",
    "derive",
    "load_toml",
    "save_toml",
    "undercut_limit_teeth",
]

EngagementRule = Literal["windup", "windup_rate", "always"]
"""When a clutch law transmits torque: windup d > 0, windup rate d' > 0, or always (two-way)."""
#: The engagement rules in the order of their codes in the packed vector (model.equations.P_ENGAGEMENT).
ENGAGEMENT_RULES: tuple[str, ...] = get_args(EngagementRule)


@dataclass(frozen=True)
class ClutchLawInfo:
    """One clutch law of :data:`CLUTCH_LAW_REGISTRY`: what it means and the rules the kernels apply for it."""

    name: str
    description: str
    """What a user chooses it for (the parameter's description lists these)."""
    engaged_when: EngagementRule
    ratchet: bool = False
    """While the clutch overruns, the spring's zero follows the windup down (the sprags slip), so it re-engages
    at the first speed reversal; a torque-driven feature (the FMU)."""
    constant_speed: bool = True
    """Whether the constant-speed sweeps accept it (the ratchet needs the rigid-body speed to follow the torques)."""


#: The clutch laws, each declared once: a new law is one entry here (its rules) and its test; the parameter's
#: choices and description, the packed vector, the kernels' engagement test and ratchet, the oracle and the
#: sweeps' check read it.
CLUTCH_LAW_REGISTRY: tuple[ClutchLawInfo, ...] = (
    ClutchLawInfo("displacement", "engaged while windup > 0; the default, docs/model.md", "windup"),
    ClutchLawInfo("velocity", "engaged while the windup rate > 0, the seed paper's printed reading", "windup_rate"),
    ClutchLawInfo("locked", "two-way, no overrunning; for linear checks", "always"),
    ClutchLawInfo("sprag", "displacement with a ratchet: re-engages at the first speed reversal after an overrun; "
                  "torque-driven runs, the FMU", "windup", ratchet=True, constant_speed=False),
)
CLUTCH_LAWS: tuple[str, ...] = tuple(law.name for law in CLUTCH_LAW_REGISTRY)
#: Each law's entry by name.
CLUTCH_LAW: Mapping[str, ClutchLawInfo] = MappingProxyType({law.name: law for law in CLUTCH_LAW_REGISTRY})
ClutchLaw = str
"""A name of :data:`CLUTCH_LAWS` (checked when a :class:`Parameters` is made)."""

N_HARMONICS = 5


def undercut_limit_teeth(pressure_angle_deg: float, addendum_coef: float = 1.0) -> float:
    """Smallest tooth count without undercut for a rack-generated involute, 2 h_a* / sin^2(alpha)."""
    return 2.0 * addendum_coef / math.sin(math.radians(pressure_angle_deg)) ** 2


@dataclass(frozen=True)
class ParameterInfo:
    """Meaning, unit and allowed values of one primary input.

    The single source for validation, the command line and the FMU's variable
    descriptions and min/max. Numeric ranges are closed intervals
    ``[minimum, maximum]`` chosen to cover real gearboxes (and the studies of
    docs/model.md), so an FMI importer can write them as ``min``/``max``;
    cross-field checks (undercut, contact ratio) come on top.
    """

    name: str
    description: str
    """One line for a user, with the symbol of docs/model.md where there is one."""
    unit: str
    """FMI/Modelica unit string (``"m"``, ``"N.m/rad"``, ``"1"`` = dimensionless); ``""`` for counts and choices."""
    kind: type
    """``float``, ``int`` (tooth counts) or ``str`` (choices)."""
    minimum: float | None = None
    maximum: float | None = None
    choices: tuple[str, ...] = ()
    optional: bool = False
    """``None`` is allowed; the description says what it means."""

    def range_text(self) -> str:
        """The allowed values as the error messages print them, e.g. ``>= 0.0002 and <= 0.05 m``."""
        if self.choices:
            return ", ".join(self.choices)
        unit = f" {self.unit}" if self.unit not in ("", "1") else ""
        text = f">= {_number(self.minimum)} and <= {_number(self.maximum)}{unit}"
        return f"{text}, or None" if self.optional else text

    def check(self, value: Any) -> None:
        """Raise ValueError naming the field, the value and the allowed values unless ``value`` is allowed."""
        name = self.name
        if self.choices:
            if value not in self.choices:
                raise ValueError(f"{name} = {value!r} is not allowed; allowed: {self.range_text()}")
            return
        if value is None and self.optional:
            return
        if self.kind is int:
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
                raise ValueError(f"{name} = {value!r} must be an integer tooth count")
        elif isinstance(value, bool) or not isinstance(value, (int, float, np.floating, np.integer)):
            raise ValueError(f"{name} = {value!r} must be a real number")
        if not math.isfinite(value):
            raise ValueError(f"{name} = {value} must be finite")
        if not self.minimum <= value <= self.maximum:  # type: ignore[operator]
            raise ValueError(f"{name} = {value} is out of range; allowed: {self.range_text()}")


def _number(x: float | None) -> str:
    """A range bound as printed: up to 10 digits, large magnitudes in exponent form (1e+08)."""
    return f"{x:.6g}" if abs(x) >= 1e5 else f"{x:.10g}"  # type: ignore[arg-type]


_INFO = "twospeed.info"
"""Key of the :class:`ParameterInfo` in each field's metadata."""


def _real(default: float | None, description: str, unit: str, minimum: float, maximum: float, *,
          optional: bool = False) -> Any:
    info = ParameterInfo("", description, unit, float, minimum, maximum, optional=optional)
    return field(default=default, metadata={_INFO: info})


def _teeth(default: int, description: str) -> Any:
    info = ParameterInfo("", description, "", int, TEETH_MIN, TEETH_MAX)
    return field(default=default, metadata={_INFO: info})


TEETH_MIN, TEETH_MAX = 6, 400
"""Tooth counts a spur gear can have (the undercut check comes on top)."""
RATIO_MAX = 1.0
"""Upper bound of every damping ratio: critical damping."""
PHASE_LIMIT_RAD = 2.0 * math.pi
TORQUE_LIMIT_Nm = 1e7
"""Largest torque magnitude accepted (the largest marine gearboxes transmit a few MN m)."""


@dataclass(frozen=True)
class Parameters:
    """Primary inputs of the model in SI units; defaults are the standard set of docs/model.md.

    Each field's meaning, unit and allowed range are in :meth:`field_info`.
    """

    # gear geometry
    module_m: float = _real(5e-3, "Gear module m, all gears", "m", 2e-4, 0.05)
    teeth_1: int = _teeth(65, "Number of teeth z_1 of gear 1 (driving pinion)")
    teeth_2: int = _teeth(80, "Number of teeth z_2 of gear 2")
    teeth_3: int = _teeth(95, "Number of teeth z_3 of gear 3")
    teeth_4: int = _teeth(110, "Number of teeth z_4 of gear 4 (output)")
    pressure_angle_deg: float = _real(20.0, "Pressure angle alpha of the standard full-depth teeth", "deg",
                                      14.5, 35.0)
    addendum_coef: float = _real(1.0, "Addendum coefficient h_a* (addendum = h_a* m, no profile shift)", "1",
                                 0.25, 2.0)
    face_width_m: float = _real(0.030, "Face width, all gears", "m", 1e-3, 0.5)
    density_kg_m3: float = _real(7850.0, "Density rho of the gear disks", "kg/m3", 1000.0, 20000.0)
    # mesh stiffness and damping
    stiffness_factor: float = _real(0.8, "Mesh stiffness factor: c' = factor * c'_th of ISO 6336-1 method B", "1",
                                    0.05, 2.0)
    stiffness_variation: float = _real(1.0, "Scale of the mesh-stiffness harmonics, 0 = constant mean stiffness",
                                       "1", 0.0, 1.0)
    mesh_damping_ratio: float = _real(0.05, "Mesh damping ratio zeta, both meshes", "1", 0.0, RATIO_MAX)
    backlash_half_1_m: float = _real(50e-6, "Half backlash b_1 of pair 12", "m", 0.0, 2e-3)
    backlash_half_2_m: float = _real(50e-6, "Half backlash b_2 of pair 34", "m", 0.0, 2e-3)
    ste_amplitude_1_m: float = _real(5e-6, "Static transmission error amplitude e_a1 of pair 12", "m", 0.0, 2e-4)
    ste_phase_1_rad: float = _real(0.0, "Static transmission error phase phi_e1 of pair 12", "rad",
                                   -PHASE_LIMIT_RAD, PHASE_LIMIT_RAD)
    ste_amplitude_2_m: float = _real(5e-6, "Static transmission error amplitude e_a2 of pair 34", "m", 0.0, 2e-4)
    ste_phase_2_rad: float = _real(0.0, "Static transmission error phase phi_e2 of pair 34", "rad",
                                   -PHASE_LIMIT_RAD, PHASE_LIMIT_RAD)
    # one-way clutch
    clutch_inertia_1_kgm2: float = _real(0.02, "Inertia I_c1 of the clutch input side c1", "kg.m2", 1e-4, 10.0)
    clutch_inertia_2_kgm2: float = _real(0.02, "Inertia I_c2 of the clutch output side c2", "kg.m2", 1e-4, 10.0)
    clutch_stiffness_Nm_per_rad: float = _real(2.0e5, "Clutch torsional stiffness K_c", "N.m/rad", 1e3, 1e8)
    clutch_damping_ratio: float = _real(0.026, "Clutch damping ratio z_c", "1", 0.0, RATIO_MAX)
    clutch_law: ClutchLaw = field(default="displacement", metadata={_INFO: ParameterInfo(
        "", "One-way clutch law: " + "; ".join(f"{law.name} ({law.description})" for law in CLUTCH_LAW_REGISTRY),
        "", str, choices=CLUTCH_LAWS)})
    clutch_exponent_a: float = _real(1.0, "Clutch spring exponent a in K_c d^a", "1", 0.5, 3.0)
    clutch_exponent_b: float = _real(1.0, "Clutch damper exponent b in C_c |d'|^b", "1", 0.5, 3.0)
    clutch_exponent_c: float = _real(0.0, "Clutch damper windup exponent c in d^c", "1", 0.0, 3.0)
    # shafts (solid, torsion)
    shaft_diameter_1_m: float = _real(0.060, "Diameter of shaft 1 (gear 2 to clutch)", "m", 5e-3, 0.5)
    shaft_length_1_m: float = _real(0.150, "Length of shaft 1", "m", 0.01, 5.0)
    shaft_diameter_2_m: float = _real(0.060, "Diameter of shaft 2 (clutch to gear 3)", "m", 5e-3, 0.5)
    shaft_length_2_m: float = _real(0.150, "Length of shaft 2", "m", 0.01, 5.0)
    shear_modulus_Pa: float = _real(79.3e9, "Shear modulus G of the shafts", "Pa", 1e9, 3e11)
    shaft_damping_ratio: float = _real(0.026, "Shaft damping ratio, both shafts", "1", 0.0, RATIO_MAX)
    # loads
    torque_drive_Nm: float = _real(1000.0, "Driving torque T_D on gear 1", "N.m", -TORQUE_LIMIT_Nm, TORQUE_LIMIT_Nm)
    torque_load_Nm: float | None = _real(
        None, "Load torque T_L on gear 4, opposing its rotation; None = balanced and lossless, T_D (z2/z1)(z4/z3)",
        "N.m", -TORQUE_LIMIT_Nm, TORQUE_LIMIT_Nm, optional=True)

    def __post_init__(self) -> None:
        _validate(self)

    @classmethod
    def field_info(cls) -> Mapping[str, ParameterInfo]:
        """Description, unit and allowed range of every primary input, by field name (read-only)."""
        return PARAMETER_INFO

    def replace(self, **changes: Any) -> Parameters:
        """A copy with some fields changed (validated), e.g. ``p.replace(module_m=3e-3)``."""
        _check_known(changes, "Parameters.replace")
        return dataclasses.replace(self, **changes)

    def scaled(self, **factors: float) -> Parameters:
        """A copy with numeric fields multiplied, e.g. ``p.scaled(clutch_stiffness_Nm_per_rad=5)``."""
        _check_known(factors, "Parameters.scaled")
        return self.replace(**{k: getattr(self, k) * v for k, v in factors.items()})

    def to_dict(self) -> dict[str, Any]:
        """All primary inputs as a plain dict (None kept)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @cached_property
    def derived(self) -> Derived:
        """The derived quantities (computed once per object)."""
        return derive(self)


FIELD_NAMES: tuple[str, ...] = tuple(f.name for f in fields(Parameters))

PARAMETER_INFO: Mapping[str, ParameterInfo] = MappingProxyType(
    {f.name: dataclasses.replace(f.metadata[_INFO], name=f.name) for f in fields(Parameters)}
)
"""Description, unit and allowed range of every primary input, by field name (read-only)."""


def _check_known(keys: dict[str, Any], where: str) -> None:
    unknown = sorted(set(keys) - set(FIELD_NAMES))
    if unknown:
        raise ValueError(f"{where}: unknown parameter(s) {unknown}; allowed: {', '.join(FIELD_NAMES)}")


def _validate(p: Parameters) -> None:
    """Each field against its declared range, then the geometric cross-checks (undercut, contact ratio)."""
    for name, info in PARAMETER_INFO.items():
        info.check(getattr(p, name))
    z_min = undercut_limit_teeth(p.pressure_angle_deg, p.addendum_coef)
    for i in range(1, 5):
        z = getattr(p, f"teeth_{i}")
        if z < z_min:
            raise ValueError(
                f"teeth_{i} = {z} is below the undercut limit; allowed: >= {z_min:.2f} "
                f"(2 h_a*/sin^2 alpha at {p.pressure_angle_deg} deg)"
            )
    for pair, (za, zb) in enumerate(((p.teeth_1, p.teeth_2), (p.teeth_3, p.teeth_4)), start=1):
        eps = contact_ratio(p.module_m, za, zb, p.pressure_angle_deg, p.addendum_coef)
        if not 1.0 <= eps < 2.0:
            raise ValueError(
                f"contact ratio of pair {pair} = {eps:.4f} (from teeth {za}/{zb}, "
                f"pressure_angle_deg = {p.pressure_angle_deg}, addendum_coef = {p.addendum_coef}) "
                "is out of range; allowed: [1, 2) for the single/double contact wave"
            )


def contact_ratio(module_m: float, za: int, zb: int, pressure_angle_deg: float, addendum_coef: float) -> float:
    """Transverse contact ratio of an external spur pair from involute geometry (no profile shift)."""
    alpha = math.radians(pressure_angle_deg)
    ra = 0.5 * module_m * za
    rb = 0.5 * module_m * zb
    ha = addendum_coef * module_m
    path = (
        math.sqrt((ra + ha) ** 2 - (ra * math.cos(alpha)) ** 2)
        + math.sqrt((rb + ha) ** 2 - (rb * math.cos(alpha)) ** 2)
        - (ra + rb) * math.sin(alpha)
    )
    return path / (math.pi * module_m * math.cos(alpha))


def single_pair_stiffness_N_per_m(za: int, zb: int, face_width_m: float, factor: float) -> float:
    """ISO 6336-1 method B single-pair stiffness k_tp = c' b (x = 0), in N/m."""
    q_prime = 0.04723 + 0.15551 / za + 0.25791 / zb  # mm um / N
    c_prime = factor / q_prime  # N / (mm um)
    return c_prime * (face_width_m * 1e3) * 1e6  # N/um -> N/m


def stiffness_harmonics(eps: float) -> tuple[np.ndarray, np.ndarray]:
    """Amplitudes A_i and phases phi_i (rad) of the 5-harmonic rectangular-wave series, i = 1..5."""
    i = np.arange(1, N_HARMONICS + 1, dtype=float)
    arg = 2.0 * np.pi * i * (eps - 1.0)
    amp = np.sqrt(2.0 - 2.0 * np.cos(arg)) / (np.pi * i)
    phase = np.arctan2(1.0 - np.cos(arg), np.sin(arg))
    return amp, phase


def _disk_inertia(density: float, width: float, radius: float) -> float:
    return 0.5 * density * math.pi * width * radius**4


def _series(a: float, b: float) -> float:
    return a * b / (a + b)


@dataclass(frozen=True)
class Derived:
    """Quantities computed from :class:`Parameters` (SI units); index 0/1 = pair 12/34 or shaft 1/2."""

    pitch_radius_m: tuple[float, float, float, float]
    base_radius_m: tuple[float, float, float, float]
    addendum_radius_m: tuple[float, float, float, float]
    contact_ratio: tuple[float, float]
    inertia_kgm2: tuple[float, float, float, float, float, float]
    """Gear 1, gear 2, clutch c1, clutch c2, gear 3, gear 4."""
    equivalent_mass_kg: tuple[float, float]
    single_pair_stiffness_N_per_m: tuple[float, float]
    mean_stiffness_N_per_m: tuple[float, float]
    mesh_damping_Ns_per_m: tuple[float, float]
    shaft_stiffness_Nm_per_rad: tuple[float, float]
    shaft_damping_Nms_per_rad: tuple[float, float]
    clutch_damping_Nms_per_rad: float
    harmonic_amplitude: tuple[tuple[float, ...], tuple[float, ...]]
    harmonic_phase_rad: tuple[tuple[float, ...], tuple[float, ...]]
    omega_n_rad_s: float
    """sqrt(k_01 / M_1): pair 12's mean stiffness over its equivalent mass."""
    mesh_ratio_34_12: float
    """omega_m2 / omega_m1 = z_3 / z_2 at constant speed."""
    overall_ratio: float
    """Speed ratio gear 1 / gear 4, (z_2/z_1)(z_4/z_3)."""
    torque_load_Nm: float
    clutch_torque_static_Nm: float
    static_force_N: tuple[float, float]
    """Nominal transmitted forces T_D/R_b1 and T_D (z_2/z_1)/R_b3."""
    mesh_deflection_bound_m: tuple[float, float]
    """Blow-up bound on |mesh deflection|: the tooth depth 2.25 m (beyond it the model is void)."""

    def table(self) -> list[tuple[str, str, str]]:
        """Rows (name, value, unit) for printing."""
        rows: list[tuple[str, str, str]] = []

        def add(name: str, value: Any, unit: str) -> None:
            if isinstance(value, tuple):
                text = ", ".join(f"{v:.6g}" if isinstance(v, float) else str(v) for v in value)
            else:
                text = f"{value:.6g}"
            rows.append((name, text, unit))

        add("pitch radius r_p 1..4", self.pitch_radius_m, "m")
        add("base radius R_b 1..4", self.base_radius_m, "m")
        add("addendum radius r_a 1..4", self.addendum_radius_m, "m")
        add("contact ratio eps 12, 34", self.contact_ratio, "-")
        add("inertia I_1, I_2, I_c1, I_c2, I_3, I_4", self.inertia_kgm2, "kg m^2")
        add("equivalent mass M 12, 34", self.equivalent_mass_kg, "kg")
        add("single-pair stiffness k_tp 12, 34", self.single_pair_stiffness_N_per_m, "N/m")
        add("mean stiffness k_0 12, 34", self.mean_stiffness_N_per_m, "N/m")
        add("mesh damping c 12, 34", self.mesh_damping_Ns_per_m, "N s/m")
        add("shaft stiffness k_a 1, 2", self.shaft_stiffness_Nm_per_rad, "N m/rad")
        add("shaft damping c_a 1, 2", self.shaft_damping_Nms_per_rad, "N m s/rad")
        add("clutch damping C_c", self.clutch_damping_Nms_per_rad, "N m s/rad")
        add("omega_n", self.omega_n_rad_s, "rad/s")
        add("mesh frequency ratio z3/z2", self.mesh_ratio_34_12, "-")
        add("overall speed ratio", self.overall_ratio, "-")
        add("load torque T_L", self.torque_load_Nm, "N m")
        add("static clutch torque", self.clutch_torque_static_Nm, "N m")
        add("static mesh force 12, 34", self.static_force_N, "N")
        return rows


def derive(p: Parameters) -> Derived:
    """Compute every derived quantity of docs/model.md from the primary inputs."""
    z = (p.teeth_1, p.teeth_2, p.teeth_3, p.teeth_4)
    alpha = math.radians(p.pressure_angle_deg)
    rp = tuple(0.5 * p.module_m * zi for zi in z)
    rb = tuple(r * math.cos(alpha) for r in rp)
    ra = tuple(r + p.addendum_coef * p.module_m for r in rp)
    eps = (
        contact_ratio(p.module_m, z[0], z[1], p.pressure_angle_deg, p.addendum_coef),
        contact_ratio(p.module_m, z[2], z[3], p.pressure_angle_deg, p.addendum_coef),
    )
    ig = tuple(_disk_inertia(p.density_kg_m3, p.face_width_m, r) for r in rp)
    inertia = (ig[0], ig[1], p.clutch_inertia_1_kgm2, p.clutch_inertia_2_kgm2, ig[2], ig[3])
    mass = tuple(ig[i] / rb[i] ** 2 for i in range(4))
    m_eq = (_series(mass[0], mass[1]), _series(mass[2], mass[3]))
    ktp = (
        single_pair_stiffness_N_per_m(z[0], z[1], p.face_width_m, p.stiffness_factor),
        single_pair_stiffness_N_per_m(z[2], z[3], p.face_width_m, p.stiffness_factor),
    )
    k0 = (eps[0] * ktp[0], eps[1] * ktp[1])
    c_mesh = tuple(2.0 * p.mesh_damping_ratio * math.sqrt(k0[i] * m_eq[i]) for i in range(2))
    k_shaft = tuple(
        p.shear_modulus_Pa * math.pi * d**4 / (32.0 * length)
        for d, length in ((p.shaft_diameter_1_m, p.shaft_length_1_m), (p.shaft_diameter_2_m, p.shaft_length_2_m))
    )
    i_eq_shaft = (_series(inertia[1], inertia[2]), _series(inertia[3], inertia[4]))
    c_shaft = tuple(2.0 * p.shaft_damping_ratio * math.sqrt(k_shaft[i] * i_eq_shaft[i]) for i in range(2))
    i_c = _series(p.clutch_inertia_1_kgm2, p.clutch_inertia_2_kgm2)
    c_clutch = 2.0 * p.clutch_damping_ratio * math.sqrt(p.clutch_stiffness_Nm_per_rad * i_c)
    harm = [stiffness_harmonics(e) for e in eps]
    overall = (z[1] / z[0]) * (z[3] / z[2])
    t_load = p.torque_drive_Nm * overall if p.torque_load_Nm is None else float(p.torque_load_Nm)
    t_clutch = p.torque_drive_Nm * z[1] / z[0]
    return Derived(
        pitch_radius_m=rp,  # type: ignore[arg-type]
        base_radius_m=rb,  # type: ignore[arg-type]
        addendum_radius_m=ra,  # type: ignore[arg-type]
        contact_ratio=eps,
        inertia_kgm2=inertia,
        equivalent_mass_kg=m_eq,
        single_pair_stiffness_N_per_m=ktp,
        mean_stiffness_N_per_m=k0,
        mesh_damping_Ns_per_m=c_mesh,  # type: ignore[arg-type]
        shaft_stiffness_Nm_per_rad=k_shaft,  # type: ignore[arg-type]
        shaft_damping_Nms_per_rad=c_shaft,  # type: ignore[arg-type]
        clutch_damping_Nms_per_rad=c_clutch,
        harmonic_amplitude=tuple(tuple(float(a) for a in h[0]) for h in harm),  # type: ignore[arg-type]
        harmonic_phase_rad=tuple(tuple(float(a) for a in h[1]) for h in harm),  # type: ignore[arg-type]
        omega_n_rad_s=math.sqrt(k0[0] / m_eq[0]),
        mesh_ratio_34_12=z[2] / z[1],
        overall_ratio=overall,
        torque_load_Nm=t_load,
        clutch_torque_static_Nm=t_clutch,
        static_force_N=(p.torque_drive_Nm / rb[0], t_clutch / rb[2]),
        mesh_deflection_bound_m=(2.25 * p.module_m, 2.25 * p.module_m),
    )


def save_toml(p: Parameters, path: str | Path) -> None:
    """Write the primary inputs as a flat TOML table ``[parameters]`` (None values omitted)."""
    import tomli_w

    data = {k: v for k, v in p.to_dict().items() if v is not None}
    Path(path).write_text(tomli_w.dumps({"parameters": data}))


def load_toml(path: str | Path) -> Parameters:
    """Read a parameter set written by :func:`save_toml`; unknown keys raise ValueError naming them."""
    path = Path(path)
    data = tomllib.loads(path.read_text())
    extra = sorted(set(data) - {"parameters"})
    if extra:
        raise ValueError(f"{path}: unknown table(s) or key(s) {extra}; allowed: [parameters]")
    table = data.get("parameters", {})
    unknown = sorted(set(table) - set(FIELD_NAMES))
    if unknown:
        raise ValueError(f"{path}: unknown key(s) {unknown} in [parameters]; allowed: {', '.join(FIELD_NAMES)}")
    try:
        return Parameters(**table)
    except ValueError as exc:
        raise ValueError(f"{path}: {exc}") from None


def parameter_field(name: str) -> dataclasses.Field[Any]:
    """The dataclass field of a primary input, for CLI/study type coercion."""
    for f in fields(Parameters):
        if f.name == name:
            return f
    raise ValueError(f"unknown parameter {name!r}; allowed: {', '.join(FIELD_NAMES)}")

