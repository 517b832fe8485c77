"""Where a run's energy went, as an ADVISOR or FASTSim user reads it: the hydrogen's energy, the
stack's losses, each converter's loss, the battery's and the ultracapacitor's energy out and in
with their losses, the load split into what the wheels took (aerodynamic, rolling, inertia), what
braking gave back and the auxiliaries, and the balance of it all on the bus.

The components' figures are the first-law audit's (:mod:`orchestrator.results.energy_audit`, each
from the FMUs' own outputs); the load's split is the DriveCycle FMU's road-load model on the cycle's
own intervals (:func:`components.vehicle.interval_power_parts_w`) over the time the run simulated,
and its total is checked against the load the run drew (``load_split_residual_wh``)."""

from __future__ import annotations

import numpy as np

WH = 3600.0


def _by_component(balances: list[dict]) -> dict[str, dict]:
    return {b["component"]: b for b in balances}


def _out_and_in(balance: dict) -> tuple[float, float]:
    """A storage's energy out of and into its terminals (Wh) from its net and its throughput."""
    net, throughput = balance["terminal_j"], balance["throughput_j"]
    return (throughput + net) / 2 / WH, (throughput - net) / 2 / WH


def load_split(system, simulated_s: float, step_s: float) -> dict[str, float] | None:
    """The load's parts (Wh) of ``system``'s DriveCycle instance, with its vehicle as that instance
    is given it, over the window the run's records count: each recorded ``p_load_w`` is the mean
    over the step after its time, and the audit holds it there, so records to ``simulated_s`` hold
    the load from 0 to ``simulated_s`` (a step after the trace's end, where the car stands, its
    auxiliaries). None for a load trace (a cycle file of powers) and for a run that starts mid-cycle
    or outlasts the trace by more than a ``step_s`` step."""
    from components.parameters import dataclass_from_table, load_table
    from components.vehicle import Vehicle, interval_power_parts_w
    from orchestrator.cycles import cycle_parameter

    drive = system.component_of("DriveCycle")
    if drive is None:
        return None
    _, cycle = cycle_parameter(str(drive.parameters.get("cycle", "udds")))
    if cycle.load_w is not None:
        return None
    fields = set(Vehicle.__dataclass_fields__)
    given = {k: float(v) for k, v in drive.parameters.items() if k in fields}
    vehicle = dataclass_from_table(Vehicle, load_table("vehicle_thesis.toml"), **given)
    parts = {name: np.asarray(power) for name, power in interval_power_parts_w(cycle, vehicle).items()}
    t = np.asarray(cycle.time_s) - cycle.time_s[0]
    dt = np.diff(t)
    start = float(drive.parameters.get("start_s", 0.0))
    end = simulated_s
    beyond = max(0.0, end - t[-1])  # a step after the trace's end: standing, auxiliaries only
    if start != 0.0 or beyond > step_s + 1e-9:
        return None  # a run that starts mid-cycle or outlasts it: its split is not the cycle's
    covered = np.clip(end - t[:-1], 0.0, dt) / dt  # the share of each interval inside [0, end]
    split = {name: float(np.sum(power * dt * covered)) / WH for name, power in parts.items()}
    standing_wh = vehicle.power_scale * vehicle.aux_power_w * beyond / WH
    split["auxiliaries"] += standing_wh
    split["load"] += standing_wh
    return split


