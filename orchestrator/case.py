"""One co-simulation case of the vehicle, from its choices: the one place a case is built, checked
and run, for ``run`` and ``batch``, the studies, the tuning, the calibration, the ANN training and
the Python API.

A :class:`Case` says what to run (the cycle, the EMS strategy, the battery controller, parameter
overrides, whether the tuned controller preset applies, the topology, or an SSP file's system) and
how (the communication step, the stop time, the coupling algorithm, the signals recorded at every
step). :func:`prepare` makes its system description and the master's options and checks them all
before any FMU starts: the cycle, the topology, the step and the run's size, every instance's
period against the step, every override against the FMUs (name and type). :func:`run_case` runs
what it prepared.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from orchestrator.roles import RoleError
from orchestrator.system import ConfigurationError, SystemDescriptionError

SSP_SELECTORS = {
    "cycle": ("drive_cycle", "cycle"),
    "ems": ("ems", "strategy"),
    "battery_control": ("converters", "battery_control"),
}
"""The case's choices an SSP's parameters state: field -> (instance, parameter)."""


@dataclass(frozen=True)
class Case:
    cycle: str = "udds"
    """A shipped cycle's name or a cycle file."""
    ems: str = "flc"
    battery_control: str = "wnn_pi"
    overrides: Mapping[str, Any] = field(default_factory=dict)
    """``instance.parameter`` -> value."""
    tuned: bool = True
    """The battery controller with its tuned preset (False: the datasheet's values, for tuning)."""
    topology: str = "uc_on_bus"
    """The shipped topology (orchestrator.system.TOPOLOGIES) when no SSP is given; an SSP's is
    found from its instances (:func:`orchestrator.system.shipped_topology`)."""
    step_s: float | None = None
    """None: the SSP's base step, else the master's default step."""
    stop_time_s: float | None = None
    """None: the SSP's stop time, else the cycle's length."""
    monitor: tuple[str, ...] = ()
    """Outputs recorded at every step besides the connected ones: ``instance.variable`` columns, or
    roles (a name without a dot, :mod:`orchestrator.roles`) read from the case's own system."""
    output_interval_s: float | None = None
    """None: the master's default output interval."""
    converter_efficiency: float | None = None
    """Every converter's efficiency in place of its datasheet's (the topology comparison's
    sensitivity); None: the datasheets'."""
    algorithm: str = "gauss_seidel"
    algebraic_iterations: int = 1
    ssp: Path | None = None
    """Run this SSP file's system instead of the built-in vehicle; the choices its parameters state
    (drive cycle, EMS strategy, battery controller) replace ``cycle``, ``ems`` and
    ``battery_control``, and ``overrides`` change its parameters."""

    def system(self):
        """The system description of this case without an SSP (the cycle found first: a clear
        error otherwise)."""
        return prepare_system(self)[1]

    def options(self):
        """The master's options of this case, checked (the stop time as given: None lets the master
        run the cycle's length)."""
        from orchestrator.masters.master import DEFAULT_STEP_S, MasterOptions

        options = MasterOptions(
            step_s=self.step_s if self.step_s is not None else DEFAULT_STEP_S,
            stop_time_s=self.stop_time_s,
            algorithm=self.algorithm,
            algebraic_iterations=self.algebraic_iterations,
            monitor=tuple(self.monitor),
            output_interval_s=self.output_interval_s,
        )
        options.validate()
        return options


@dataclass(frozen=True)
class PreparedCase:
    """A case ready to run: its choices as the SSP settled them, its system and checked options."""

    case: Case
    system: Any
    options: Any
    cycle: Any
    """The drive cycle (:class:`components.drive_cycle.DriveCycle`)."""
    roles: Any = None
    """Where each quantity of the system is recorded (:class:`orchestrator.roles.Roles`), read once."""


def check_horizon(system, cycle) -> None:
    """An MPC's horizon is positive and no longer than the cycle it drives."""
    from components.ems.strategies import EmsParameters

    ems = system.component_of("EMS")
    if ems is None or ems.parameters.get("strategy") != "mpc":
        return
    horizon = ems.parameters.get("mpc_horizon_s", EmsParameters.default().mpc_horizon_s)
    if isinstance(horizon, bool) or not isinstance(horizon, int | float) or not 0 < horizon <= cycle.duration_s:
        raise ConfigurationError(
            f"{ems.name}.mpc_horizon_s = {horizon!r}: a horizon of more than 0 s and at most the cycle's "
            f"{cycle.duration_s:g} s"
        )


def check_choices(case: Case) -> None:
    """A choice made twice, as the case's field and as an override of the parameter it sets, with
    two values (``--ems flc --set ems.strategy=rule``), is refused naming both."""
    for field_name, (instance, parameter) in SSP_SELECTORS.items():
        key, chosen = f"{instance}.{parameter}", str(getattr(case, field_name))
        if key in case.overrides and str(case.overrides[key]) != chosen:
            raise ConfigurationError(
                f"{key} = {case.overrides[key]} contradicts the case's {field_name} '{chosen}': give one"
            )


