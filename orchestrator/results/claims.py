"""The thesis' claims (Sec. 4.8.3; SYSTEM.md 4) and the energy audit, evaluated on every step.

Claims: the bus within 290-325 V; the battery SOC within 60-90 %; the FC current never negative and
within its 250 A rating; the battery current within -20...80 A; every duty cycle at most 0.9; the FC
working in its ohmic region (stack voltage not below the maximum operating point's 39.2 V).

Energy audit: energy delivered at the terminals of the FC stack, the battery and the
ultracapacitor equals the load's energy plus the converters' losses,

    E_fc + E_bat + E_uc = E_load + (E_fc - E_fc,bus) + (E_bat - E_bat,bus)

which holds exactly when the bus node is closed (i_uc = i_load - i_fc_bus - i_bat_bus at one bus
voltage). Its residual is what the coupling of the co-simulation loses, reported against the
cycle's traction energy (the audit closes when it is below 0.5 %). The internal losses (the
stack's, the battery's resistance, the UC's ESR) are reported beside it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd

MONITORED = (
    "ultracapacitor.v_bus_v", "ultracapacitor.i_uc_a", "ultracapacitor.soc", "battery.soc",
    "battery.v_bat_v", "battery.p_bat_w", "fuel_cell.v_fc_v", "fuel_cell.p_fc_w",
    "fuel_cell.h2_used_g", "fuel_cell.h2_flow_lpm", "fuel_cell.efficiency", "converters.i_fc_a",
    "converters.i_bat_a", "converters.i_fc_bus_a", "converters.i_bat_bus_a", "converters.d_fc",
    "converters.d_bat_boost", "converters.d_bat_buck", "drive_cycle.p_load_w", "drive_cycle.i_load_a",
    "ems.p_fc_ref_w",
)
"""Signals the master records at every step for the claims, the audit and the report."""

AUDIT_TOLERANCE = 0.005
MIN_AUDIT_BASIS_J = 1e3
"""The residual is related to the traction energy, or to 1 kJ for a run with less (a standing start)."""
CLAIM_TOLERANCE = 1e-3
"""A limit counts as kept within 0.1 % of its magnitude (the inner current loops settle onto a
limit with sub-milliampere overshoot)."""


@dataclass(frozen=True)
class Claim:
    name: str
    holds: bool
    value: float
    """The extreme value that decides the claim."""
    time_s: float
    """When the extreme occurred."""
    limit: str

    def as_dict(self) -> dict:
        return asdict(self)


def _extreme(steps: pd.DataFrame, column: str, kind: str) -> tuple[float, float]:
    values = steps[column].to_numpy()
    k = int(np.nanargmin(values) if kind == "min" else np.nanargmax(values))
    return float(values[k]), float(steps["time"].iloc[k])


def _range_claims(steps: pd.DataFrame, name: str, column: str, low: float | None, high: float | None,
                  unit: str, scale: float = 1.0) -> list[Claim]:
    claims = []
    unit = f" {unit}" if unit else ""
    if low is not None:
        v, t = _extreme(steps, column, "min")
        slack = CLAIM_TOLERANCE * max(abs(low), 1.0)
        claims.append(Claim(f"{name} >= {low:g}{unit}", v * scale >= low - slack, v * scale, t,
                            f">= {low:g}{unit}"))
    if high is not None:
        v, t = _extreme(steps, column, "max")
        slack = CLAIM_TOLERANCE * max(abs(high), 1.0)
        claims.append(Claim(f"{name} <= {high:g}{unit}", v * scale <= high + slack, v * scale, t,
                            f"<= {high:g}{unit}"))
    return claims


def evaluate_claims(steps: pd.DataFrame) -> list[Claim]:
    claims = []
    claims += _range_claims(steps, "bus voltage", "ultracapacitor.v_bus_v", 290.0, 325.0, "V")
    claims += _range_claims(steps, "battery SOC", "battery.soc", 60.0, 90.0, "%", 100.0)
    claims += _range_claims(steps, "FC current", "converters.i_fc_a", 0.0, 250.0, "A")
    claims += _range_claims(steps, "battery current", "converters.i_bat_a", -20.0, 80.0, "A")
    for column in ("converters.d_fc", "converters.d_bat_boost", "converters.d_bat_buck"):
        claims += _range_claims(steps, column.split(".")[1], column, None, 0.9, "")
    claims += _range_claims(steps, "FC voltage (ohmic region)", "fuel_cell.v_fc_v", 39.2, None, "V")
    return claims


def _integral(time_s: np.ndarray, power_w: np.ndarray) -> float:
    """Energy of a per-step power with each value held over the step that ends at its time."""
    return float(np.sum(power_w[1:] * np.diff(time_s)))


def energy_audit(steps: pd.DataFrame) -> dict:
    t = steps["time"].to_numpy()
    v_bus = steps["ultracapacitor.v_bus_v"].to_numpy()
    e = {
        "fc_stack_j": _integral(t, steps["fuel_cell.v_fc_v"].to_numpy() * steps["converters.i_fc_a"].to_numpy()),
        "battery_j": _integral(t, steps["battery.v_bat_v"].to_numpy() * steps["converters.i_bat_a"].to_numpy()),
        "ultracapacitor_j": _integral(t, v_bus * steps["ultracapacitor.i_uc_a"].to_numpy()),
        "fc_bus_j": _integral(t, v_bus * steps["converters.i_fc_bus_a"].to_numpy()),
        "battery_bus_j": _integral(t, v_bus * steps["converters.i_bat_bus_a"].to_numpy()),
        "load_j": _integral(t, v_bus * steps["drive_cycle.i_load_a"].to_numpy()),
    }
    p_load = steps["drive_cycle.p_load_w"].to_numpy()
    traction = _integral(t, np.clip(p_load, 0.0, None))
    sources = e["fc_stack_j"] + e["battery_j"] + e["ultracapacitor_j"]
    converter_losses = (e["fc_stack_j"] - e["fc_bus_j"]) + (e["battery_j"] - e["battery_bus_j"])
    residual = sources - e["load_j"] - converter_losses
    relative = residual / max(traction, MIN_AUDIT_BASIS_J)
    h2_g = float(steps["fuel_cell.h2_used_g"].iloc[-1])
    return {**e, "converter_losses_j": converter_losses, "traction_energy_j": traction,
            "sources_j": sources, "residual_j": residual, "residual_fraction_of_traction": relative,
            "closes": bool(abs(relative) <= AUDIT_TOLERANCE), "tolerance": AUDIT_TOLERANCE,
            "h2_used_g": h2_g, "h2_lhv_energy_j": h2_g / 2.01588 * 241.83e3}


def audit_claim(audit: dict) -> Claim:
    return Claim("energy audit closes within 0.5 % of traction energy", audit["closes"],
                 audit["residual_fraction_of_traction"], float("nan"), "|residual| <= 0.5 %")


def claims_summary(steps: pd.DataFrame) -> dict:
    """``claims`` (as dicts, the audit's last), ``energy_audit`` and ``all_claims_hold`` of a run's
    per-step table, as summary.json holds them."""
    claims = evaluate_claims(steps)
    audit = energy_audit(steps)
    claims.append(audit_claim(audit))
    return {"claims": [c.as_dict() for c in claims], "energy_audit": audit,
            "all_claims_hold": all(c.holds for c in claims)}
