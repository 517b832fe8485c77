"""One vehicle run end to end: build the FMUs if needed, co-simulate, evaluate, write the outputs."""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from pathlib import Path

from orchestrator.case import Case, prepare, prepare_system
from orchestrator.exchange.build import DEFAULT_OUT
from orchestrator.masters.master import (
    ESTIMATED_BYTES_PER_STEP,
    MasterError,
    MasterInterrupted,
    MasterOptions,
    ParameterRefused,
    run_system,
)
from orchestrator.results.claims import monitored
from orchestrator.results.demand import DemandCheck, demand_check
from orchestrator.results.evaluation import INTERVAL_ROLES, evaluate_vehicle_run
from orchestrator.results.figures import FigureDrawer, figure_columns
from orchestrator.results.reference_error import reference_errors
from orchestrator.results.report import report_markdown, write_summary
from orchestrator.results.thesis_table import thesis_values
from orchestrator.roles import Roles
from orchestrator.sources import Sources, sources_of
from orchestrator.system import (
    TOPOLOGIES,
    ConfigurationError,
    SystemDescription,
)

DEFAULT_REFERENCE_STEP_S = 1e-3


class RunFailed(RuntimeError):
    """The run stopped early; its partial results and summary are on disk."""

    def __init__(self, message: str, interrupted: bool = False):
        super().__init__(message)
        self.interrupted = interrupted


def fmi_versions(system: SystemDescription, fmu_dir: Path) -> str:
    """The FMI version of the FMUs the system runs ("2.0", "3.0", or both named when mixed)."""
    from orchestrator.exchange.build import fmi_version_of

    paths = [Path(c.fmu) if c.fmu.endswith(".fmu") else Path(fmu_dir) / f"{c.fmu}.fmu" for c in system.components]
    found = sorted({v for v in map(fmi_version_of, paths) if v})
    return " and ".join(found)


DISK_BYTES_PER_RECORDED_BYTE = 3.0
"""The output files of a run take at most this many times its raw records: the Parquet copies
about once, the CSV text about twice less what the MATLAB file's compression saves (measured on a
24-hour run: 664 MB of files for 432,000 steps, 1,540 bytes a step against the 2,400 reserved;
docs/cosimulation.md)."""


def check_disk_space(out_dir: Path, options: MasterOptions) -> None:
    """Refuse, before simulating, a run whose output files would not fit the output folder's disk."""
    import shutil

    if options.stop_time_s is None:
        return
    folder = out_dir.absolute()
    while not folder.exists():
        folder = folder.parent
    need = options.stop_time_s / options.step_s * ESTIMATED_BYTES_PER_STEP * DISK_BYTES_PER_RECORDED_BYTE
    free = shutil.disk_usage(folder).free
    if need > free:
        raise ConfigurationError(
            f"stop time {options.stop_time_s:g} s at a {options.step_s:g} s step needs about "
            f"{need / 2**30:.1f} GiB for its output files; {folder} has "
            f"{free / 2**30:.1f} GiB free"
        )


