"""Parameters: derived values from geometry, validation against the declared ranges, TOML round trip."""

from __future__ import annotations

import math
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from twospeed import Parameters, load_toml, save_toml
from twospeed.model.parameters import CLUTCH_LAWS, FIELD_NAMES, PARAMETER_INFO, TEETH_MAX, undercut_limit_teeth


def test_contact_ratios_from_involute_geometry(standard):
    eps12, eps34 = standard.derived.contact_ratio
    assert eps12 == pytest.approx(1.8113, abs=1e-4)
    assert eps34 == pytest.approx(1.8547, abs=1e-4)


def test_derived_values_follow_the_formulas(standard):
    d = standard.derived
    rp1 = 0.5 * 5e-3 * 65
    assert d.base_radius_m[0] == pytest.approx(rp1 * math.cos(math.radians(20.0)), rel=1e-14)
    assert d.inertia_kgm2[0] == pytest.approx(0.5 * 7850 * math.pi * 0.03 * rp1**4, rel=1e-14)
    q = 0.04723 + 0.15551 / 65 + 0.25791 / 80
    assert d.single_pair_stiffness_N_per_m[0] == pytest.approx(0.8 / q * 30 * 1e6, rel=1e-14)
    assert d.mean_stiffness_N_per_m[0] == pytest.approx(d.contact_ratio[0] * d.single_pair_stiffness_N_per_m[0])
    assert d.omega_n_rad_s == pytest.approx(1.11e4, rel=0.01)
    assert d.torque_load_Nm == pytest.approx(1000.0 * (80 / 65) * (110 / 95), rel=1e-14)
    assert d.static_force_N[1] == pytest.approx(1000.0 * 80 / 65 / d.base_radius_m[2], rel=1e-14)
    names = [row[0] for row in d.table()]
    assert "omega_n" in names and len(names) >= 15


def test_replace_and_scaled_make_validated_copies(standard):
    assert standard.replace(module_m=3e-3).module_m == 3e-3
    assert standard.scaled(clutch_stiffness_Nm_per_rad=5).clutch_stiffness_Nm_per_rad == pytest.approx(1e6)
    assert standard.module_m == 5e-3
    with pytest.raises(ValueError, match="unknown parameter"):
        standard.replace(modul_m=3e-3)
    with pytest.raises(ValueError, match="clutch_stiffness_Nm_per_rad = -"):
        standard.scaled(clutch_stiffness_Nm_per_rad=-1)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"module_m": 0.0}, r"module_m = 0.0 is out of range; allowed: >= 0.0002 and <= 0.05 m"),
        ({"module_m": -1e-3}, r"module_m = -0.001 is out of range"),
        ({"face_width_m": 0.0}, r"face_width_m = 0.0 is out of range; allowed: >= 0.001 and <= 0.5 m"),
        ({"clutch_inertia_1_kgm2": 0.0}, r"clutch_inertia_1_kgm2 = 0.0 is out of range"),
        ({"density_kg_m3": -1.0}, r"density_kg_m3 = -1.0 is out of range"),
        ({"clutch_stiffness_Nm_per_rad": 0.0}, r"clutch_stiffness_Nm_per_rad = 0.0 is out of range"),
        ({"shear_modulus_Pa": 0.0}, r"shear_modulus_Pa = 0.0 is out of range"),
        ({"stiffness_factor": 0.0}, r"stiffness_factor = 0.0 is out of range"),
        ({"mesh_damping_ratio": -0.01}, r"mesh_damping_ratio = -0.01 is out of range; allowed: >= 0"),
        ({"clutch_damping_ratio": -0.01}, r"clutch_damping_ratio = -0.01 is out of range"),
        ({"shaft_damping_ratio": -0.01}, r"shaft_damping_ratio = -0.01 is out of range"),
        ({"backlash_half_1_m": -1e-6}, r"backlash_half_1_m = -1e-06 is out of range; allowed: >= 0"),
        ({"ste_amplitude_2_m": -1e-6}, r"ste_amplitude_2_m = -1e-06 is out of range"),
        ({"module_m": math.nan}, r"module_m = nan must be finite"),
        ({"torque_drive_Nm": math.inf}, r"torque_drive_Nm = inf must be finite"),
        ({"torque_load_Nm": -math.inf}, r"torque_load_Nm = -inf must be finite"),
        ({"teeth_1": 12}, r"teeth_1 = 12 is below the undercut limit; allowed: >= 17.10"),
        ({"teeth_2": 65.5}, r"teeth_2 = 65.5 must be an integer"),
        ({"addendum_coef": 0.4}, r"contact ratio of pair 1 = 0\.\d+ .* allowed: \[1, 2\)"),
        ({"addendum_coef": 1.6, "pressure_angle_deg": 14.5}, r"contact ratio of pair 1 = 3\.\d+ .* allowed: \[1, 2\)"),
        ({"clutch_law": "roller"}, r"clutch_law = 'roller' is not allowed; allowed: displacement, velocity, locked"),
        ({"stiffness_variation": 1.5}, r"stiffness_variation = 1.5 is out of range; allowed: >= 0 and <= 1$"),
        ({"pressure_angle_deg": 50.0}, r"pressure_angle_deg = 50.0 is out of range"),
        ({"clutch_exponent_a": 0.0}, r"clutch_exponent_a = 0.0 is out of range"),
    ],
)
def test_bad_input_names_parameter_value_and_range(change, message):
    with pytest.raises(ValueError, match=message):
        Parameters(**change)


