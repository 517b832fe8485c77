"""The load's demand against what the sources can give: named before a run, measured after it.

Before the run (:func:`demand_check`): the cycle's electrical demand at the bus (the DriveCycle
FMU's own load model, :func:`components.vehicle.interval_power_w`, with the run's vehicle
parameters) against the sources' sustained ratings: the stack at its rated point
(``i_nom_a`` x ``v_nom_v``) plus the pack at its continuous discharge limit
(``i_discharge_max_a`` x its nominal voltage). Above that sum the ultracapacitor must cover the
difference from its charge; the check says for how long and how much energy the hardest such
stretch takes, against the energy the UC holds between its initial voltage and the bus's lower
limit. Converter losses are left out (they make the real margin smaller), so a cycle named here is
certain to lean on the UC. Speed and acceleration beyond plausibility are refused by the cycle
reader itself (:mod:`components.drive_cycle`).

After the run (:func:`unmet_demand`): the intervals in which the load's demand was not supplied at
the bus's rating: the load drew less power than it demanded (the bus was down: more than
:data:`SHORTFALL_FRACTION` short), a storage that
closes the bus node was at its limit while discharging, or the bus was below its lower limit
while the load drew power.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

BUS_VOLTAGE_MIN_V = 290.0
"""The bus's lower operating limit (the thesis's 290-325 V band, Sec. 4.6): below it the sources
no longer hold the bus under the load."""


SHORTFALL_FRACTION = 0.01
"""The load counts as not supplied when it draws more than 1 % less than it demands: a master that
exchanges the bus voltage a step late (libcosim, ecos) draws up to 0.3 % off the demand at 0.02 s
(measured on UDDS), which is coupling, not a shortfall; a bus that is down draws nothing."""


@dataclass(frozen=True)
class DemandCheck:
    peak_demand_w: float
    peak_time_s: float
    sustained_rating_w: float
    """Stack at its rated point plus pack at its continuous discharge limit."""
    time_above_rating_s: float
    largest_excess_energy_j: float
    """The most energy above the sustained rating that one stretch of demand above it takes (the
    ultracapacitor must give it without a pause to recharge)."""
    uc_buffer_j: float
    """What the UC holds between its initial voltage and :data:`BUS_VOLTAGE_MIN_V`."""
    mass_kg: float = float("nan")
    """The car whose load this is: its test mass, its drag area Cd A, and the factor its electrical
    power is scaled by (``drive_cycle.power_scale``)."""
    drag_area_m2: float = float("nan")
    power_scale: float = 1.0

    @property
    def leans_on_uc(self) -> bool:
        return self.time_above_rating_s > 0.0

    @property
    def beyond_uc(self) -> bool:
        return self.largest_excess_energy_j > self.uc_buffer_j

    def message(self, cycle: str) -> str | None:
        if not self.leans_on_uc:
            return None
        text = (
            f"cycle '{cycle}' demands up to {self.peak_demand_w / 1e3:.1f} kW (at {self.peak_time_s:g} s), above "
            f"the sources' sustained {self.sustained_rating_w / 1e3:.1f} kW for {self.time_above_rating_s:g} s; "
            f"its hardest stretch takes {self.largest_excess_energy_j / 1e3:.1f} kJ from the ultracapacitor"
        )
        if self.beyond_uc:
            return text + (
                f", more than the {self.uc_buffer_j / 1e3:.1f} kJ it holds above {BUS_VOLTAGE_MIN_V:g} V: "
                "the bus will sag below its limit"
            )
        return text + f" (it holds {self.uc_buffer_j / 1e3:.1f} kJ above {BUS_VOLTAGE_MIN_V:g} V)"

    def as_dict(self) -> dict:
        return {**asdict(self), "leans_on_uc": self.leans_on_uc, "beyond_uc": self.beyond_uc}


def demand_check(cycle, sources) -> DemandCheck:
    """The cycle's demand against the sources (:class:`orchestrator.sources.Sources`: the run's
    car, stack, pack and ultracapacitor)."""
    from components import vehicle

    car, fc, pack, uc = sources.car, sources.stack, sources.pack, sources.uc
    load = np.asarray(vehicle.interval_power_w(cycle, car))
    rating_w = fc.i_nom_a * fc.v_nom_v + pack.i_discharge_max_a * pack.v_nom_v
    buffer_j = max(0.0, 0.5 * uc.c_rated_f * (uc.v_init_v**2 - BUS_VOLTAGE_MIN_V**2))  # the bank's rated C
    dt = np.diff(cycle.time_s)
    excess = load - rating_w
    above = excess > 0.0
    starts, ends = _stretches(above)
    stretch_energies = [float(excess[a:b] @ dt[a:b]) for a, b in zip(starts, ends, strict=True)]
    peak = int(np.argmax(load))
    return DemandCheck(
        peak_demand_w=float(load[peak]),
        peak_time_s=float(cycle.time_s[peak + 1]),
        sustained_rating_w=float(rating_w),
        time_above_rating_s=float(dt[above].sum()),
        largest_excess_energy_j=max(stretch_energies, default=0.0),
        uc_buffer_j=float(buffer_j),
        mass_kg=car.mass_kg,
        drag_area_m2=car.drag_coefficient * car.frontal_area_m2,
        power_scale=car.power_scale,
    )


def _load_columns(load: tuple[str, str] | None) -> tuple[str, str]:
    """The load's power and current columns (default: the vehicle's roles)."""
    if load is not None:
        return load
    from orchestrator.system import vehicle_roles

    roles = vehicle_roles()
    return roles["load_power"], roles["load_current"]


def _causes(frame, bus_voltage: str, storage_powers: list[str], load: tuple[str, str] | None = None):
    power, current = _load_columns(load)
    demanded = frame[power].to_numpy()
    v_bus = frame[bus_voltage].to_numpy()
    drawn = frame[current].to_numpy() * v_bus
    short_w = np.where(demanded > 0.0, np.maximum(demanded - drawn, 0.0), 0.0)
    short_w[short_w <= SHORTFALL_FRACTION * demanded] = 0.0
    causes = {
        "load not supplied": short_w > 0.0,
        f"bus below {BUS_VOLTAGE_MIN_V:g} V under load": (v_bus < BUS_VOLTAGE_MIN_V) & (demanded > 0.0),
    }
    for power in storage_powers:
        limit = power.rpartition(".")[0] + ".limit_active"
        if limit in frame and power in frame:
            causes[f"{limit} while discharging"] = (frame[limit].to_numpy() > 0.5) & (frame[power].to_numpy() > 0.0)
    return causes, short_w


def unmet_demand_mask(frame, bus_voltage: str, storage_powers: list[str], load=None) -> np.ndarray:
    """Per record of ``frame``: the demand was not met (see :func:`unmet_demand`)."""
    causes, _ = _causes(frame, bus_voltage, storage_powers, load)
    return np.logical_or.reduce(list(causes.values()))


def unmet_demand(records, bus_voltage: str, storage_powers: list[str], load: tuple[str, str] | None = None) -> dict:
    """Time (s) and first time at which the load's demand was not supplied at the bus's rating, in
    the output-interval ``records`` (a DataFrame or
    :class:`~orchestrator.results.records.Records`, read a chunk at a time); the energy the load
    demanded but did not draw (J); and each cause's time. ``storage_powers`` are the powers of the
    storages (positive discharging) whose ``limit_active`` output sits beside them. Each record
    counts over the step after it. ``load``: the load's power and current columns (default: the
    vehicle's roles)."""
    from orchestrator.results.records import as_records, forward_steps

    duration_s, energy_j, first_time_s = 0.0, 0.0, None
    by_cause: dict[str, float] = {}
    spans: list[list[float]] = []
    for chunk in as_records(records).chunks():
        frame, dt = forward_steps(chunk)
        if not len(frame):
            continue
        time_s = frame["time"].to_numpy()
        causes, short_w = _causes(frame, bus_voltage, storage_powers, load)
        unmet = np.logical_or.reduce(list(causes.values()))
        duration_s += float(dt[unmet].sum())
        energy_j += float((short_w * dt).sum())
        for name, mask in causes.items():
            by_cause[name] = by_cause.get(name, 0.0) + float(dt[mask].sum())
        if first_time_s is None and unmet.any():
            first_time_s = float(time_s[unmet.argmax()])
        extend_stretches(spans, _intervals(time_s, dt, unmet, INTERVALS_LISTED + 1 - len(spans)))
    return {
        "duration_s": duration_s,
        "first_time_s": first_time_s,
        "energy_not_drawn_j": energy_j,
        "by_cause_s": by_cause,
        "intervals": spans[:INTERVALS_LISTED],
    }


def _stretches(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Where each run of true values of ``mask`` starts and ends (one past its last)."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], np.asarray(mask, dtype=np.int8), [0]])))
    return edges[::2], edges[1::2]


INTERVALS_LISTED = 50
"""The summary lists the first 50 stretches of unmet demand (the figure marks every one)."""


def extend_stretches(spans: list[list[float]], more: list[list[float]]) -> None:
    """Append the stretches [start, end] of the next chunk to ``spans``, one that starts where the
    last ended (a stretch across the joint of two chunks) joined to it."""
    for span in more:
        if spans and spans[-1][1] == span[0]:
            spans[-1][1] = span[1]
        else:
            spans.append(span)


def _intervals(time_s, dt, mask, most: int = INTERVALS_LISTED) -> list[list[float]]:
    """The first ``most`` stretches [start, end] of ``mask``."""
    starts, ends = (e[: max(most, 0)] for e in _stretches(mask))
    return [[float(time_s[a]), float(time_s[b - 1] + dt[b - 1])] for a, b in zip(starts, ends, strict=True)]
