"""``libcosim`` and ``ecos``: run an SSP in that master (in a child process) and write what ``run``
writes (see :func:`orchestrator.run.run_external`)."""

from __future__ import annotations

import sys
from pathlib import Path

from orchestrator.commands.options import claims_line, progress_bar

MASTERS = {
    "libcosim": "run an .ssp in libcosim (Open Simulation Platform)",
    "ecos": "run an .ssp in ecos (ecospy), applying its components' parameter set",
}


def register(commands) -> None:
    for master, text in MASTERS.items():
        parser = commands.add_parser(master, help=text)
        parser.add_argument("--ssp", type=Path, required=True)
        parser.add_argument("--stop-time", type=float, default=None, help="default: the SSP's stop time")
        parser.add_argument("--step", type=float, default=None, help="default: the SSP's base step")
        parser.add_argument(
            "--out", type=Path, required=True, help="folder for steps.parquet (every step) and summary.json"
        )
        parser.set_defaults(func=main)


def main(args) -> int:
    from orchestrator.exchange.ssp import read_experiment
    from orchestrator.masters.master import MasterOptions
    from orchestrator.results.output_folder import WorkFolder
    from orchestrator.run import run_external

    master = args.command
    experiment = read_experiment(args.ssp)
    stop = args.stop_time if args.stop_time is not None else experiment.stop_time_s
    if stop is None:
        print(f"error: {args.ssp} states no stop time; give --stop-time", file=sys.stderr)
        return 1
    step = args.step if args.step is not None else experiment.step_s
    if step is not None:  # the same bounds on steps, stop time and records as our master's
        MasterOptions(step_s=step, stop_time_s=stop).validate()
    with WorkFolder(args.out, master, resume=True), progress_bar(f"{master} {args.ssp.name}") as update:
        summary = run_external(master, args.ssp, args.out, stop, args.step, update)
    if summary["error"]:
        print(f"error: {summary['error']}\npartial results in {args.out}", file=sys.stderr)
        return 1
    claims = (
        claims_line(summary)
        if "claims" in summary
        else "not the vehicle's instances: its claims and audit (the selected topology's) not evaluated"
    )
    print(
        f"{stop:g} s simulated by {master} in {summary['run_wall_time_s']:.1f} s (loading "
        f"{summary['load_time_s']:.1f} s); {claims}; report: {args.out / 'report.md'}"
    )
    return 0
