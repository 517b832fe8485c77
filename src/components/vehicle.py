"""Vehicle road load: the electrical power a drive cycle draws from the DC bus (SYSTEM.md 3.6).

For each interval [t_k, t_k+1) of the speed trace, with the mean speed v = (v_k + v_k+1)/2 and the
acceleration a = (v_k+1 - v_k)/(t_k+1 - t_k):

    P_wheel = (k*m*a + m*g*C_rr)*v + 1/2*rho*C_d*A*v^3
    P_bus   = P_wheel/eta            (motoring, P_wheel > 0)
            = P_wheel*eta*f_regen    (braking)
    P_load  = power_scale * (P_bus + P_aux)

The load power is constant over each interval, so the energy of any window is exact: the
cumulative energy is piecewise linear in time, and :meth:`LoadProfile.mean_power_w` returns the
exact mean over a window of any length. After the cycle ends the vehicle either stands (speed 0,
auxiliary load only: ``after_end = "stop"``), the cycle starts again (``"repeat"``), or running
past the end is an error (``"error"``, for runs that must not outlast their cycle; the FMU fails
its step).

Vehicles are data: ``vehicle_thesis.toml`` (the thesis' 11 kW small car, the default) and
``vehicle_advisor_fc_car.toml`` in :mod:`components.data`, or a TOML file of the same shape.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass
from pathlib import Path

from .drive_cycle import DriveCycle
from .parameters import (
    ParameterError,
    dataclass_from_table,
    load_table,
    require_in_range,
    require_non_negative,
    require_positive,
)

VEHICLE_PRESETS = {"thesis": "vehicle_thesis.toml", "advisor_fc_car": "vehicle_advisor_fc_car.toml"}
AFTER_END_MODES = ("stop", "repeat", "error")


@dataclass(frozen=True)
class Vehicle:
    mass_kg: float
    drag_coefficient: float
    frontal_area_m2: float
    rolling_resistance: float
    rotating_mass_factor: float
    drivetrain_efficiency: float
    regen_fraction: float
    aux_power_w: float
    power_scale: float
    air_density_kg_per_m3: float
    gravity_mps2: float

    def __post_init__(self):
        for name in ("mass_kg", "rotating_mass_factor", "power_scale", "gravity_mps2"):
            require_positive(name, getattr(self, name))
        for name in (
            "drag_coefficient",
            "frontal_area_m2",
            "rolling_resistance",
            "aux_power_w",
            "air_density_kg_per_m3",
        ):
            require_non_negative(name, getattr(self, name))
        require_in_range("drivetrain_efficiency", self.drivetrain_efficiency, 1e-3, 1.0)
        require_in_range("regen_fraction", self.regen_fraction, 0.0, 1.0)


def load_vehicle(vehicle: str | Path = "thesis") -> Vehicle:
    """A preset name (``thesis``, ``advisor_fc_car``) or the path of a vehicle TOML file."""
    key = str(vehicle)
    if key in VEHICLE_PRESETS:
        return dataclass_from_table(Vehicle, load_table(VEHICLE_PRESETS[key]))
    path = Path(key)
    if not path.is_file():
        raise ParameterError(
            "vehicle", f"'{key}' is neither a preset ({', '.join(VEHICLE_PRESETS)}) nor an existing vehicle file"
        )
    try:
        table = load_table(path.name, path.parent)
    except Exception as exc:  # malformed TOML or missing [parameters]
        raise ParameterError("vehicle", f"{path}: not a vehicle file ({exc})") from None
    return dataclass_from_table(Vehicle, table)


PART_NAMES = ("aerodynamic", "rolling", "inertia", "regenerated", "auxiliaries", "load", "motoring")


def interval_power_parts_w(cycle: DriveCycle, vehicle: Vehicle) -> dict[str, list[float]]:
    """The electrical load on each interval of a speed trace (W) and what it is made of, as the bus
    sees it (through the drivetrain, times the power scale): ``aerodynamic``, ``rolling`` and
    ``inertia`` while the wheels take power, their sum ``motoring``, ``regenerated`` (negative) while
    they give it back, ``auxiliaries``, and ``load``, the whole."""
    parts: dict[str, list[float]] = {name: [] for name in PART_NAMES}
    t, speed = cycle.time_s, cycle.speed_mps
    m = vehicle.mass_kg
    eta, scale = vehicle.drivetrain_efficiency, vehicle.power_scale
    drag = 0.5 * vehicle.air_density_kg_per_m3 * vehicle.drag_coefficient * vehicle.frontal_area_m2
    inertia_per_a = vehicle.rotating_mass_factor * m
    rolling_force = m * vehicle.gravity_mps2 * vehicle.rolling_resistance
    for k in range(len(t) - 1):
        v0, v1 = speed[k], speed[k + 1]
        v = 0.5 * (v0 + v1)
        a = (v1 - v0) / (t[k + 1] - t[k])
        aero = drag * v**3
        wheel = (inertia_per_a * a + rolling_force) * v + aero
        motoring = wheel > 0
        bus = wheel / eta if motoring else wheel * eta * vehicle.regen_fraction
        aerodynamic = (aero / eta if motoring else 0.0) * scale
        rolling = (rolling_force * v / eta if motoring else 0.0) * scale
        inertia = (inertia_per_a * a * v / eta if motoring else 0.0) * scale
        parts["aerodynamic"].append(aerodynamic)
        parts["rolling"].append(rolling)
        parts["inertia"].append(inertia)
        parts["regenerated"].append((0.0 if motoring else bus) * scale)
        parts["auxiliaries"].append(scale * vehicle.aux_power_w)
        parts["load"].append(scale * (bus + vehicle.aux_power_w))
        parts["motoring"].append(aerodynamic + rolling + inertia)
    return parts


def interval_power_w(cycle: DriveCycle, vehicle: Vehicle) -> list[float]:
    """Electrical load power on each interval of the trace (W, positive when motoring); a load
    trace's own powers as they are."""
    if cycle.load_w is not None:
        return list(cycle.load_w[:-1])
    return interval_power_parts_w(cycle, vehicle)["load"]