def run_vehicle(
    case: Case,
    out_dir: Path,
    fmus: Path = DEFAULT_OUT,
    progress=None,
    replace: bool = False,
    stop_requested=None,
    notice=None,
    reference_step_s: float | None = None,
) -> dict:
    """Run ``case`` with the FMUs in ``fmus``, write timeseries.csv/.parquet, summary.json, the
    figures and report.md; return the summary.

    Everything that can be checked before simulating is (:func:`orchestrator.case.prepare`, and
    that ``out_dir`` can be written, is not another run's and its disk holds the run's files); the
    outputs are written into a fresh folder moved to ``out_dir`` at the end (see
    :mod:`orchestrator.results.output_folder`). Raises RunFailed (after writing what was recorded)
    when an FMU fails or ``stop_requested()`` turns true. ``progress(fraction, phase)`` hears what
    the run is doing; ``notice(text)`` hears what the run should know before it starts (a cycle that
    demands more than the sources' sustained ratings). ``reference_step_s``: also run the
    in-process reference at that step and report the error."""
    from orchestrator.results.output_folder import OutputFolder

    prepared = prepare(case, fmus, monitor_roles=True)
    case, system, options, roles = prepared.case, prepared.system, prepared.options, prepared.roles
    if not roles.has("bus_voltage"):
        raise ConfigurationError(
            f"{case.ssp}: its instances ({', '.join(c.name for c in system.components)}) match none of the "
            f"shipped topologies ({', '.join(TOPOLOGIES)}), so which signal is its bus voltage is not known"
        )
    if reference_step_s is not None and case.topology != "uc_on_bus":
        raise ConfigurationError(
            f"--reference: the in-process reference models the vehicle (uc_on_bus, Fig. II-6), not {case.topology}"
        )
    sources = sources_of(system)
    demand = demand_check(prepared.cycle, sources)
    if demand.leans_on_uc and notice is not None:
        notice(demand.message(case.cycle))
    folder = OutputFolder(out_dir, replace)  # a folder that cannot be written is named first
    try:
        check_disk_space(folder.path, options)
    except ConfigurationError:
        folder.discard()
        raise
    with folder:  # moved into place however the run ends
        drawer = None
        try:
            options = dataclasses.replace(options, record_dir=folder.path)
            drawer = FigureDrawer(folder.path, roles)  # imports matplotlib while the run steps
            run = _Run(case, system, roles, sources, options, Path(fmus), reference_step_s)
            return _run_into(run, folder.path, progress, stop_requested, drawer, demand)
        except ParameterRefused as exc:  # nothing was simulated: nothing is written
            folder.discard()
            raise ConfigurationError(str(exc)) from None
        finally:
            if drawer is not None:
                drawer.cancel()


@dataclass(frozen=True)
class _Run:
    """What one run of :func:`run_vehicle` runs: the prepared case and where its FMUs are."""

    case: Case
    system: SystemDescription
    roles: Roles
    sources: Sources
    options: MasterOptions
    fmus: Path
    reference_step_s: float | None


def write_report(out_dir: Path, summary: dict, case: Case, figure_names: list[str]) -> None:
    """``report.md`` of an evaluated vehicle run, beside the thesis's table for its combination (the
    thesis's tables are of its selected topology, the vehicle, so another topology's has none)."""
    vehicle = case.topology == "uc_on_bus"
    thesis = thesis_values(case.ems, case.battery_control, case.cycle.lower()) if vehicle else None
    summary["thesis_table"] = thesis["table"] if thesis else None
    (out_dir / "report.md").write_text(report_markdown(summary, thesis, figure_names))


def _run_into(run: _Run, out_dir: Path, progress, stop_requested, drawer: FigureDrawer, demand: DemandCheck) -> dict:
    case, system, options = run.case, run.system, run.options
    step_s, stop_time_s = options.step_s, options.stop_time_s
    started = time.perf_counter()
    error = None
    interrupted = False
    if progress is not None:
        progress(0.0, "co-simulating")
    try:
        result = run_system(system, run.fmus, options, progress, stop_requested)
    except MasterError as exc:
        result = getattr(exc, "result", None)
        error = str(exc)
        interrupted = isinstance(exc, MasterInterrupted)
    summary = {
        "config": {
            "cycle": case.cycle,
            "ems": case.ems,
            "battery_control": case.battery_control,
            "step_s": step_s,
            "algorithm": case.algorithm,
            "algebraic_iterations": case.algebraic_iterations,
            "stop_time_s": stop_time_s,
            "overrides": dict(case.overrides),
            "ssp": str(case.ssp) if case.ssp else None,
            "topology": case.topology,
            "fmi_version": fmi_versions(system, run.fmus),
        },
        "completed": error is None,
        "error": error,
        "interrupted": interrupted,
        "wall_time_s": time.perf_counter() - started,
    }
    if result is None:
        write_summary(out_dir, summary)
        raise RunFailed(error, interrupted)
    rec, roles = result.recorder, run.roles
    rec.finish()  # the streamed files complete: the figures read them
    title = f"{Path(str(case.cycle)).stem}, EMS {case.ems}, {case.battery_control}"
    if progress is not None:
        progress(1.0, "writing the results")
    draw = drawer.draw(title) if rec.recorded_steps > 1 else None  # in parallel with the writing
    try:
        steps, interval = rec.write(out_dir)
    except BaseException:
        if draw is not None:
            draw()
        raise
    simulated = steps.time_span()[1]
    summary.update(
        simulated_time_s=simulated,
        run_wall_time_s=result.wall_time_s,
        real_time_factor=simulated / result.wall_time_s if result.wall_time_s > 0 else 0.0,
    )
    reference = None
    if run.reference_step_s is not None and len(steps) > 1:
        from orchestrator.masters.reference import run_reference

        if progress is not None:
            progress(1.0, f"in-process reference at a {run.reference_step_s:g} s step")
        reference = run_reference(
            system, run.reference_step_s, simulated, record_every=max(1, round(0.01 / run.reference_step_s))
        )
    evaluate_vehicle_run(summary, steps, interval, roles, demand, system, run.sources)
    if reference is not None:
        summary["reference_error"] = reference_errors(steps.frame(), reference.steps, run.reference_step_s, roles)
        summary["reference_wall_time_s"] = reference.wall_time_s
    if draw is not None:
        write_report(out_dir, summary, case, [p.name for p in draw()])
    write_summary(out_dir, summary)
    if error is not None:
        raise RunFailed(error, interrupted)
    return summary


