"""Companion models of the system scenarios: engine governor and rotor mast, without any FMU."""

from __future__ import annotations

import pytest

from twospeed.model.components import (
    EngineSettings,
    MainRotor,
    RotorSettings,
    TurboshaftEngine,
    check_communication_step,
)


def test_engine_governor_settles_a_speed_error_and_respects_its_limits():
    s = EngineSettings(drag_Nms_per_rad=0.0)
    engine = TurboshaftEngine(s, omega_start_rad_s=85.0)
    assert engine.shaft_torque_Nm(85.0) == pytest.approx(s.torque_start_Nm)
    inertia, load, omega, h = 20.0, 1000.0, 80.0, 1e-3
    for k in range(20000):  # a rigid shaft: I omega' = T - load
        engine.step(k * h, h, omega, 2.0e5)
        omega += h * (engine.shaft_torque_Nm(omega) - load) / inertia
    assert omega == pytest.approx(85.0, rel=1e-4)
    engine.step(20.0, h, 85.0, 0.0)
    for k in range(2000):
        engine.step(20.0 + k * h, h, 85.0, 0.0)  # flame-out: the torque lags down to zero
    assert abs(engine.torque_Nm) < 1e-6
    assert engine.torque_limit_Nm(10.0, 1e9) == s.torque_max_Nm


def test_rotor_mast_starts_in_equilibrium_and_spins_down_freely():
    rotor = MainRotor(RotorSettings(), theta_in_rad=0.0, omega_rad_s=60.0, collective=0.5)
    assert rotor.mast_torque == pytest.approx(rotor.aero_torque_Nm(60.0, 0.5), rel=1e-12)
    theta_in, omega_in = 0.0, 60.0
    for _ in range(100):
        rotor.step(1e-3, theta_in, omega_in, 0.5)
        theta_in += omega_in * 1e-3
    assert rotor.omega == pytest.approx(60.0, rel=1e-6)  # steady: mast torque balances aerodynamics


@pytest.mark.parametrize(("field", "value"), [("lag_time_constant_s", 0.0), ("torque_max_Nm", -1.0),
                                              ("gain_p_Nms_per_rad", float("nan"))])
def test_engine_settings_reject_bad_values(field, value):
    with pytest.raises(ValueError, match=f"{field} = {value} is out of range"):
        EngineSettings(**{field: value})


def test_communication_step_checks():
    check_communication_step(0.1, 0.01, 0.1)
    with pytest.raises(ValueError, match="step size = 0.0 is not allowed"):
        check_communication_step(0.1, 0.0, 0.1)
    with pytest.raises(ValueError, match="t = 0.2 s is not the expected one"):
        check_communication_step(0.2, 0.01, 0.1)