@dataclass(frozen=True)
class LoadSummary:
    peak_power_w: float
    peak_time_s: float
    """End of the interval with the highest power."""
    mean_power_w: float
    mean_positive_power_w: float
    traction_energy_j: float
    braking_energy_j: float


def _interp(x: float, xs: list[float], ys: list[float]) -> float:
    """Linear interpolation in increasing ``xs``, held at the ends (numpy's ``interp`` on a scalar)."""
    if x <= xs[0]:
        return ys[0]
    if x >= xs[-1]:
        return ys[-1]
    k = bisect.bisect_right(xs, x) - 1
    return ys[k] + (ys[k + 1] - ys[k]) * (x - xs[k]) / (xs[k + 1] - xs[k])


class LoadProfile:
    """The load power and speed of a cycle driven by a vehicle, queried at any time."""

    def __init__(self, cycle: DriveCycle, vehicle: Vehicle, after_end: str = "stop"):
        if after_end not in AFTER_END_MODES:
            raise ParameterError("after_end", f"unknown mode '{after_end}'; valid: {', '.join(AFTER_END_MODES)}")
        self.cycle = cycle
        self.vehicle = vehicle
        self.after_end = after_end
        self.power_w = interval_power_w(cycle, vehicle)
        t = cycle.time_s
        self._t0 = t[0]
        self._period = t[-1] - t[0]
        energy, total = [0.0], 0.0
        for k, p in enumerate(self.power_w):
            total += p * (t[k + 1] - t[k])
            energy.append(total)
        self._standing_w = vehicle.power_scale * vehicle.aux_power_w
        self._t_list = list(t)
        self._energy_list = energy
        self._speed_list = list(cycle.speed_mps)

    @property
    def end_time_s(self) -> float:
        return self._t0 + self._period

    def _cycle_time(self, t: float) -> tuple[float, float]:
        """Split t into (energy of completed repetitions or standing, time within the trace)."""
        rel = t - self._t0
        if rel <= self._period * (1 + 1e-12):
            return 0.0, min(t, self._t0 + self._period)
        if self.after_end == "error":
            raise ValueError(
                f"the drive cycle '{self.cycle.name}' ended at "
                f"{self._t0 + self._period:g} s and after_end is 'error' (t = {t:g} s)"
            )
        if self.after_end == "repeat":
            n, within = divmod(rel, self._period)
            return n * self._energy_list[-1], self._t0 + within
        return self._standing_w * (rel - self._period), self._t_list[-1]

    def energy_j(self, t: float) -> float:
        """Load energy from the start of the cycle to t."""
        extra, tc = self._cycle_time(t)
        return extra + _interp(tc, self._t_list, self._energy_list)

    def mean_power_w(self, t_start: float, t_end: float) -> float:
        """Exact mean load power over [t_start, t_end]; the instantaneous power if they coincide."""
        if t_end - t_start <= 1e-12:
            return self.power_at_w(t_start)
        return (self.energy_j(t_end) - self.energy_j(t_start)) / (t_end - t_start)

    def power_at_w(self, t: float) -> float:
        """Power of the interval that contains t (right-continuous)."""
        _, tc = self._cycle_time(t)
        if tc >= self._t_list[-1]:
            return self._standing_w if self.after_end == "stop" else self.power_w[0]
        k = bisect.bisect_right(self._t_list, tc) - 1
        return self.power_w[max(k, 0)]

    def speed_mps(self, t: float) -> float:
        _, tc = self._cycle_time(t)
        if self.after_end == "stop" and t - self._t0 > self._period:
            return 0.0
        return _interp(tc, self._t_list, self._speed_list)

    def finished(self, t: float) -> bool:
        return t - self._t0 >= self._period

    def summary(self) -> LoadSummary:
        t, p = self._t_list, self.power_w
        dt = [t[k + 1] - t[k] for k in range(len(p))]
        k = max(range(len(p)), key=p.__getitem__)
        duration = math.fsum(dt)
        traction = math.fsum(max(x, 0.0) * d for x, d in zip(p, dt, strict=True))
        return LoadSummary(
            peak_power_w=p[k],
            peak_time_s=t[k + 1],
            mean_power_w=math.fsum(x * d for x, d in zip(p, dt, strict=True)) / duration,
            mean_positive_power_w=traction / duration,
            traction_energy_j=traction,
            braking_energy_j=-math.fsum(min(x, 0.0) * d for x, d in zip(p, dt, strict=True)),
        )