def external_record(roles: Roles) -> tuple[str, ...]:
    """What libcosim and ecos record at every step: the monitored signals, the figures' and the
    limits."""
    return tuple(dict.fromkeys((*monitored(roles), *figure_columns(roles), *roles.present(INTERVAL_ROLES))))


def run_external(
    master: str, ssp: Path, out_dir: Path, stop_time_s: float, step_s: float | None, progress=None
) -> dict:
    """Run the SSP in ``master`` (``libcosim`` or ``ecos``, in a child process) into ``out_dir``:
    ``steps.parquet`` (every step), ``summary.json``, and for the vehicle the same claims, audits,
    demand, report and figures as :func:`run_vehicle` writes. Returns the summary; a failed run's
    summary says so (``completed`` false, ``error``) with what was recorded until then."""
    from orchestrator.masters.external import ExternalMasterError, run_isolated
    from orchestrator.results.figures import figures

    config, system, _, cycle = prepare_system(Case(ssp=ssp, step_s=step_s, stop_time_s=stop_time_s))
    roles = system.roles
    vehicle = roles.has("bus_voltage")  # a system of a shipped topology: evaluated as run evaluates it
    summary = {
        "config": {
            "master": master,
            "ssp": str(ssp),
            "stop_time_s": stop_time_s,
            "step_s": step_s,
            "cycle": config.cycle,
            "ems": config.ems,
            "battery_control": config.battery_control,
            "algorithm": master,
            "topology": config.topology,
            "overrides": {},
        },
        "completed": True,
        "error": None,
    }
    demand, sources = None, sources_of(system)
    if vehicle:
        demand = demand_check(cycle, sources)
    started = time.perf_counter()
    try:
        record = external_record(roles) if vehicle else monitored(roles)
        result = run_isolated(master, ssp, stop_time_s, record, step_s, progress)
        steps = result.steps
        summary.update(run_wall_time_s=result.wall_time_s, load_time_s=result.load_time_s)
        summary["config"]["step_s"] = result.step_s
    except ExternalMasterError as exc:
        steps = exc.steps
        summary.update(completed=False, error=str(exc))
        if summary["config"]["step_s"] is None and len(steps) > 1:  # the SSP's step, as the records took it
            summary["config"]["step_s"] = float(steps["time"].diff().median())
    summary["wall_time_s"] = time.perf_counter() - started
    steps.to_parquet(out_dir / "steps.parquet", index=False)
    if len(steps):
        simulated = float(steps["time"].iloc[-1])
        run_wall = summary.get("run_wall_time_s", 0.0)
        summary.update(simulated_time_s=simulated, real_time_factor=simulated / run_wall if run_wall > 0 else 0.0)
    if vehicle and len(steps) > 1:
        evaluate_vehicle_run(summary, steps, steps, roles, demand, system, sources)
        title = f"{Path(str(config.cycle)).stem}, EMS {config.ems}, {config.battery_control} ({master})"
        write_report(out_dir, summary, config, [p.name for p in figures(steps, out_dir, title, roles)])
    write_summary(out_dir, summary)
    return summary
