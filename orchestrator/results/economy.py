"""What a run cost the car: distance, hydrogen and fuel economy, the sources' wear and the running
cost per 100 km it adds up to."""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass
from importlib import resources

from orchestrator.results.records import as_records, column_mean, first_and_last
from orchestrator.roles import Roles

KM_PER_MILE = 1.609344
KG_H2_PER_GGE = 1.0
"""One kilogram of hydrogen is one gallon of gasoline equivalent (the US EPA's convention, 33.7 kWh)."""


def fuel_economy(
    steps, interval, balances: list[dict] | None = None, roles: Roles | None = None, q_max_ah: float | None = None
) -> dict:
    """What ADVISOR and FASTSim users read first: distance, hydrogen (as used and corrected to the
    starting SOC, ``q_max_ah`` the run's pack capacity), the SOC's change, km per kg of H2 and miles
    per gallon of gasoline equivalent."""
    from orchestrator.system import vehicle_roles

    roles = roles or vehicle_roles()
    distance_m = 0.0
    interval = as_records(interval)
    speed = roles["speed"]
    if speed in interval:
        for chunk in interval.chunks([speed]):
            t, v = chunk["time"], chunk[speed]
            distance_m += float(((v[1:] + v[:-1]) / 2 * (t[1:] - t[:-1])).sum())
    distance_km = distance_m / 1e3
    h2 = soc_corrected_hydrogen(steps, balances, roles, q_max_ah)
    (soc_start,), (soc_end,) = first_and_last(steps, [roles["battery_soc"]])

    def per_kg(grams):
        return distance_km / (grams / 1e3) if grams > 0 else float("nan")

    return {
        "distance_km": distance_km,
        "h2_used_g": h2["h2_used_g"],
        "h2_soc_corrected_g": h2["h2_soc_corrected_g"],
        "delta_soc_pp": float(100 * (soc_end - soc_start)),
        "km_per_kg_h2": per_kg(h2["h2_used_g"]),
        "km_per_kg_h2_soc_corrected": per_kg(h2["h2_soc_corrected_g"]),
        "mpgge_soc_corrected": per_kg(h2["h2_soc_corrected_g"]) / KM_PER_MILE * KG_H2_PER_GGE,
    }


def economy_and_cost(steps, interval, balances: list[dict], roles: Roles, sources, demand=None) -> dict:
    """What a run cost, in one pass: ``economy`` (:func:`fuel_economy`, with the car and load it is
    of, :func:`load_basis`, when the run's ``demand`` check is given), ``wear`` and
    ``running_cost`` (:func:`wear_and_cost`, priced with the ratings of the run's ``sources``,
    :class:`orchestrator.sources.Sources`)."""
    economy = fuel_economy(steps, interval, balances, roles, sources.pack_q_max_ah)
    if demand is not None:
        economy["load"] = load_basis(demand)
    wear, running_cost = wear_and_cost(interval, economy, roles, sources.ratings)
    return {"economy": economy, "wear": wear, "running_cost": running_cost}


def charge_deficit_j(soc_start: float, soc_end: float, v_oc_mean_v: float, q_max_ah: float | None = None) -> float:
    """The energy the battery gave net between two SOCs, ``(SOC_0 - SOC_end) * Q_max * mean V_oc``
    (``q_max_ah``: the run's pack, :attr:`orchestrator.sources.Sources.pack_q_max_ah`; None: the
    shipped pack's)."""
    if q_max_ah is None:
        from components.battery import BatteryDatasheet, extract_constants

        q_max_ah = extract_constants(BatteryDatasheet.default()).q_max_ah
    return (soc_start - soc_end) * q_max_ah * 3600.0 * v_oc_mean_v


def hydrogen_for_energy_g(energy_j: float, chain_efficiency: float) -> float:
    """The hydrogen (g) whose LHV, through ``chain_efficiency``, is ``energy_j``."""
    from components.constants import H2_LHV_J_PER_MOL, H2_MOLAR_MASS_G_PER_MOL

    if not chain_efficiency > 0:
        return float("nan")
    return energy_j / chain_efficiency / H2_LHV_J_PER_MOL * H2_MOLAR_MASS_G_PER_MOL


