"""``export-ssp``: the vehicle (FMUs, connections, parameter values, step) as an SSP 1.0 file."""

from __future__ import annotations

from pathlib import Path

from orchestrator.commands.options import (
    BATTERY_CONTROLS,
    EMS_STRATEGIES,
    add_fmi_version,
    add_fmu_dir,
    add_set,
    add_step,
    built_fmus,
    parse_overrides,
)
from orchestrator.system import TOPOLOGIES


def register(commands) -> None:
    from orchestrator.masters.master import DEFAULT_STEP_S

    parser = commands.add_parser(
        "export-ssp", help="write the vehicle (FMUs, connections, parameter values, step) as an SSP 1.0 file"
    )
    parser.add_argument(
        "--cycle",
        default="udds",
        help="a shipped cycle (udds, ftp, occ, wltc3b, us06, hwfet) or a cycle file (default udds)",
    )
    parser.add_argument(
        "--topology",
        default="uc_on_bus",
        choices=TOPOLOGIES,
        help="uc_on_bus (the vehicle, Fig. II-6), battery_on_bus (Fig. II-5) or fully_active (Fig. II-4)",
    )
    parser.add_argument("--ems", default="flc", choices=EMS_STRATEGIES, metavar="STRATEGY")
    parser.add_argument("--battery-control", default="wnn_pi", choices=BATTERY_CONTROLS)
    add_step(parser, DEFAULT_STEP_S, f"base communication step recorded in the file (default {DEFAULT_STEP_S} s)")
    parser.add_argument("--stop-time", type=float, default=None, help="default: the cycle's length")
    add_set(parser, "set an FMU parameter in the file (repeatable)")
    add_fmu_dir(parser)
    add_fmi_version(parser, "pack")
    parser.add_argument("--out", type=Path, required=True, help="the .ssp file to write")
    parser.set_defaults(func=main)


def main(args) -> int:
    import math

    from orchestrator.cycles import cycle_parameter
    from orchestrator.exchange.ssp import check_output, write_ssp
    from orchestrator.masters.master import step_problem
    from orchestrator.system import check_parameters, vehicle_system

    if args.out.is_dir():
        raise ValueError(f"--out {args.out} is a folder; give the .ssp file to write")
    if problem := step_problem(args.step, "--step"):
        raise ValueError(problem)
    if args.stop_time is not None and not (math.isfinite(args.stop_time) and args.stop_time >= args.step):
        raise ValueError(f"--stop-time {args.stop_time}: a finite time of at least one step ({args.step} s)")
    check_output(args.out)  # before the FMUs are built
    try:
        args.out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ValueError(f"--out {args.out}: cannot write there ({exc.strerror})") from None
    cycle, found = cycle_parameter(args.cycle)
    system = vehicle_system(cycle, args.ems, args.battery_control, parse_overrides(args.set), topology=args.topology)
    fmus = built_fmus(args)
    check_parameters(system, fmus)  # a value the FMU could not take is refused, as a run refuses it
    stop = args.stop_time if args.stop_time is not None else found.duration_s
    path = write_ssp(system, fmus, args.out, args.step, stop)
    print(
        f"wrote {path}: {len(system.components)} FMI {args.fmi_version}.0 FMUs, {len(system.connections)} connections, "
        f"step {args.step} s, stop time {stop:g} s"
    )
    return 0
