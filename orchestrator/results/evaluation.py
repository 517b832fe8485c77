"""What a vehicle run is judged by, from its records: the cycle's length, the physical limits hit,
the demand not met, and (for a run of more than one step) the claims and audits, the thesis' table
values, the economy, wear and cost, the energy use and the EMS's decision times, each where it
applies to the run's topology. :func:`orchestrator.run.run_vehicle`, the external masters' runs
and the Python API evaluate a run here."""

from __future__ import annotations

from orchestrator.results.claims import claims_summary
from orchestrator.results.decision_time import DECISION_ROLES, decision_times
from orchestrator.results.demand import DemandCheck, unmet_demand
from orchestrator.results.economy import WEAR_ROLES, economy_and_cost
from orchestrator.results.energy_use import energy_use
from orchestrator.results.records import Records, as_records, first_and_last, forward_steps
from orchestrator.results.thesis_table import table_values
from orchestrator.roles import Roles
from orchestrator.sources import Sources
from orchestrator.system import SystemDescription


def limits_hit(records) -> list[dict]:
    """Each source's physical limit (its ``limit_active`` output) that was active during the run:
    when it first was, and for how long in all (from the output-interval records, a DataFrame or
    :class:`~orchestrator.results.records.Records`, each record counted over the step after it)."""
    records = as_records(records)
    columns = [c for c in records.columns if c.endswith(".limit_active")]
    first: dict[str, float] = {}
    duration = dict.fromkeys(columns, 0.0)
    for chunk in records.chunks(columns):
        frame, dt = forward_steps(chunk)
        time_s = frame["time"].to_numpy()
        for column in columns:
            active = frame[column].to_numpy() > 0.5
            if active.any():
                first.setdefault(column, float(time_s[active.argmax()]))
                duration[column] += float(dt[active].sum())
    return [{"limit": c, "first_time_s": first[c], "duration_s": duration[c]} for c in columns if c in first]


INTERVAL_ROLES = (
    "cycle_duration",
    "speed",
    "load_power",
    "load_current",
    "bus_voltage",
    "battery_power",
    "uc_power",
    *WEAR_ROLES,
    *DECISION_ROLES,
)


def interval_columns(columns, roles: Roles) -> set[str]:
    """The output-interval records the evaluation reads (the limits, the cycle, the distance, the
    demand), of the recorded ``columns``."""
    wanted = set(roles.present(INTERVAL_ROLES))
    return {c for c in columns if c.endswith(".limit_active") or c in wanted}


def evaluate_vehicle_run(
    summary: dict,
    steps,
    interval,
    roles: Roles,
    demand: DemandCheck | None,
    system: SystemDescription,
    sources: Sources,
) -> None:
    """Add to ``summary`` what a vehicle run is judged by: the cycle's length, the limits hit, the
    demand before and the demand not met, and (for a run of more than one step) the claims, the
    audits, the table values and the economy, those that apply to the topology of ``roles``, with
    the run's ``sources`` (:func:`orchestrator.sources.sources_of`).
    ``steps`` holds the monitored signals at every step, ``interval`` the outputs at the output
    interval (or every step; of them the evaluation reads :func:`interval_columns`): DataFrames, or
    :class:`~orchestrator.results.records.Records` of the files a long run streamed, read a chunk
    at a time so that memory does not grow with the run."""
    storages = [roles["battery_power"], roles["uc_power"]]
    steps, interval = as_records(steps), as_records(interval)
    interval = Records(interval.source, sorted(interval_columns(interval.columns, roles)))
    duration = roles.get("cycle_duration")
    summary["cycle_duration_s"] = (
        first_and_last(interval, [duration])[1][0] if duration in interval and len(interval) else None
    )
    summary["limits"] = limits_hit(interval)
    summary["demand_check"] = demand.as_dict() if demand is not None else None
    load = (roles["load_power"], roles["load_current"])
    summary["unmet_demand"] = unmet_demand(interval, roles["bus_voltage"], storages, load)
    if len(steps) > 1:
        summary.update(claims_summary(steps, roles, sources.stack.n_cells if sources.stack else None))
        fuel_cell = next(b for b in summary["first_law_audit"] if b["component"] == "fuel cell")
        summary["table"] = table_values(steps, fuel_cell, roles)
        summary.update(economy_and_cost(steps, interval, summary["first_law_audit"], roles, sources, demand))
        wear = summary.get("wear") or {}
        summary["energy_use"] = energy_use(
            summary["first_law_audit"],
            system,
            summary.get("simulated_time_s", 0.0),
            summary["config"]["step_s"],
            wear.get("pack_throughput_ah"),
        )
        decisions = decision_times(interval, roles, getattr(system.component_of("EMS"), "period_s", None))
        if decisions is not None:  # a strategy that plans (mpc): how long its plans took
            summary["decision_time"] = decisions
