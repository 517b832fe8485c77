"""``standalone``: build the FMUs and run each one alone on its test inputs."""

from __future__ import annotations

import time

from orchestrator.commands.options import add_fmu_dir, add_out


def register(commands) -> None:
    parser = commands.add_parser("standalone", help="build the FMUs and run each one alone")
    add_out(parser, "folder for the CSV results")
    add_fmu_dir(parser)
    parser.set_defaults(func=main)


def main(args) -> int:
    from orchestrator.exchange.build import build_all
    from orchestrator.masters.standalone import run_all
    from orchestrator.results.output_folder import WorkFolder

    start = time.perf_counter()
    with WorkFolder(args.out, "standalone", resume=True):
        paths = build_all(args.fmu_dir)
        print(f"built {len(paths)} FMUs into {args.fmu_dir} in {time.perf_counter() - start:.2f} s")
        for line in run_all(args.fmu_dir, args.out):
            print(line)
    return 0