def test_undercut_limit_for_20_degrees():
    assert undercut_limit_teeth(20.0) == pytest.approx(17.097, abs=1e-3)
    Parameters(teeth_1=18, teeth_2=22)  # just above the limit: accepted


def test_toml_round_trip(tmp_path, standard):
    p = standard.replace(module_m=3e-3, clutch_law="velocity", torque_load_Nm=1400.0, teeth_2=81)
    path = tmp_path / "set.toml"
    save_toml(p, path)
    assert load_toml(path) == p
    save_toml(standard, path)
    assert load_toml(path) == standard  # None (balanced load) survives as an omitted key


def test_toml_rejects_unknown_keys_and_bad_values(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text("[parameters]\nmodule_m = 0.005\nclutch_stifness = 1.0\n")
    with pytest.raises(ValueError, match=r"bad.toml: unknown key\(s\) \['clutch_stifness'\]"):
        load_toml(path)
    path.write_text("[parameter]\nmodule_m = 0.005\n")
    with pytest.raises(ValueError, match=r"unknown table"):
        load_toml(path)
    path.write_text("[parameters]\nface_width_m = -0.01\n")
    with pytest.raises(ValueError, match=r"bad.toml: face_width_m = -0.01 is out of range"):
        load_toml(path)


def test_every_field_has_a_unit_or_is_dimensionless():
    units = ("_m", "_deg", "_rad", "_kgm2", "_kg_m3", "_Pa", "_Nm", "_Nm_per_rad", "ratio", "coef", "factor",
             "variation", "law", "exponent", "teeth")
    for name in FIELD_NAMES:
        assert any(u in name for u in units), name


# ---- properties of the declared ranges (hypothesis) ----

#: Fields that enter the geometric cross-checks (undercut, contact ratio): inside their own range a value may
#: still be refused by those checks, never by the range check.
COUPLED = {"teeth_1", "teeth_2", "teeth_3", "teeth_4", "pressure_angle_deg", "addendum_coef"}
NUMERIC = [name for name, info in PARAMETER_INFO.items() if not info.choices]
#: The suite stays deterministic: fixed example sequence, no example database on disk.
DETERMINISTIC = settings(derandomize=True, database=None, deadline=None)


def _inside(info):
    if info.kind is int:
        return st.integers(int(info.minimum), int(info.maximum))
    return st.floats(info.minimum, info.maximum, allow_nan=False)


def _outside(info):
    """Finite values beyond either bound (integers for tooth counts)."""
    if info.kind is int:
        return st.one_of(st.integers(max_value=int(info.minimum) - 1), st.integers(min_value=int(info.maximum) + 1))
    below = st.floats(max_value=info.minimum, exclude_max=True, allow_nan=False, allow_infinity=False)
    above = st.floats(min_value=info.maximum, exclude_min=True, allow_nan=False, allow_infinity=False)
    return st.one_of(below, above)


@given(data=st.data(), name=st.sampled_from(NUMERIC))
@settings(DETERMINISTIC, max_examples=300)
def test_any_value_inside_the_declared_range_is_accepted(data, name):
    info = PARAMETER_INFO[name]
    value = data.draw(_inside(info), label=name)
    try:
        p = Parameters(**{name: value})
    except ValueError as exc:
        # only the cross-checks may refuse an in-range value, and only for the fields that enter them
        assert name in COUPLED, exc
        assert "undercut limit" in str(exc) or "contact ratio" in str(exc), exc
        return
    assert getattr(p, name) == value
    assert all(math.isfinite(x) for x in p.derived.mean_stiffness_N_per_m + p.derived.inertia_kgm2)


@given(data=st.data(), name=st.sampled_from(NUMERIC))
@settings(DETERMINISTIC, max_examples=300)
def test_any_value_outside_the_declared_range_is_refused_naming_field_value_and_range(data, name):
    info = PARAMETER_INFO[name]
    value = data.draw(_outside(info), label=name)
    with pytest.raises(ValueError) as caught:
        Parameters(**{name: value})
    assert str(caught.value) == f"{name} = {value} is out of range; allowed: {info.range_text()}"


@given(name=st.sampled_from(NUMERIC), value=st.sampled_from([math.nan, math.inf, -math.inf]))
@DETERMINISTIC
def test_non_finite_values_are_refused(name, value):
    if PARAMETER_INFO[name].kind is int:
        return  # tooth counts are refused as non-integers before finiteness is asked
    with pytest.raises(ValueError, match=f"^{name} = {value} must be finite$"):
        Parameters(**{name: value})


@given(law=st.text(max_size=12))
@DETERMINISTIC
def test_clutch_law_outside_the_choices_is_refused(law):
    if law in CLUTCH_LAWS:
        assert Parameters(clutch_law=law).clutch_law == law
    else:
        with pytest.raises(ValueError, match=r"clutch_law = .* is not allowed; allowed: displacement, velocity"):
            Parameters(clutch_law=law)


def _parameter_sets():
    """Whole parameter sets drawn from the declared ranges; the gear geometry from a box where the involute
    checks hold (20-25 deg, addendum 0.9-1.0, at least 20 teeth: undercut limit <= 15.4, contact ratio in (1, 2))."""
    box = {"pressure_angle_deg": st.floats(20.0, 25.0), "addendum_coef": st.floats(0.9, 1.0),
           **{f"teeth_{i}": st.integers(20, TEETH_MAX) for i in range(1, 5)}}
    values = {name: box.get(name, _inside(info)) for name, info in PARAMETER_INFO.items() if not info.choices}
    values["clutch_law"] = st.sampled_from(CLUTCH_LAWS)
    values["torque_load_Nm"] = st.one_of(st.none(), _inside(PARAMETER_INFO["torque_load_Nm"]))
    return st.fixed_dictionaries(values).map(lambda kw: Parameters(**kw))


@given(p=_parameter_sets())
@settings(DETERMINISTIC, max_examples=100, suppress_health_check=[HealthCheck.function_scoped_fixture])
def test_toml_round_trip_of_any_valid_set(tmp_path, p):
    path = tmp_path / "any.toml"
    save_toml(p, path)
    assert load_toml(path) == p


def test_field_info_describes_every_field_with_unit_and_a_finite_range():
    info = Parameters.field_info()
    assert tuple(info) == FIELD_NAMES
    for name, item in info.items():
        assert item.name == name and item.description
        if item.choices:
            assert item.choices == CLUTCH_LAWS
            continue
        assert item.kind in (int, float)
        assert (item.unit == "") == (item.kind is int), name  # counts are unitless, every real has a unit
        assert math.isfinite(item.minimum) and math.isfinite(item.maximum) and item.minimum < item.maximum
        default = getattr(Parameters(), name)
        assert default is None and item.optional or item.minimum <= default <= item.maximum, name
    with pytest.raises(TypeError):
        info["module_m"] = info["teeth_1"]  # read-only: the ranges live once, with the fields


def _spec_table_rows() -> dict[str, list[str]]:
    """The primary-input table of docs/model.md section 5.1: field name -> its cells."""
    text = (Path(__file__).resolve().parents[1] / "docs" / "model.md").read_text()
    section = text.split("### 5.1 Primary inputs", 1)[1].split("### 5.2", 1)[0]
    rows = {}
    for line in section.splitlines():
        if line.startswith("| `"):
            cells = [cell.strip() for cell in line.strip("|").split("|")]
            rows[cells[0].strip("`")] = cells
    return rows


def _spec_number(text: str) -> float:
    """A bound as the specification writes it: a number, or a multiple of pi ("-2 pi")."""
    return float(text.replace(" pi", "")) * math.pi if text.endswith("pi") else float(text)


def test_the_specification_table_states_the_code_defaults_units_and_ranges():
    rows = _spec_table_rows()
    assert tuple(rows) == FIELD_NAMES
    standard = Parameters()
    for name, (_, _, default, unit, allowed, _) in rows.items():
        info = PARAMETER_INFO[name]
        assert unit == (info.unit or "-"), name
        value = getattr(standard, name)
        if info.choices:
            assert default == f"`{value}`" and allowed == ", ".join(info.choices), name
            continue
        assert (default == "None") if value is None else float(default) == value, name
        low, high = allowed.removesuffix(" or None").strip("[]").split(", ")
        assert allowed.endswith(" or None") == info.optional, name
        assert _spec_number(low) == pytest.approx(info.minimum, rel=1e-15), name
        assert _spec_number(high) == pytest.approx(info.maximum, rel=1e-15), name
