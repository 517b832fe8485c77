"""``python -m orchestrator deviations``: each departure from the thesis measured
(``orchestrator/data/deviations.toml``; the table goes to ``docs/deviations.md``).

- **The FC converter's loop**: the design (FC loop 5 V above the battery's) against the thesis's
  (``converters.preset = "thesis_fc_loop"``: one 300 V reference, a 16.5 A floor) on UDDS, FTP and
  OCC, beside Tables IV-14/15 (FLC with WNN-PI): bus range, FC current and voltage range, SOC range,
  hydrogen.
- **The load current**: P / v_bus (the design) against P / 300 V (the thesis's injection) on UDDS.
- **An auxiliary load** of 0, 0.5 and 1 kW at the bus, for the design's and the calibrated FLC
  sets, on UDDS, beside the thesis's SOC range and mean stoichiometric H2 flow (Table IV-14).

Every case is one co-simulation at the default step with the FLC EMS and the WNN-PI preset; the
cases run in worker processes.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pandas as pd

from components.drive_cycle import THESIS_CYCLES

AUX_AT_BUS_W = (0.0, 500.0, 1000.0)
THESIS_UDDS_H2_MEAN_LPM = 23.98
"""Thesis Table IV-14 (UDDS, FLC): mean H2 flow, read as stoichiometric normal litres per minute."""


def cases() -> list[dict]:
    from components.vehicle import load_vehicle

    scale = load_vehicle().power_scale
    out = []
    for cycle in THESIS_CYCLES:
        for loop, overrides in (("design", {}), ("thesis_fc_loop", {"converters.preset": "thesis_fc_loop"})):
            out.append({"study": "fc_loop", "cycle": cycle, "case": loop, "overrides": overrides})
    for basis, volts in (("P / v_bus", 0.0), ("P / 300 V", 300.0)):
        out.append(
            {
                "study": "load_current",
                "cycle": "udds",
                "case": basis,
                "overrides": {"drive_cycle.load_voltage_v": volts},
            }
        )
    for sets in ("design", "calibrated"):
        for aux in AUX_AT_BUS_W:
            overrides = {"drive_cycle.aux_power_w": aux / scale}
            if sets == "calibrated":
                overrides["ems.fuzzy_rules_file"] = "calibrated"
            out.append(
                {"study": "aux_load", "cycle": "udds", "case": f"{sets} sets, aux {aux:g} W", "overrides": overrides}
            )
    return out


def measure_case(fmu_dir: str, case: dict, step_s: float | None = None) -> dict:
    """One co-simulation and the figures the study compares (a plain function: workers run it)."""
    from orchestrator.case import Case, run_case
    from orchestrator.results.claims import monitored
    from orchestrator.results.economy import soc_corrected_hydrogen
    from orchestrator.results.thesis_table import table_values

    run = Case(case["cycle"], overrides=case["overrides"], step_s=step_s)
    roles = run.system().roles
    result = run_case(dataclasses.replace(run, monitor=monitored(roles)), fmu_dir)
    steps = result.steps
    t = table_values(steps, roles=roles)
    soc = 100 * steps[roles["battery_soc"]].to_numpy()
    fc_off = float(((steps[roles["fc_current"]].to_numpy()[1:] <= 0.0) * steps["time"].diff().to_numpy()[1:]).sum())
    load_wh = (
        float(
            (steps[roles["bus_voltage"]] * steps[roles["load_current"]]).to_numpy()[1:]
            @ steps["time"].diff().to_numpy()[1:]
        )
        / 3600.0
    )
    return {
        "study": case["study"],
        "cycle": case["cycle"],
        "case": case["case"],
        "bus_min_v": t["v_bus_v"][0],
        "bus_max_v": t["v_bus_v"][1],
        "fc_current_min_a": float(steps[roles["fc_current"]].iloc[1:].min()),
        "fc_current_max_a": t["i_fc_max_a"],
        "fc_voltage_min_v": t["v_fc_v"][0],
        "fc_voltage_max_v": float(steps[roles["fc_voltage"]].iloc[1:].max()),
        "fc_off_s": fc_off,
        "soc_min_pct": float(soc.min()),
        "soc_max_pct": float(soc.max()),
        "soc_end_pct": float(soc[-1]),
        "h2_used_g": float(steps[roles["h2_used"]].iloc[-1]),
        "h2_soc_corrected_g": soc_corrected_hydrogen(steps, roles=roles)["h2_soc_corrected_g"],
        "h2_stoich_mean_lpm": float(steps[roles["h2_stoich_flow"]].mean()),
        "load_energy_wh": load_wh,
    }


def thesis_rows() -> list[dict]:
    from orchestrator.results.thesis_table import thesis_values

    rows = []
    for cycle in THESIS_CYCLES:
        th = thesis_values("flc", "wnn_pi", cycle)
        if th:
            rows.append(
                {
                    "study": "fc_loop",
                    "cycle": cycle,
                    "case": f"thesis, Table {th['table']}",
                    "bus_min_v": th["v_bus_v"][0],
                    "bus_max_v": th["v_bus_v"][1],
                    "fc_current_max_a": th.get("i_fc_max_a"),
                    "fc_voltage_min_v": th["v_fc_v"][0],
                    "fc_voltage_max_v": th["v_fc_v"][1],
                    "soc_min_pct": th["soc_bat_pct"][0],
                    "soc_max_pct": th["soc_bat_pct"][1],
                }
            )
    return rows


def deviation_study(
    out_dir: Path,
    fmu_dir: Path,
    workers: int | None = 2,
    step_s: float | None = None,
    log=print,
    scheduler: str | None = None,
) -> pd.DataFrame:
    """Every case at ``step_s`` (None: the default step), the table written into ``out_dir``."""
    from orchestrator.cluster import run_tasks

    rows = run_tasks(
        [(measure_case, (str(fmu_dir), case, step_s)) for case in cases()],
        workers,
        scheduler,
        done=lambda _, row: log(f"  {row['study']} {row['cycle']} {row['case']}"),
    )
    table = pd.DataFrame(rows + thesis_rows())
    out_dir.mkdir(parents=True, exist_ok=True)
    table.to_csv(out_dir / "deviations.csv", index=False)
    (out_dir / "deviations.md").write_text(markdown(table))
    return table


COLUMNS = {
    "fc_loop": [
        "cycle",
        "case",
        "bus_min_v",
        "bus_max_v",
        "fc_current_min_a",
        "fc_current_max_a",
        "fc_voltage_min_v",
        "fc_voltage_max_v",
        "fc_off_s",
        "soc_min_pct",
        "soc_max_pct",
        "soc_end_pct",
        "h2_used_g",
        "h2_soc_corrected_g",
    ],
    "load_current": [
        "case",
        "load_energy_wh",
        "bus_min_v",
        "bus_max_v",
        "soc_end_pct",
        "h2_used_g",
        "h2_soc_corrected_g",
    ],
    "aux_load": [
        "case",
        "soc_min_pct",
        "soc_max_pct",
        "soc_end_pct",
        "h2_used_g",
        "h2_stoich_mean_lpm",
        "load_energy_wh",
    ],
}


def markdown(table: pd.DataFrame) -> str:
    lines = [
        "# Deviations from the thesis, measured",
        "",
        "Made by `python -m orchestrator deviations` (FLC EMS, WNN-PI preset, default step).",
        "",
    ]
    titles = {
        "fc_loop": "The FC converter's loop: design against the thesis's, beside Tables IV-14/15",
        "load_current": "The load current: P / v_bus against the thesis's P / 300 V (UDDS)",
        "aux_load": f"An auxiliary load at the bus (UDDS); thesis Table IV-14: SOC 67.23-75.41 %, mean H2 "
        f"{THESIS_UDDS_H2_MEAN_LPM} l/min",
    }
    for study, columns in COLUMNS.items():
        part = table[table["study"] == study]
        if len(part):
            lines += [f"## {titles[study]}", "", part[columns].to_markdown(index=False, floatfmt=".4g"), ""]
    return "\n".join(lines)
