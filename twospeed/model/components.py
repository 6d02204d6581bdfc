"""Companion models for system co-simulation: a turboshaft engine and a main rotor.

They are deliberately simple, and their physics lives here (tested without
any FMU); ``fmu_src/TurboshaftEngine.py`` and ``fmu_src/MainRotor.py`` wrap
them as FMUs. Inputs are held constant over a communication step.

Engine: a PI speed governor on the output-shaft speed (rad/s) commands the
torque, limited to [0, min(T_max, P_avail / omega)], followed by a first-order
lag (the gas generator); the shaft also feels a drag torque c_drag omega, so
on a power loss the engine side decelerates and the one-way clutch overruns.

Rotor: an inertia I_r driven through a torsionally elastic mast (k_m, c_m)
from the transmission output angle, against the aerodynamic torque
(k_0 + k_1 collective) omega_r |omega_r|.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["EngineSettings", "TurboshaftEngine", "RotorSettings", "MainRotor", "check_communication_step"]


def _check_positive(**values: float) -> None:
    for name, value in values.items():
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"{name} = {value} is out of range; allowed: finite and > 0")


def _check_non_negative(**values: float) -> None:
    for name, value in values.items():
        if not (math.isfinite(value) and value >= 0):
            raise ValueError(f"{name} = {value} is out of range; allowed: finite and >= 0")


@dataclass(frozen=True)
class EngineSettings:
    """Turboshaft engine: governor, limits and speed schedule (SI units)."""

    speed_idle_rad_s: float = 30.0
    speed_cruise_rad_s: float = 85.0
    ramp_start_s: float = 0.0
    ramp_time_s: float = 0.0
    """Reference ramps from idle to cruise over this time from ramp_start_s (0 = cruise throughout)."""
    gain_p_Nms_per_rad: float = 400.0
    gain_i_Nm_per_rad: float = 4000.0
    lag_time_constant_s: float = 0.05
    torque_max_Nm: float = 1600.0
    drag_Nms_per_rad: float = 2.0
    torque_start_Nm: float = 1000.0
    """Shaft torque at the start (drag included), N m."""

    def __post_init__(self) -> None:
        _check_positive(speed_cruise_rad_s=self.speed_cruise_rad_s, lag_time_constant_s=self.lag_time_constant_s,
                        torque_max_Nm=self.torque_max_Nm)
        _check_non_negative(speed_idle_rad_s=self.speed_idle_rad_s, ramp_start_s=self.ramp_start_s,
                            ramp_time_s=self.ramp_time_s, gain_p_Nms_per_rad=self.gain_p_Nms_per_rad,
                            gain_i_Nm_per_rad=self.gain_i_Nm_per_rad, drag_Nms_per_rad=self.drag_Nms_per_rad,
                            torque_start_Nm=self.torque_start_Nm)


class TurboshaftEngine:
    """Engine state (governor integral, lagged torque) advanced one communication step at a time."""

    def __init__(self, settings: EngineSettings, omega_start_rad_s: float):
        self.s = settings
        self.torque_Nm = settings.torque_start_Nm + settings.drag_Nms_per_rad * omega_start_rad_s
        ref = self.reference_rad_s(0.0)
        # integral chosen so that the governor commands the start torque at the start speed
        self.integral = ((self.torque_Nm - settings.gain_p_Nms_per_rad * (ref - omega_start_rad_s))
                         / settings.gain_i_Nm_per_rad) if settings.gain_i_Nm_per_rad > 0 else 0.0
        self.omega = omega_start_rad_s

    def reference_rad_s(self, t: float) -> float:
        s = self.s
        if s.ramp_time_s <= 0.0:
            return s.speed_cruise_rad_s
        x = min(max((t - s.ramp_start_s) / s.ramp_time_s, 0.0), 1.0)
        return s.speed_idle_rad_s + (s.speed_cruise_rad_s - s.speed_idle_rad_s) * x

    def torque_limit_Nm(self, omega: float, power_available_W: float) -> float:
        return max(0.0, min(self.s.torque_max_Nm, power_available_W / max(omega, 1.0)))

    def step(self, t: float, h: float, omega: float, power_available_W: float) -> None:
        """Advance over [t, t + h] with the shaft speed omega (rad/s) and the power available (W)."""
        s = self.s
        error = self.reference_rad_s(t + h) - omega
        limit = self.torque_limit_Nm(omega, power_available_W)
        trial = self.integral + error * h
        command = s.gain_p_Nms_per_rad * error + s.gain_i_Nm_per_rad * trial
        if 0.0 <= command <= limit or (command > limit and error < 0) or (command < 0 and error > 0):
            self.integral = trial  # conditional integration: no wind-up against the limits
        command = min(max(s.gain_p_Nms_per_rad * error + s.gain_i_Nm_per_rad * self.integral, 0.0), limit)
        self.torque_Nm += (command - self.torque_Nm) * (1.0 - math.exp(-h / s.lag_time_constant_s))
        self.omega = omega

    def shaft_torque_Nm(self, omega: float) -> float:
        """Torque delivered to the transmission: the lagged engine torque less the drag (N m)."""
        return self.torque_Nm - self.s.drag_Nms_per_rad * omega


@dataclass(frozen=True)
class RotorSettings:
    """Main rotor and mast (SI units)."""

    inertia_kgm2: float = 40.0
    mast_stiffness_Nm_per_rad: float = 2.0e5
    mast_damping_ratio: float = 0.1
    drag_profile_Nms2: float = 0.2
    drag_collective_Nms2: float = 0.392
    """Aerodynamic torque (k_0 + k_1 collective) omega |omega| (N m), omega in rad/s."""
    substeps: int = 10

    def __post_init__(self) -> None:
        _check_positive(inertia_kgm2=self.inertia_kgm2, mast_stiffness_Nm_per_rad=self.mast_stiffness_Nm_per_rad)
        _check_non_negative(mast_damping_ratio=self.mast_damping_ratio, drag_profile_Nms2=self.drag_profile_Nms2,
                            drag_collective_Nms2=self.drag_collective_Nms2)
        if self.substeps < 1:
            raise ValueError(f"substeps = {self.substeps} is out of range; allowed: >= 1")

    @property
    def mast_damping_Nms_per_rad(self) -> float:
        return 2.0 * self.mast_damping_ratio * math.sqrt(self.mast_stiffness_Nm_per_rad * self.inertia_kgm2)


class MainRotor:
    """Rotor angle and speed, driven through the mast by the transmission output (gear 4)."""

    def __init__(self, settings: RotorSettings, theta_in_rad: float, omega_rad_s: float, collective: float):
        self.s = settings
        self.omega = omega_rad_s
        self.theta = theta_in_rad - self.aero_torque_Nm(omega_rad_s, collective) / settings.mast_stiffness_Nm_per_rad
        self.mast_torque = self._mast(theta_in_rad, omega_rad_s, self.theta, self.omega)

    def aero_torque_Nm(self, omega: float, collective: float) -> float:
        return (self.s.drag_profile_Nms2 + self.s.drag_collective_Nms2 * collective) * omega * abs(omega)

    def _mast(self, theta_in: float, omega_in: float, theta: float, omega: float) -> float:
        return (self.s.mast_stiffness_Nm_per_rad * (theta_in - theta)
                + self.s.mast_damping_Nms_per_rad * (omega_in - omega))

    def step(self, h: float, theta_in_rad: float, omega_in_rad_s: float, collective: float) -> None:
        """Advance over h (s): RK4 sub-steps, input angle extrapolated with the input speed."""
        n = self.s.substeps
        dt = h / n
        inertia = self.s.inertia_kgm2

        def deriv(tau: float, theta: float, omega: float) -> tuple[float, float]:
            torque = self._mast(theta_in_rad + omega_in_rad_s * tau, omega_in_rad_s, theta, omega)
            return omega, (torque - self.aero_torque_Nm(omega, collective)) / inertia

        theta, omega = self.theta, self.omega
        for i in range(n):
            tau = i * dt
            a1, b1 = deriv(tau, theta, omega)
            a2, b2 = deriv(tau + dt / 2, theta + dt / 2 * a1, omega + dt / 2 * b1)
            a3, b3 = deriv(tau + dt / 2, theta + dt / 2 * a2, omega + dt / 2 * b2)
            a4, b4 = deriv(tau + dt, theta + dt * a3, omega + dt * b3)
            theta += dt / 6 * (a1 + 2 * a2 + 2 * a3 + a4)
            omega += dt / 6 * (b1 + 2 * b2 + 2 * b3 + b4)
        self.theta, self.omega = theta, omega
        self.mast_torque = self._mast(theta_in_rad + omega_in_rad_s * h, omega_in_rad_s, theta, omega)


def check_communication_step(current_time: float, step_size: float, expected_time: float) -> None:
    """Raise ValueError unless step_size (s) is finite and > 0 and current_time is the expected point (s)."""
    if not (math.isfinite(step_size) and step_size > 0.0):
        raise ValueError(f"communication step size = {step_size!r} is not allowed; allowed: finite and > 0 [s]")
    tol = 1e-9 * max(1.0, abs(expected_time))
    if not (math.isfinite(current_time) and abs(current_time - expected_time) <= tol):
        raise ValueError(f"communication point t = {current_time!r} s is not the expected one, "
                         f"t = {expected_time!r} s (previous point + step size)")
