"""The thesis' result tables (Tables IV-14, IV-15, IV-19, IV-20) row by row: what each row is, this run's value
of it from every step, and the thesis's published values (``orchestrator/data/thesis_results.toml``)."""

from __future__ import annotations

import math
import tomllib
from importlib import resources

import numpy as np

from orchestrator.results.records import as_records

ROWS = (  # key, label, unit, how it is computed
    ("v_bus_v", "DC link voltage", "V", "range"),
    ("v_bus_mean_v", "DC link voltage, mean", "V", "mean"),
    ("v_fc_v", "FC voltage", "V", "range"),
    ("i_fc_max_a", "Max input current to the FC converter", "A", "max"),
    ("i_fc_bus_max_a", "Max output current from the FC converter", "A", "max"),
    ("d_fc", "Duty cycle of the FC converter (conducting)", "", "range"),
    ("v_bat_v", "Battery voltage", "V", "range"),
    ("i_bat_max_a", "Max input current to the BAT converter", "A", "max"),
    ("i_bat_bus_max_a", "Max output current from the BAT converter", "A", "max"),
    ("d_bat_boost", "Duty cycle of the BAT converter, boost mode", "", "range"),
    ("d_bat_buck", "Duty cycle of the BAT converter, buck mode", "", "range"),
    ("soc_bat_pct", "Battery SOC", "%", "range"),
    ("soc_uc_pct", "UC SOC", "%", "range"),
    ("fc_efficiency_mean_pct", "Average FC stack efficiency (while conducting)", "%", "mean"),
    ("h2_flow_max_lpm", "Maximum H2 flow (supplied, stack conditions)", "l/min", "max"),
    ("h2_flow_mean_lpm", "Mean H2 flow (supplied, stack conditions)", "l/min", "mean"),
    ("h2_stoich_max_lpm", "Maximum H2 flow (stoichiometric, normal litres)", "l/min", "max"),
    ("h2_stoich_mean_lpm", "Mean H2 flow (stoichiometric, normal litres)", "l/min", "mean"),
    ("h2_used_g", "H2 used", "g", "max"),
)


TABLE_ROLES = (
    "bus_voltage",
    "uc_soc",
    "fc_voltage",
    "fc_efficiency",
    "h2_flow",
    "h2_stoich_flow",
    "h2_used",
    "fc_current",
    "fc_bus_current",
    "fc_duty",
    "battery_voltage",
    "battery_soc",
    "battery_current",
    "battery_bus_current",
    "battery_boost_duty",
    "battery_buck_duty",
    "load_power",
)
"""The roles :func:`table_values` reads."""


class _Stats:
    """Smallest, largest, sum and count of the values added (values that are not a number left out)."""

    def __init__(self):
        self.low, self.high, self.total, self.count = math.inf, -math.inf, 0.0, 0

    def add(self, values: np.ndarray) -> None:
        values = values[~np.isnan(values)]
        if len(values):
            self.low, self.high = min(self.low, float(values.min())), max(self.high, float(values.max()))
            self.total += float(values.sum())
            self.count += len(values)

    def range(self) -> list[float]:
        return [self.low, self.high] if self.count else [math.nan, math.nan]

    def mean(self, empty: float = math.nan) -> float:
        return self.total / self.count if self.count else empty


def table_values(steps, fuel_cell: dict | None = None, roles=None) -> dict[str, float | list[float]]:
    """This run's values of the thesis' table rows, from every step (a chunk at a time);
    ``fuel_cell``: the stack's first-law balance when it is already computed (not read again);
    ``roles``: the topology's (default the vehicle's), a row whose quantity it lacks left empty."""
    from orchestrator.results.energy_audit import fuel_cell_balance
    from orchestrator.system import vehicle_roles

    roles = roles or vehicle_roles()
    sources = {  # statistic -> (role, which values: all, conducting FC, nonzero, driving)
        "v_bus": "bus_voltage",
        "v_fc": "fc_voltage",
        "i_fc": "fc_current",
        "i_fc_bus": "fc_bus_current",
        "d_fc": "fc_duty",
        "v_bat": "battery_voltage",
        "i_bat": "battery_current",
        "i_bat_bus": "battery_bus_current",
        "boost": "battery_boost_duty",
        "buck": "battery_buck_duty",
        "soc_bat": "battery_soc",
        "soc_uc": "uc_soc",
        "efficiency": "fc_efficiency",
        "h2_flow": "h2_flow",
        "h2_stoich": "h2_stoich_flow",
        "p_load": "load_power",
        "traction": "load_power",
        "driving": "load_power",
    }
    stats = {name: _Stats() for name in sources}
    h2_used = math.nan
    records = as_records(steps)
    for chunk in records.chunks(roles.present(TABLE_ROLES)):
        f = chunk.frame.iloc[chunk.new]
        if not len(f):
            continue

        def col(role, f=f):
            return f[roles[role]].to_numpy()

        conducting = col("fc_current") > 0
        for name, role in sources.items():
            if not roles.has(role):
                continue
            values = col(role)
            if name in ("d_fc", "efficiency"):
                values = values[conducting]
            elif name in ("boost", "buck", "driving"):
                values = values[values > 0]
            elif name in ("soc_bat", "soc_uc"):
                values = 100 * values
            elif name == "traction":
                values = np.clip(values, 0.0, None)
            stats[name].add(values)
        h2_used = float(col("h2_used")[-1])
    fc = fuel_cell if fuel_cell is not None else fuel_cell_balance(records, roles=roles)
    return {
        "v_bus_v": stats["v_bus"].range(),
        "v_bus_mean_v": stats["v_bus"].mean(),
        "v_fc_v": stats["v_fc"].range(),
        "i_fc_max_a": stats["i_fc"].range()[1],
        "i_fc_bus_max_a": stats["i_fc_bus"].range()[1],
        "d_fc": stats["d_fc"].range(),
        "v_bat_v": stats["v_bat"].range(),
        "i_bat_max_a": stats["i_bat"].range()[1],
        "i_bat_bus_max_a": stats["i_bat_bus"].range()[1],
        "d_bat_boost": stats["boost"].range(),
        "d_bat_buck": stats["buck"].range(),
        "soc_bat_pct": stats["soc_bat"].range(),
        "soc_uc_pct": stats["soc_uc"].range(),
        "fc_efficiency_mean_pct": 100 * stats["efficiency"].mean(),
        "h2_flow_max_lpm": stats["h2_flow"].range()[1],
        "h2_flow_mean_lpm": stats["h2_flow"].mean(),
        "h2_stoich_max_lpm": stats["h2_stoich"].range()[1],
        "h2_stoich_mean_lpm": stats["h2_stoich"].mean(),
        "fc_lhv_efficiency_pct": 100 * fc["electric_j"] / fc["source_j"] if fc["source_j"] > 0 else math.nan,
        "p_load_mean_w": stats["p_load"].mean(),
        "p_traction_mean_w": stats["traction"].mean(),
        "p_load_driving_mean_w": stats["driving"].mean(empty=0.0),
        "h2_used_g": h2_used,
    }


def thesis_values(ems: str, battery_control: str, cycle: str) -> dict | None:
    """The thesis's published table for one combination (``orchestrator/data/thesis_results.toml``),
    or None where it published none."""
    raw = tomllib.loads(resources.files("orchestrator.data").joinpath("thesis_results.toml").read_text())
    return raw.get(ems, {}).get(battery_control, {}).get(cycle)