def soc_corrected_hydrogen(
    steps, balances: list[dict] | None = None, roles: Roles | None = None, q_max_ah: float | None = None
) -> dict:
    """The run's hydrogen corrected to the battery's starting charge: the energy the battery gave
    (or took) net, ``(SOC_0 - SOC_end) * Q_max * mean V_oc``, converted to the hydrogen the fuel
    cell would have spent to put it back, through the run's own mean stack efficiency (LHV), FC
    converter efficiency and BAT converter charging efficiency (from the first-law audit). A run
    that ends with more charge is credited with the hydrogen that charge cost. ``balances``: the
    run's first-law audit when it is already computed. Where the battery sits on the bus (no BAT
    converter) its charge costs no converter loss. ``q_max_ah``: the run's pack capacity
    (:func:`charge_deficit_j`)."""
    from orchestrator.results.energy_audit import first_law_audit
    from orchestrator.system import vehicle_roles

    roles = roles or vehicle_roles()
    ends = first_and_last(steps, [roles["battery_soc"], roles["h2_used"]])
    (soc_start, h2_start), (soc_end, h2_end) = ends
    v_oc_mean_v = column_mean(steps, roles["battery_open_circuit_voltage"])
    deficit_j = charge_deficit_j(soc_start, soc_end, v_oc_mean_v, q_max_ah)
    given = balances if balances is not None else first_law_audit(steps, roles=roles)
    audit = {b["component"]: b for b in given}
    fc, fc_conv, bat_conv = audit["fuel cell"], audit["FC converter"], audit.get("BAT converter", {})
    stack = fc["electric_j"] / fc["source_j"] if fc["source_j"] > 0 else 0.0
    conv = fc_conv["output_j"] / fc_conv["source_j"] if fc_conv["source_j"] > 0 else 0.0
    charging = bat_conv.get("phases", {}).get("charging", {})
    charge = charging["source_j"] / charging["output_j"] if charging.get("output_j") else 1.0
    chain = stack * conv * charge
    h2_g = float(h2_end - h2_start)
    correction_g = hydrogen_for_energy_g(deficit_j, chain)
    return {
        "h2_used_g": h2_g,
        "battery_deficit_j": float(deficit_j),
        "chain_efficiency": float(chain),
        "correction_g": float(correction_g),
        "h2_soc_corrected_g": float(h2_g + correction_g),
    }


def load_basis(demand) -> dict:
    """What car and load the economy is of (from the run's
    :class:`~orchestrator.results.demand.DemandCheck`): its mass, drag area and power scale, the
    cycle's peak as run and as the unscaled car would draw it, and whether the sources could carry
    the unscaled car (their sustained rating against its peak) or why its economy is not given."""
    unscaled_peak_w = demand.peak_demand_w / demand.power_scale
    carried = unscaled_peak_w <= demand.sustained_rating_w
    return {
        "mass_kg": demand.mass_kg,
        "drag_area_m2": demand.drag_area_m2,
        "power_scale": demand.power_scale,
        "peak_w": demand.peak_demand_w,
        "unscaled_peak_w": unscaled_peak_w,
        "sustained_rating_w": demand.sustained_rating_w,
        "unscaled_car": (
            "the sources' sustained rating carries the unscaled car: --set drive_cycle.power_scale=1 runs it"
            if carried
            else (
                f"not simulated: the unscaled car would draw {unscaled_peak_w / 1e3:.1f} kW at its peak, "
                f"{unscaled_peak_w / demand.sustained_rating_w:.1f} times the sources' sustained "
                f"{demand.sustained_rating_w / 1e3:.1f} kW"
            )
        )
        if demand.power_scale != 1.0
        else "this is the unscaled car",
    }


WEAR_ROLES = (
    "fc_life_used",
    "fc_voltage_decay",
    "fc_cell_voltage_loss",
    "fc_starts",
    "fc_load_change_cycles",
    "fc_low_power_time",
    "fc_high_power_time",
    "battery_life_used",
    "battery_capacity_fade",
    "battery_throughput",
)
"""The sources' accumulated wear (their FMUs' outputs), read at the end of a run."""


