"""The vehicle from Python: one function runs a case and returns its records and their evaluation.

    from orchestrator.api import simulate

    run = simulate("udds", ems="flc", battery_control="wnn_pi", stop_time_s=300)
    run.steps            # every communication step of the monitored signals (DataFrame)
    run.timeseries       # every output of every instance at the output interval (DataFrame)
    run.claims           # the thesis's and the added claims, each with its verdict (list of dicts)
    run.first_law_audit  # one balance per component (list of dicts)
    run.summary          # the counts, the bus's energy audit, the thesis-table quantities, economy, wear, cost

The FMUs are built where the command line builds them (``build/fmus`` in a checkout, the user's
cache for an installed package) unless ``fmu_dir`` is given. Nothing is written to disk. A failed
run raises :class:`orchestrator.masters.master.MasterError` with the records so far in ``.result``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd


@dataclass
class Simulation:
    steps: pd.DataFrame
    timeseries: pd.DataFrame
    claims: list[dict] = field(default_factory=list)
    first_law_audit: list[dict] = field(default_factory=list)
    summary: dict = field(default_factory=dict)
    roles: Any = None
    """Where each quantity is in ``steps`` and ``timeseries`` (:class:`orchestrator.roles.Roles`
    of the topology that ran)."""


def simulate(
    cycle: str = "udds",
    ems: str = "flc",
    battery_control: str = "wnn_pi",
    overrides: dict | None = None,
    step_s: float | None = None,
    stop_time_s: float | None = None,
    topology: str = "uc_on_bus",
    fmu_dir: str | Path | None = None,
    fmi_version: int = 2,
) -> Simulation:
    """Co-simulate one case: ``cycle`` a name (udds, ftp, occ) or a cycle file; ``overrides`` maps
    ``instance.parameter`` to a value (checked against the FMUs like ``--set``); ``step_s`` the
    communication step (default: the converged default); ``topology`` one of the system
    descriptions (its claims and audits those that apply to it, read by role);
    ``fmi_version`` which build of the FMUs runs (2 or 3: the same records)."""
    from orchestrator.case import Case, prepare
    from orchestrator.exchange.build import DEFAULT_OUT, ensure_built, fmu_folder
    from orchestrator.masters.master import run_system
    from orchestrator.results.demand import demand_check
    from orchestrator.results.evaluation import evaluate_vehicle_run
    from orchestrator.sources import sources_of

    root = Path(fmu_dir) if fmu_dir is not None else DEFAULT_OUT
    ensure_built(root, fmi_version=fmi_version)
    folder = fmu_folder(root, fmi_version)
    case = Case(cycle, ems, battery_control, overrides or {}, topology=topology, step_s=step_s, stop_time_s=stop_time_s)
    prepared = prepare(case, folder, monitor_roles=True)
    roles, options, sources = prepared.roles, prepared.options, sources_of(prepared.system)
    result = run_system(prepared.system, folder, options)
    steps, frame = result.steps, result.frame
    summary = {"config": {"step_s": options.step_s}, "simulated_time_s": float(steps["time"].iloc[-1])}
    demand = demand_check(prepared.cycle, sources) if roles.has("bus_voltage") else None
    evaluate_vehicle_run(summary, steps, frame, roles, demand, prepared.system, sources)
    claims, audit = summary.pop("claims"), summary.pop("first_law_audit")
    summary.setdefault("decision_time", None)  # a strategy that does not plan
    summary.update(
        topology=topology,
        completed=result.completed,
        step_s=options.step_s,
        wall_time_s=result.wall_time_s,
    )
    return Simulation(steps, frame, claims, audit, summary, roles)