def prepare_system(case: Case, fmu_dir: str | Path | None = None):
    """``(case, system, experiment, cycle)``: the system description of ``case`` with its choices
    and overrides set (checked against the FMUs in ``fmu_dir`` when given), the case with the
    choices an SSP states, the experiment the SSP states (an empty one without an SSP), and the
    drive cycle (:class:`components.drive_cycle.DriveCycle`, a clear error for an unknown one before
    any FMU starts)."""
    from orchestrator.cycles import cycle_parameter
    from orchestrator.exchange.ssp import SspExperiment, read_ssp
    from orchestrator.system import TOPOLOGIES, check_parameters, load_system, shipped_topology, vehicle_system

    if case.ssp is None:
        check_choices(case)
        source, cycle = cycle_parameter(case.cycle)
        if case.topology not in TOPOLOGIES:
            raise ConfigurationError(f"--topology {case.topology}: one of {', '.join(TOPOLOGIES)}")
        system = vehicle_system(
            source,
            case.ems,
            case.battery_control,
            dict(case.overrides),
            tuned=case.tuned,
            topology=case.topology,
            converter_efficiency=case.converter_efficiency,
            fmu_dir=fmu_dir,
        )
        return case, system, SspExperiment(), cycle
    system, experiment = read_ssp(case.ssp)
    topology = shipped_topology(system)
    if topology is not None:  # an SSP carries no roles or physical ranges: its topology's
        system.take_roles_of(load_system(topology=topology))
    for key, value in case.overrides.items():
        instance, _, name = key.partition(".")
        system.set_parameter(instance, name, value)
    parameters = {c.name: c.parameters for c in system.components}
    chosen = {"topology": topology or ""}
    for field_name, (instance, parameter) in SSP_SELECTORS.items():
        value = parameters.get(instance, {}).get(parameter)
        if value is not None:
            chosen[field_name] = str(value)
    case = dataclasses.replace(case, **chosen)
    source, cycle = cycle_parameter(case.cycle)
    if "cycle" in parameters.get("drive_cycle", {}):
        parameters["drive_cycle"]["cycle"] = source
    if fmu_dir is not None:
        check_parameters(system, Path(fmu_dir))
    return case, system, experiment, cycle


def prepare(case: Case, fmu_dir: str | Path, monitor_roles: bool = False) -> PreparedCase:
    """Build and check ``case`` against the FMUs in ``fmu_dir``: everything that can be found wrong
    before any FMU starts raises ConfigurationError naming the input. The stop time defaults to the
    SSP's, else the cycle's length, and the run-size checks apply to it as to a given one.
    ``monitor_roles``: record at every step the signals the claims and audits read."""
    from orchestrator.masters.master import DEFAULT_STEP_S, MasterOptions, step_problem
    from orchestrator.results.claims import monitored

    case, system, experiment, cycle = prepare_system(case, fmu_dir)
    stop_time_s = case.stop_time_s if case.stop_time_s is not None else experiment.stop_time_s
    step_s = next((s for s in (case.step_s, experiment.step_s) if s is not None), DEFAULT_STEP_S)
    stop_from = "--stop-time" if case.stop_time_s is not None else "the SSP's stopTime"
    if stop_time_s is None:
        stop_time_s = cycle.duration_s
        stop_from = f"the length of cycle '{case.cycle}'; --stop-time gives another"
    if problem := step_problem(step_s, "--step" if case.step_s is not None else f"{case.ssp}: the base step"):
        raise ConfigurationError(problem)
    roles = system.roles
    try:
        monitor = tuple(name if "." in name else roles[name] for name in case.monitor)
    except RoleError as exc:
        raise ConfigurationError(f"monitor: {exc}") from None
    monitor = (*monitor, *monitored(roles)) if monitor_roles else monitor
    options = MasterOptions(
        step_s=step_s,
        stop_time_s=stop_time_s,
        algorithm=case.algorithm,
        algebraic_iterations=case.algebraic_iterations,
        output_interval_s=case.output_interval_s,
        monitor=tuple(dict.fromkeys(monitor)),
    )
    try:
        options.validate()
    except ValueError as exc:
        size = "steps; the limit" in str(exc) or "shorter than one step" in str(exc)
        raise ConfigurationError(f"{exc} (the stop time is {stop_from})" if size else str(exc)) from None
    try:
        for component in system.components:  # every instance's period fits the step
            component.multiple_at(options.step_s)
    except SystemDescriptionError as exc:
        raise ConfigurationError(str(exc)) from None
    check_horizon(system, cycle)
    return PreparedCase(case, system, options, cycle, roles)


def run_case(case: Case, fmu_dir: str | Path, progress=None, stop_requested=None, monitor_roles: bool = False):
    """Prepare and run ``case`` with the FMUs in ``fmu_dir``; the master's
    :class:`~orchestrator.masters.master.RunResult` (an FMU failure raises MasterError).
    ``monitor_roles``: record the signals the claims and audits read, as :func:`prepare`."""
    from orchestrator.masters.master import run_system

    prepared = prepare(case, fmu_dir, monitor_roles)
    return run_system(prepared.system, Path(fmu_dir), prepared.options, progress, stop_requested)
