"""The thesis' claims (Sec. 4.8.3; SYSTEM.md 4), the emergent claims they imply, and the energy
audits, evaluated on every step.

The thesis' claims: the bus within 290-325 V; the battery SOC within 60-90 %; the FC current never
negative and within its 250 A rating; the battery current within -20...80 A; every duty cycle at
most 0.9; the FC working in its ohmic region (stack voltage not below the maximum operating point's
39.2 V). Most of them are *enforced*: a saturation of the design keeps them whatever the control
does, so each is reported with how long that saturation was active (the design's margin, not a
finding). The *emergent* ones the control has to earn: the bus band and the SOC floor, and the
ones added here: the bus held within +/- 2 % of 300 V for 99 % of the time, the stack's power slew
within what the EMS's 25 s filter allows, and the ultracapacitor carrying the fast part of the
load. The comparison of flc's hydrogen with rule's at equal final SOC needs two runs:
:func:`soc_corrected_hydrogen`.

Energy audit: energy delivered at the terminals of the FC stack, the battery and the
ultracapacitor equals the load's energy plus the converters' losses,

    E_fc + E_bat + E_uc = E_load + (E_fc - E_fc,bus) + (E_bat - E_bat,bus)

which holds exactly when the bus node is closed (i_uc = i_load - i_fc_bus - i_bat_bus at one bus
voltage). Its residual is what the coupling of the co-simulation loses, reported against the
cycle's traction energy (the audit closes when it is below 0.5 %). The internal losses (the
stack's, the battery's resistance, the UC's ESR) are reported beside it.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np
import pandas as pd

from orchestrator.results.energy_audit import AUDIT_SIGNALS, per_step_energy

MONITORED = AUDIT_SIGNALS + (
    "converters.i_fc_ref_a",
    "converters.i_bat_ref_a",
    "ems.i_fc_max_a",
    "ems.i_bat_max_a",
    "ems.i_bat_chg_max_a",
    "ultracapacitor.v_bus_v",
    "ultracapacitor.i_uc_a",
    "ultracapacitor.soc",
    "battery.soc",
    "battery.v_bat_v",
    "battery.p_bat_w",
    "fuel_cell.v_fc_v",
    "fuel_cell.p_fc_w",
    "fuel_cell.h2_used_g",
    "fuel_cell.h2_flow_lpm",
    "fuel_cell.efficiency",
    "converters.i_fc_a",
    "converters.i_bat_a",
    "converters.i_fc_bus_a",
    "converters.i_bat_bus_a",
    "converters.d_fc",
    "converters.d_bat_boost",
    "converters.d_bat_buck",
    "drive_cycle.p_load_w",
    "drive_cycle.i_load_a",
    "ems.p_fc_ref_w",
)
"""Signals the master records at every step for the claims, the audit and the report."""

AUDIT_TOLERANCE = 0.005
MIN_AUDIT_BASIS_J = 1e3
"""The residual is related to the traction energy, or to 1 kJ for a run with less (a standing start)."""
CLAIM_TOLERANCE = 1e-3
"""A limit counts as kept within 0.1 % of its magnitude (the inner current loops settle onto a
limit with sub-milliampere overshoot), and as active within the same margin."""
THESIS = "thesis Sec. 4.8.3"
V_BUS_REF_V = 300.0
FC_CURRENT_CAP_A = 250.0
REGULATION_BAND = 0.02
REGULATION_TIME_SHARE = 0.99
REGULATION_SOURCE = (
    "project's regulation figure: the thesis asks the bus 'stable at 300 V' (Sec. 3.1) without a "
    "band; +/- 2 % for 99 % of the time is this project's reading of 'stable'"
)
FC_SLEW_LIMIT_W_PER_S = 9000.0 / 25.0
SLEW_WINDOW_S = 1.0
FC_SLEW_SOURCE = (
    "the design's own protection of the stack: the EMS's 25 s load filter (Sec. 4.7) lets a "
    "full-scale (9 kW) step of the FC reference rise at most 9 kW / 25 s = 360 W/s; the thesis "
    "gives no slew figure"
)
FAST_LOAD_TAU_S = 1.0
FAST_LOAD_SHARE = 0.5
FAST_LOAD_SOURCE = (
    "the design's division of labour (Sec. 2.4, 4.5): the ultracapacitor, directly on the bus, "
    "takes the fast transients; here: the least-squares share of the load's power fluctuation "
    "faster than 1 s that the ultracapacitor's power follows"
)


ENFORCED, EMERGENT = "enforced", "emergent"


@dataclass(frozen=True)
class Claim:
    name: str
    holds: bool
    value: float
    """The extreme value (or the measured figure) that decides the claim."""
    time_s: float
    """When the extreme occurred (NaN for a figure over the whole run)."""
    limit: str
    kind: str = EMERGENT
    """*enforced*: a saturation or clamp of the design keeps it, so it cannot fail while that
    saturation is there; *emergent*: the control has to earn it."""
    enforced_by: str = ""
    limit_active_s: float = float("nan")
    """For an enforced claim: how long the saturation that keeps it was active (its margin)."""
    source: str = ""

    def as_dict(self) -> dict:
        return asdict(self)


def _extreme(steps: pd.DataFrame, column: str, kind: str) -> tuple[float, float]:
    values = steps[column].to_numpy()
    k = int(np.nanargmin(values) if kind == "min" else np.nanargmax(values))
    return float(values[k]), float(steps["time"].iloc[k])


def _held_time(steps: pd.DataFrame, active: np.ndarray) -> float:
    """Time during which ``active`` (per step, at the step's end) held."""
    t = steps["time"].to_numpy()
    return float(np.sum(np.diff(t)[np.asarray(active)[1:]]))


def _bound(
    steps: pd.DataFrame,
    name: str,
    column: str,
    bound: float,
    side: str,
    unit: str,
    scale: float = 1.0,
    enforced_by: str = "",
    active: np.ndarray | None = None,
    source: str = THESIS,
) -> Claim:
    v, t = _extreme(steps, column, "min" if side == ">=" else "max")
    v *= scale
    slack = CLAIM_TOLERANCE * max(abs(bound), 1.0)
    holds = v >= bound - slack if side == ">=" else v <= bound + slack
    unit = f" {unit}" if unit else ""
    if active is None and enforced_by:
        values = steps[column].to_numpy() * scale
        active = values <= bound + slack if side == ">=" else values >= bound - slack
    return Claim(
        f"{name} {side} {bound:g}{unit}",
        bool(holds),
        v,
        t,
        f"{side} {bound:g}{unit}",
        ENFORCED if enforced_by else EMERGENT,
        enforced_by,
        _held_time(steps, active) if enforced_by else float("nan"),
        source,
    )


def high_pass(t: np.ndarray, x: np.ndarray, tau_s: float) -> np.ndarray:
    """``x`` less its first-order low-pass (time constant ``tau_s``, started at ``x[0]``): the part
    faster than 1/tau, each step's coefficient from its own length. A plain loop: importing
    scipy.signal for it would cost a second of every run."""
    k = (-np.expm1(-np.diff(t) / tau_s)).tolist()
    values = np.asarray(x, dtype=float).tolist()
    low = [values[0]] if values else []
    for value, gain in zip(values[1:], k, strict=True):
        low.append(low[-1] + (value - low[-1]) * gain)
    return np.asarray(values) - np.asarray(low)


def fast_load_share(steps: pd.DataFrame, tau_s: float = FAST_LOAD_TAU_S) -> float:
    """The share of the load's fast part (faster than ``tau_s``) the ultracapacitor carries: the
    least-squares coefficient of its power on the load's, both high-passed (1: all of it)."""
    t = steps["time"].to_numpy()
    p_load = high_pass(t, steps["drive_cycle.p_load_w"].to_numpy(), tau_s)
    p_uc = high_pass(t, (steps["ultracapacitor.v_bus_v"] * steps["ultracapacitor.i_uc_a"]).to_numpy(), tau_s)
    energy = float(np.dot(p_load, p_load))
    return float(np.dot(p_uc, p_load) / energy) if energy > 0 else 1.0


def fc_power_slew(steps: pd.DataFrame, window_s: float = SLEW_WINDOW_S) -> tuple[float, float]:
    """The largest change of the stack's power over ``window_s``, per second, and when it ended."""
    t = steps["time"].to_numpy()
    p = steps["fuel_cell.p_fc_w"].to_numpy()
    later = np.searchsorted(t, t + window_s - 1e-9)
    valid = later < len(t)
    if not valid.any():
        return 0.0, float("nan")
    start = np.nonzero(valid)[0]
    rate = np.abs(p[later[valid]] - p[valid]) / (t[later[valid]] - t[valid])
    k = int(np.argmax(rate))
    return float(rate[k]), float(t[later[start[k]]])


def evaluate_claims(steps: pd.DataFrame) -> list[Claim]:
    """The thesis' claims, labelled enforced or emergent, and the emergent ones it implies."""
    at_fc_cap = steps["converters.i_fc_a"].to_numpy() >= FC_CURRENT_CAP_A * (1 - CLAIM_TOLERANCE)
    claims = [
        _bound(steps, "bus voltage", "ultracapacitor.v_bus_v", 290.0, ">=", "V"),
        _bound(steps, "bus voltage", "ultracapacitor.v_bus_v", 325.0, "<=", "V"),
    ]
    v = steps["ultracapacitor.v_bus_v"].to_numpy()
    t = steps["time"].to_numpy()
    total = float(t[-1] - t[0]) if len(t) > 1 else 0.0
    inside = _held_time(steps, np.abs(v - V_BUS_REF_V) <= REGULATION_BAND * V_BUS_REF_V)
    fraction = inside / total if total > 0 else 1.0
    claims.append(
        Claim(
            f"bus within 300 V +/- {100 * REGULATION_BAND:g} % at least {100 * REGULATION_TIME_SHARE:g} % of the time",
            fraction >= REGULATION_TIME_SHARE,
            fraction,
            float("nan"),
            f">= {REGULATION_TIME_SHARE:g}",
            source=REGULATION_SOURCE,
        )
    )
    claims += [
        _bound(steps, "battery SOC", "battery.soc", 60.0, ">=", "%", 100.0),
        _bound(
            steps,
            "battery SOC",
            "battery.soc",
            90.0,
            "<=",
            "%",
            100.0,
            enforced_by="the SOC supervisor's charging stop: no charge current at 90 %",
            active=steps["ems.i_bat_chg_max_a"].to_numpy() <= 0.0,
        ),
        _bound(
            steps,
            "FC current",
            "converters.i_fc_a",
            0.0,
            ">=",
            "A",
            enforced_by="the FC voltage loop's lower saturation (0 A) and the boost's diode",
            active=steps["converters.i_fc_a"].to_numpy() <= 0.0,
        ),
        _bound(
            steps,
            "FC current",
            "converters.i_fc_a",
            FC_CURRENT_CAP_A,
            "<=",
            "A",
            enforced_by="the EMS's current cap i_fc_limit_a (250 A) on the FC voltage loop",
            active=at_fc_cap,
        ),
        _bound(
            steps,
            "battery current",
            "converters.i_bat_a",
            -20.0,
            ">=",
            "A",
            enforced_by="the battery controller's saturation bat_ref_min_a and the EMS's charge limit",
        ),
        _bound(
            steps,
            "battery current",
            "converters.i_bat_a",
            80.0,
            "<=",
            "A",
            enforced_by="the battery controller's saturation bat_ref_max_a and the EMS's discharge limit",
        ),
    ]
    for column in ("converters.d_fc", "converters.d_bat_boost", "converters.d_bat_buck"):
        claims.append(
            _bound(
                steps,
                column.split(".")[1],
                column,
                0.9,
                "<=",
                "",
                enforced_by="the converters' duty clamp duty_max (0.9)",
            )
        )
    claims.append(
        _bound(
            steps,
            "FC voltage (ohmic region)",
            "fuel_cell.v_fc_v",
            39.2,
            ">=",
            "V",
            enforced_by="the 250 A cap: the polarisation curve reaches 39.2 V only at the 320 A "
            "maximum operating point",
            active=at_fc_cap,
        )
    )
    slew, when = fc_power_slew(steps)
    claims.append(
        Claim(
            f"FC power slew <= {FC_SLEW_LIMIT_W_PER_S:g} W/s over {SLEW_WINDOW_S:g} s",
            slew <= FC_SLEW_LIMIT_W_PER_S,
            slew,
            when,
            f"<= {FC_SLEW_LIMIT_W_PER_S:g} W/s",
            source=FC_SLEW_SOURCE,
        )
    )
    share = fast_load_share(steps)
    claims.append(
        Claim(
            f"ultracapacitor carries >= {100 * FAST_LOAD_SHARE:g} % of the load faster than {FAST_LOAD_TAU_S:g} s",
            share >= FAST_LOAD_SHARE,
            share,
            float("nan"),
            f">= {FAST_LOAD_SHARE:g}",
            source=FAST_LOAD_SOURCE,
        )
    )
    return claims


def _integral(time_s: np.ndarray, power_w: np.ndarray) -> float:
    """Energy of a per-step power with each value held over the step that ends at its time."""
    return float(np.sum(per_step_energy(time_s, power_w)))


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
    return {
        **e,
        "converter_losses_j": converter_losses,
        "traction_energy_j": traction,
        "sources_j": sources,
        "residual_j": residual,
        "residual_fraction_of_traction": relative,
        "closes": bool(abs(relative) <= AUDIT_TOLERANCE),
        "tolerance": AUDIT_TOLERANCE,
        "h2_used_g": h2_g,
        "h2_lhv_energy_j": h2_g / 2.01588 * 241.83e3,
    }


def charge_deficit_j(soc_start: float, soc_end: float, v_oc_mean_v: float) -> float:
    """The energy the battery gave net between two SOCs, ``(SOC_0 - SOC_end) * Q_max * mean V_oc``
    (the shipped pack's capacity)."""
    from components.battery import BatteryDatasheet, extract_constants

    q_max_ah = extract_constants(BatteryDatasheet.default()).q_max_ah
    return (soc_start - soc_end) * q_max_ah * 3600.0 * v_oc_mean_v


def hydrogen_for_energy_g(energy_j: float, chain_efficiency: float) -> float:
    """The hydrogen (g) whose LHV, through ``chain_efficiency``, is ``energy_j``."""
    from components.constants import H2_LHV_J_PER_MOL, H2_MOLAR_MASS_G_PER_MOL

    if not chain_efficiency > 0:
        return float("nan")
    return energy_j / chain_efficiency / H2_LHV_J_PER_MOL * H2_MOLAR_MASS_G_PER_MOL


def soc_corrected_hydrogen(steps: pd.DataFrame, balances: list[dict] | None = None) -> dict:
    """The run's hydrogen corrected to the battery's starting charge: the energy the battery gave
    (or took) net, ``(SOC_0 - SOC_end) * Q_max * mean V_oc``, converted to the hydrogen the fuel
    cell would have spent to put it back, through the run's own mean stack efficiency (LHV), FC
    converter efficiency and BAT converter charging efficiency (from the first-law audit). A run
    that ends with more charge is credited with the hydrogen that charge cost. ``balances``: the
    run's first-law audit when it is already computed."""
    from orchestrator.results.energy_audit import first_law_audit

    soc = steps["battery.soc"].to_numpy()
    deficit_j = charge_deficit_j(soc[0], soc[-1], float(steps["battery.v_oc_v"].mean()))
    audit = {b["component"]: b for b in (balances if balances is not None else first_law_audit(steps))}
    fc, fc_conv, bat_conv = audit["fuel cell"], audit["FC converter"], audit["BAT converter"]
    stack = fc["electric_j"] / fc["source_j"] if fc["source_j"] > 0 else 0.0
    conv = fc_conv["output_j"] / fc_conv["source_j"] if fc_conv["source_j"] > 0 else 0.0
    charging = bat_conv.get("phases", {}).get("charging", {})
    charge = charging["source_j"] / charging["output_j"] if charging.get("output_j") else 1.0
    chain = stack * conv * charge
    h2_g = float(steps["fuel_cell.h2_used_g"].iloc[-1] - steps["fuel_cell.h2_used_g"].iloc[0])
    correction_g = hydrogen_for_energy_g(deficit_j, chain)
    return {
        "h2_used_g": h2_g,
        "battery_deficit_j": float(deficit_j),
        "chain_efficiency": float(chain),
        "correction_g": float(correction_g),
        "h2_soc_corrected_g": float(h2_g + correction_g),
    }


def hydrogen_claim(flc: dict, rule: dict, cycle: str) -> Claim:
    """flc uses less SOC-corrected hydrogen than rule on ``cycle`` (both from
    :func:`soc_corrected_hydrogen`)."""
    a, b = flc["h2_soc_corrected_g"], rule["h2_soc_corrected_g"]
    return Claim(
        f"flc uses less SOC-corrected hydrogen than rule on {cycle}",
        bool(a < b),
        a / b if b else math.nan,
        float("nan"),
        "flc / rule < 1",
        EMERGENT,
        source="thesis Sec. 4.7 (the FLC shares the load so the fuel cell uses less hydrogen); the rule "
        "baseline is this project's thermostat strategy",
    )


AUDIT = "audit"
THESIS_CLAIMS = 13
"""The thesis' own claims come first in :func:`evaluate_claims`' list (with the bus audit): 12
ranges and the energy balance."""


def audit_claim(audit: dict) -> Claim:
    return Claim(
        "energy audit closes within 0.5 % of traction energy",
        audit["closes"],
        audit["residual_fraction_of_traction"],
        float("nan"),
        "|residual| <= 0.5 %",
        AUDIT,
        source="the bus's energy balance (Kirchhoff's current law at one voltage)",
    )


def first_law_claim(balances: list[dict]) -> Claim:
    failing = [b["component"] for b in balances if not b["closes"]]
    worst = max(balances, key=lambda b: abs(b.get("worst_fraction", b["residual_fraction"])) / b["tolerance"])
    return Claim(
        "first-law balance closes for every component",
        not failing,
        worst.get("worst_fraction", worst["residual_fraction"]),
        float("nan"),
        "each |residual| within its tolerance" + (f" (fails: {', '.join(failing)})" if failing else ""),
        AUDIT,
        source=f"orchestrator/results/energy_audit.py; largest relative residual: {worst['component']}",
    )


def claims_summary(steps: pd.DataFrame) -> dict:
    """``claims`` (as dicts: the thesis' first, then the added emergent ones, then the first-law
    audit), ``energy_audit`` (the bus's), ``first_law_audit`` (per component), the counts by kind,
    and ``all_claims_hold``, as summary.json holds them."""
    from orchestrator.results.energy_audit import first_law_audit

    claims = evaluate_claims(steps)
    audit = energy_audit(steps)
    balances = first_law_audit(steps)
    thesis = [c for c in claims if not c.source or c.source == THESIS] + [audit_claim(audit)]
    added = [c for c in claims if c.source and c.source != THESIS] + [first_law_claim(balances)]
    ordered = thesis + added
    counts = {}
    for group, members in (("thesis", thesis), ("added", added)):
        for kind in (ENFORCED, EMERGENT, AUDIT):
            chosen = [c for c in members if c.kind == kind]
            if chosen:
                counts[f"{group}_{kind}"] = {"hold": sum(c.holds for c in chosen), "of": len(chosen)}
    return {
        "claims": [c.as_dict() for c in ordered],
        "energy_audit": audit,
        "first_law_audit": balances,
        "claim_counts": counts,
        "thesis_claims_hold": all(c.holds for c in thesis),
        "all_claims_hold": all(c.holds for c in ordered),
    }
