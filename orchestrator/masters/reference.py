"""The in-process reference: the same component models without FMI, the bus solved exactly.

Each step (of a fine step, 1 ms by default) runs the EMS, the converter pair, the fuel cell and the
battery in the co-simulation's order, then solves the bus node implicitly: the bus voltage v at the
end of the step satisfies

    v = V_oc(Q - h * i_uc) - ESR * i_uc,   i_uc = p_load / v - i_fc_bus - i_bat_bus

(Newton on v), so the load current, the ultracapacitor current and the bus voltage agree exactly,
with no delay between them. Co-simulation runs are judged by their difference to this reference,
and the ratio of their wall times to this model's at the same step is the cost of going through
FMI.

The parameters are the components' defaults with the same selectors (cycle, EMS strategy, battery
controller) and overrides as the system description.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np
import pandas as pd

from components.battery import Battery, BatteryDatasheet
from components.converters import ConverterDatasheet, ConverterInputs, ConverterPair, load_preset
from components.drive_cycle import load_cycle
from components.ems.strategies import EmsParameters, EnergyManager
from components.fuel_cell import FuelCell, FuelCellDatasheet
from components.ultracapacitor import Ultracapacitor, UltracapacitorDatasheet, open_circuit_voltage
from components.vehicle import LoadProfile, Vehicle, load_vehicle
from orchestrator.system import SystemDescription

SIGNALS = (
    "ultracapacitor.v_bus_v",
    "ultracapacitor.i_uc_a",
    "ultracapacitor.soc",
    "battery.soc",
    "battery.v_bat_v",
    "fuel_cell.v_fc_v",
    "fuel_cell.h2_used_g",
    "fuel_cell.h2_flow_lpm",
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


@dataclass
class ReferenceResult:
    steps: pd.DataFrame
    wall_time_s: float
    step_s: float


def _split(params: dict, cls) -> dict:
    fields = cls.__dataclass_fields__
    return {k: v for k, v in params.items() if k in fields}


def build_models(system: SystemDescription):
    """Component models with the parameters of the system description's instances."""
    p = {c.name: dict(c.parameters) for c in system.components}
    fc = FuelCell(FuelCellDatasheet.default(**_split(p["fuel_cell"], FuelCellDatasheet)))
    bat = Battery(BatteryDatasheet.default(**_split(p["battery"], BatteryDatasheet)))
    uc = Ultracapacitor(UltracapacitorDatasheet.default(**_split(p["ultracapacitor"], UltracapacitorDatasheet)))
    conv_params = dict(p["converters"])
    if conv_params.get("preset"):
        conv_params.update(load_preset(conv_params["preset"]))
    conv = ConverterPair(
        ConverterDatasheet.default(**_split(conv_params, ConverterDatasheet)),
        {
            k: v
            for k, v in conv_params.items()
            if k not in ConverterDatasheet.__dataclass_fields__
            and k not in ("battery_control", "mother_wavelet", "preset")
        },
        battery_control=conv_params.get("battery_control", "wnn_pi"),
        mother_wavelet=conv_params.get("mother_wavelet", "mexican_hat"),
    )
    ems_params = p["ems"]
    ems = EnergyManager(
        EmsParameters.default(**_split(ems_params, EmsParameters)), strategy=ems_params.get("strategy", "flc")
    )
    dc = p["drive_cycle"]
    vehicle = load_vehicle("thesis")
    vehicle = dataclasses.replace(vehicle, **_split(dc, Vehicle))
    profile = LoadProfile(load_cycle(dc.get("cycle", "udds")), vehicle, dc.get("after_end", "stop"))
    return fc, bat, uc, conv, ems, profile


def run_reference(
    system: SystemDescription, step_s: float = 1e-3, stop_time_s: float | None = None, record_every: int = 1
) -> ReferenceResult:
    fc, bat, uc, conv, ems, profile = build_models(system)
    h = step_s
    stop = profile.cycle.duration_s if stop_time_s is None else stop_time_s
    n = int(round(stop / h))
    sf, sb, su = fc.initial_state(), bat.initial_state(), uc.initial_state()
    sc = conv.initial_state()
    soc = 1.0 - sb.it_ah / bat.constants.q_max_ah
    se = ems.initial_state(profile.mean_power_w(0.0, 0.0), soc)
    fco, bo, uo = fc.outputs(sf, 0.0), bat.outputs(sb, 0.0), uc.outputs(su, 0.0)
    v_bus, v_fc, v_bat = uo.v_bus_v, fco.v_fc_v, bo.v_bat_v
    esr = uc.datasheet.esr_ohm
    c = uc.constants
    rows = np.zeros((n // record_every + 1, len(SIGNALS)))
    times = np.zeros(n // record_every + 1)
    p_load = profile.mean_power_w(0.0, h)
    co = None
    i_uc = 0.0
    started = time.perf_counter()

    def record(row: int, t: float):
        times[row] = t
        rows[row] = (
            v_bus,
            i_uc,
            uo.soc,
            bo.soc,
            v_bat,
            v_fc,
            sf.h2_used_g,
            fco.h2_flow_lpm,
            co.i_fc_a if co else 0.0,
            co.i_bat_a if co else 0.0,
            co.i_fc_bus_a if co else 0.0,
            co.i_bat_bus_a if co else 0.0,
            co.d_fc if co else 0.0,
            co.d_bat_boost if co else 0.0,
            co.d_bat_buck if co else 0.0,
            p_load,
            p_load / v_bus,
            eo.p_fc_ref_w,
        )

    eo = ems.outputs(se, bo.soc, v_fc)
    record(0, 0.0)
    for k in range(n):
        t = k * h
        p_load = profile.mean_power_w(t, t + h)
        ems.step(se, p_load, bo.soc, h)
        eo = ems.outputs(se, bo.soc, v_fc)
        co = conv.step(sc, ConverterInputs(v_bus, v_fc, v_bat, eo.i_fc_max_a, eo.i_bat_max_a, eo.i_bat_chg_max_a), h)
        fc.step(sf, co.i_fc_a, h)
        fco = fc.outputs(sf, co.i_fc_a)
        bat.step(sb, co.i_bat_a, h)
        bo = bat.outputs(sb, co.i_bat_a)
        v_fc, v_bat = fco.v_fc_v, bo.v_bat_v
        i_conv = co.i_fc_bus_a + co.i_bat_bus_a
        v = v_bus
        for _ in range(4):  # Newton on the implicit bus equation
            i_uc = p_load / v - i_conv
            q = su.q_c - h * i_uc
            f = open_circuit_voltage(c, q) - esr * i_uc - v
            dvoc_dq = c.alpha_v_per_c + c.beta_v * c.lambda_per_c / np.sqrt(1 + (c.lambda_per_c * q) ** 2)
            df = (dvoc_dq * h + esr) * p_load / (v * v) - 1.0
            v -= f / df
        i_uc = p_load / v - i_conv
        uc.step(su, i_uc, h)
        uo = uc.outputs(su, i_uc)
        v_bus = uo.v_bus_v
        if (k + 1) % record_every == 0:
            record((k + 1) // record_every, t + h)
    wall = time.perf_counter() - started
    frame = pd.DataFrame(rows, columns=list(SIGNALS))
    frame.insert(0, "time", times)
    return ReferenceResult(frame, wall, h)