@dataclass(frozen=True)
class Prices:
    """What hydrogen, a stack and a pack cost (``orchestrator/data/prices.toml``, each with its source)."""

    h2_usd_per_kg: float
    stack_usd_per_kw: float
    pack_usd_per_kwh: float

    @classmethod
    def default(cls, **overrides: float) -> Prices:
        """The shipped prices, any of them replaced by keyword; a price that is not a finite,
        non-negative number is refused naming it."""
        raw = tomllib.loads(resources.files("orchestrator.data").joinpath(PRICES_FILE).read_text())
        values = {name: entry["value"] for name, entry in raw["parameters"].items()}
        unknown = set(overrides) - set(values)
        if unknown:
            raise ValueError(f"price '{sorted(unknown)[0]}': not one of {', '.join(values)}")
        values.update(overrides)
        for name, value in values.items():
            if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value) or value < 0:
                raise ValueError(f"price '{name}' = {value!r}: a finite, non-negative number is needed")
        return cls(**values)

    @property
    def h2_g_per_usd(self) -> float:
        """The hydrogen a dollar buys: the weight (g/USD) at which a cost in dollars and in grams of
        hydrogen add up to the running cost."""
        return 1000.0 / self.h2_usd_per_kg


PRICES_FILE = "prices.toml"


def wear_and_cost(interval, economy: dict, roles: Roles, ratings: dict[str, float], prices: Prices | None = None):
    """``(wear, running_cost)`` of a run: the sources' accumulated wear at its end, and the cost
    per 100 km split into hydrogen (SOC-corrected, as the economy), stack wear and pack wear, with
    the lives of stack and pack projected at this run's usage (hours of operation and km). A
    topology without a stack or a pack has none of its terms; None when no wear was recorded."""
    prices = prices or Prices.default()
    present = [roles[r] for r in WEAR_ROLES if roles.has(r) and roles[r] in interval]
    if not present:
        return None, None
    _, last = first_and_last(interval, present)
    by_role = {r: last[present.index(roles[r])] for r in WEAR_ROLES if roles.has(r) and roles[r] in present}
    wear = {
        name: float(by_role[role])
        for role, name in (
            ("fc_voltage_decay", "stack_voltage_decay_pct"),
            ("fc_cell_voltage_loss", "stack_cell_voltage_loss_v"),
            ("fc_life_used", "stack_life_used"),
            ("fc_starts", "stack_starts"),
            ("fc_load_change_cycles", "stack_load_change_cycles"),
            ("fc_low_power_time", "stack_low_power_time_s"),
            ("fc_high_power_time", "stack_high_power_time_s"),
            ("battery_capacity_fade", "pack_capacity_fade_pct"),
            ("battery_life_used", "pack_life_used"),
            ("battery_throughput", "pack_throughput_ah"),
        )
        if role in by_role
    }
    t_start, t_end = as_records(interval).time_span()
    hours = (t_end - t_start) / 3600.0
    km = economy["distance_km"]
    per_100_km = 100.0 / km if km > 0 else float("nan")
    usd = {"h2_usd": economy["h2_soc_corrected_g"] / 1e3 * prices.h2_usd_per_kg}
    if "stack_life_used" in wear and "stack_kw" in ratings:
        usd["stack_wear_usd"] = wear["stack_life_used"] * ratings["stack_kw"] * prices.stack_usd_per_kw
    if "pack_life_used" in wear and "pack_kwh" in ratings:
        usd["pack_wear_usd"] = wear["pack_life_used"] * ratings["pack_kwh"] * prices.pack_usd_per_kwh
    cost = {
        **{k.replace("_usd", "_usd_per_100km"): v * per_100_km for k, v in usd.items()},
        "total_usd_per_100km": sum(usd.values()) * per_100_km,
        "prices": dataclasses.asdict(prices),
        "ratings": ratings,
    }
    for part, used in (("stack", wear.get("stack_life_used")), ("pack", wear.get("pack_life_used"))):
        if used is not None:
            cost[f"{part}_life_h"] = hours / used if used > 0 else float("inf")
            cost[f"{part}_life_km"] = km / used if used > 0 else float("inf")
    return wear, cost
