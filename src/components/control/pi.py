"""PI controller with output saturation and conditional-integration anti-windup.

``y = clamp(kp*e + ki*z + offset, low, high)``, ``dz/dt = e`` except while the output is saturated
and the error would drive it further into saturation (the integrator then holds).

:meth:`PIController.advance` integrates exactly over an interval with the error held constant:
the unsaturated output is then a ramp, and the integrator stops at the moment the ramp reaches a
limit. It returns that moment, so that a caller driving a plant with the output (the converters'
inner loops) can split the interval there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..parameters import ParameterError, require_finite


@dataclass(frozen=True)
class PIGains:
    kp: float
    ki: float

    def __post_init__(self):
        require_finite("kp", self.kp)
        require_finite("ki", self.ki)
        if self.kp < 0 or self.ki < 0:
            raise ParameterError("kp" if self.kp < 0 else "ki", "PI gains must not be negative")


def clamp(x: float, low: float, high: float) -> float:
    return low if x < low else high if x > high else x


def check_limits(low: float, high: float, low_name: str, high_name: str) -> None:
    require_finite(low_name, low)
    require_finite(high_name, high)
    if high < low:
        raise ParameterError(high_name, f"maximum {high} is below the minimum {low} ({low_name})")


class PIController:
    """Continuous-time PI; the integrator state is passed in and out (no hidden state)."""

    def __init__(self, gains: PIGains):
        self.kp, self.ki = gains.kp, gains.ki

    def output(self, error: float, integral: float, low: float, high: float, offset: float = 0.0) -> float:
        return clamp(self.kp * error + self.ki * integral + offset, low, high)

    def advance(
        self, error: float, integral: float, dt: float, low: float, high: float, offset: float = 0.0
    ) -> tuple[float, float]:
        """Integrate over ``dt`` with ``error`` held. Returns (new integral, time into the interval
        at which the output reached a limit and the integrator stopped; ``dt`` if it did not)."""
        raw = self.kp * error + self.ki * integral + offset
        slope = self.ki * error
        if (raw >= high and slope >= 0) or (raw <= low and slope <= 0):
            return integral, 0.0  # saturated and pushing outwards: hold
        if slope == 0:
            return integral, dt
        limit = high if slope > 0 else low
        # if the output starts beyond the far limit it first sweeps back in; the integrator runs
        t_hit = (limit - raw) / slope
        if 0 <= t_hit < dt:
            return integral + error * t_hit, t_hit
        return integral + error * dt, dt


def output_segments(
    controller: PIController, error: float, integral: float, dt: float, low: float, high: float, offset: float = 0.0
) -> tuple[float, list[tuple[float, float, float]]]:
    """Advance the integrator over ``dt`` with ``error`` held, and describe the clamped output
    over the interval as linear pieces ``(duration, start value, slope)`` (at most three: held at
    a limit while sweeping back in, ramping, held at the limit it reaches)."""
    raw0 = controller.kp * error + controller.ki * integral + offset
    new_integral, t_run = controller.advance(error, integral, dt, low, high, offset)
    slope = controller.ki * error
    if t_run == 0.0 or slope == 0.0:
        return new_integral, [(dt, clamp(raw0, low, high), 0.0)]
    pieces = []
    t = 0.0
    if raw0 > high or raw0 < low:  # sweeping back in from beyond the far limit
        t_enter = min(((high if raw0 > high else low) - raw0) / slope, t_run)
        pieces.append((t_enter, clamp(raw0, low, high), 0.0))
        t = t_enter
    if t_run > t:
        pieces.append((t_run - t, clamp(raw0 + slope * t, low, high), slope))
    if dt > t_run:
        pieces.append((dt - t_run, clamp(raw0 + slope * t_run, low, high), 0.0))
    return new_integral, [p for p in pieces if p[0] > 0] or [(dt, clamp(raw0, low, high), 0.0)]


def pole_placement_pi(plant_gain: float, bandwidth_rad_s: float, damping: float) -> PIGains:
    """PI gains for an integrating plant ``x' = plant_gain * u`` (thesis eq. 3.23-3.24).

    The loop ``(ki + kp*s) * plant_gain / s^2`` closes to ``s^2 + kp*g*s + ki*g``; matching
    ``s^2 + 2*zeta*w*s + w^2`` gives ``kp = 2*zeta*w/g`` and ``ki = w^2/g``.
    For the current loop the plant is the inductor, g = 1/L (u in volts); for the bus-voltage loop
    it is the bus capacitance seen through the converter, g = eta*V_in/(V_bus*C_bus) (u in source
    amperes).
    """
    for name, value in (("plant_gain", plant_gain), ("bandwidth_rad_s", bandwidth_rad_s), ("damping", damping)):
        require_finite(name, value)
        if value <= 0:
            raise ParameterError(name, f"must be positive, got {value}")
    return PIGains(kp=2 * damping * bandwidth_rad_s / plant_gain, ki=bandwidth_rad_s**2 / plant_gain)


def hz_to_rad_s(f_hz: float) -> float:
    return 2 * math.pi * f_hz