def energy_use(
    balances: list[dict], system, simulated_s: float, step_s: float, throughput_ah: float | None = None
) -> dict:
    """The table of the module text (Wh, and the battery's throughput in Ah), from the run's
    first-law audit ``balances``."""
    audit = _by_component(balances)
    use: dict = {}
    fc = audit.get("fuel cell")
    if fc is not None:
        use["hydrogen_lhv_wh"] = fc["source_j"] / WH
        use["stack_electric_wh"] = fc["electric_j"] / WH
        use["stack_heat_wh"] = fc["heat_j"] / WH
        use["stack_unreacted_h2_wh"] = fc["unreacted_j"] / WH
    losses = {}
    for name, balance in audit.items():
        if "converter" in name.lower():
            losses[name] = balance["loss_j"] / WH
    use["converter_losses_wh"] = losses
    battery = audit.get("battery")
    if battery is not None:
        out_wh, in_wh = _out_and_in(battery)
        use["battery"] = {
            "out_wh": out_wh,
            "in_wh": in_wh,
            "net_wh": battery["terminal_j"] / WH,
            "ohmic_loss_wh": battery["ohmic_j"] / WH,
            "polarisation_net_wh": battery["polarisation_j"] / WH,
            "throughput_ah": throughput_ah,
        }
    uc = audit.get("ultracapacitor")
    if uc is not None:
        out_wh, in_wh = _out_and_in(uc)
        use["ultracapacitor"] = {"out_wh": out_wh, "in_wh": in_wh, "net_wh": uc["terminal_j"] / WH}
        if "loss_j" in uc:
            use["ultracapacitor"]["loss_wh"] = uc["loss_j"] / WH
    bus = audit.get("bus")
    load_wh = bus["load_j"] / WH if bus is not None else None
    use["load_wh"] = load_wh
    split = load_split(system, simulated_s, step_s)
    use["load_split_wh"] = split
    use["load_split_residual_wh"] = split["load"] - load_wh if split is not None and load_wh is not None else None
    if fc is not None and battery is not None and load_wh is not None:
        supplied = (
            use["stack_electric_wh"] + use["battery"]["net_wh"] + use.get("ultracapacitor", {}).get("net_wh", 0.0)
        )
        use["bus_balance_residual_wh"] = supplied - sum(losses.values()) - load_wh
    return use


def energy_use_markdown(use: dict | None) -> list[str]:
    if not use or "hydrogen_lhv_wh" not in use:
        return []

    def row(what: str, wh: float | None, note: str = "") -> str:
        return f"| {what} | {'' if wh is None else f'{wh:.2f}'} | {note} |"

    lines = [
        "## Energy use",
        "",
        "Where the hydrogen's energy went (Wh; the components' figures from the first-law audit, the "
        "load's split from the drive cycle's road-load model over the simulated time).",
        "",
        "| | Wh | |",
        "|---|---|---|",
        row("hydrogen in (LHV)", use["hydrogen_lhv_wh"]),
        row("stack: electric out", use["stack_electric_wh"]),
        row("stack: heat", use["stack_heat_wh"]),
        row("stack: hydrogen purged unreacted", use["stack_unreacted_h2_wh"]),
    ]
    for name, wh in use["converter_losses_wh"].items():
        lines.append(row(f"{name} loss", wh))
    battery = use.get("battery")
    if battery:
        ah = battery.get("throughput_ah")
        lines += [
            row("battery: out", battery["out_wh"], f"throughput {ah:.2f} Ah" if ah is not None else ""),
            row("battery: in", battery["in_wh"]),
            row("battery: net out", battery["net_wh"]),
            row("battery: ohmic loss", battery["ohmic_loss_wh"]),
            row(
                "battery: polarisation branch, net",
                battery["polarisation_net_wh"],
                "the energy the RC branch took net; it gives part back, so it is no loss",
            ),
        ]
    uc = use.get("ultracapacitor")
    if uc:
        lines += [row("ultracapacitor: out", uc["out_wh"]), row("ultracapacitor: in", uc["in_wh"])]
        if "loss_wh" in uc:
            lines.append(row("ultracapacitor: ESR loss", uc["loss_wh"]))
    split = use.get("load_split_wh")
    if split:
        lines += [
            row("load: aerodynamic drag", split["aerodynamic"]),
            row("load: rolling resistance", split["rolling"]),
            row("load: inertia (accelerating)", split["inertia"]),
            row("load: regenerated by braking", split["regenerated"]),
            row("load: auxiliaries", split["auxiliaries"]),
        ]
    lines.append(row("load, net, as drawn", use["load_wh"]))
    if use.get("bus_balance_residual_wh") is not None:
        lines.append(
            row("balance on the bus", use["bus_balance_residual_wh"], "stack + storages out - converter losses - load")
        )
    return lines + [""]
