"""A drive cycle's statistics beside the thesis's Table IV-1 (``orchestrator/data/table_iv_1.toml``)
and the vehicle's load on it, as text."""

from __future__ import annotations

import tomllib
from importlib import resources

HEADER = (
    "duration s",
    "distance mi",
    "max mph",
    "mean mph",
    "max accel ft/s2",
    "max decel ft/s2",
    "idle s",
    "stops",
)


def table_iv_1() -> dict:
    """The thesis's Table IV-1, per cycle, in the order of :data:`HEADER`."""
    return tomllib.loads(resources.files("orchestrator.data").joinpath("table_iv_1.toml").read_text())


def cycle_statistics_text(name: str, vehicle_name: str = "thesis") -> str:
    """The statistics of cycle ``name`` (a shipped cycle or a file) with the thesis's values where it
    gives them, and the load of vehicle ``vehicle_name`` on it; a CycleError names a cycle not found."""
    from components.drive_cycle import load_cycle
    from components.vehicle import LoadProfile, load_vehicle

    vehicle = load_vehicle(vehicle_name)
    cycle = load_cycle(name)
    stats = list(cycle.statistics().as_dict().values())
    thesis = table_iv_1().get(cycle.name)
    lines = [f"\n{cycle.name} ({cycle.source})"]
    for k, label in enumerate(HEADER):
        ref = f"   Table IV-1: {list(thesis.values())[k]:g}" if thesis else ""
        lines.append(f"  {label:16s} {stats[k]:10.4g}{ref}")
    load = LoadProfile(cycle, vehicle).summary()
    lines.append(
        f"  load ({vehicle_name}): peak {load.peak_power_w / 1e3:.3f} kW at "
        f"{load.peak_time_s:.0f} s, mean {load.mean_power_w / 1e3:.3f} kW signed, "
        f"{load.mean_positive_power_w / 1e3:.3f} kW positive part, traction "
        f"{load.traction_energy_j / 3.6e6:.3f} kWh, braking {load.braking_energy_j / 3.6e6:.3f} kWh"
    )
    return "\n".join(lines)
