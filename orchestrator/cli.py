"""Command line of the project: ``python -m orchestrator COMMAND ...`` (or ``fchev COMMAND``)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from orchestrator.fmu_build import DEFAULT_OUT, FmuBuildError, build_all


def _standalone(args: argparse.Namespace) -> int:
    from orchestrator.standalone import run_all

    start = time.perf_counter()
    paths = build_all(args.fmu_dir)
    print(f"built {len(paths)} FMUs into {args.fmu_dir} in {time.perf_counter() - start:.2f} s")
    for line in run_all(args.fmu_dir, args.out):
        print(line)
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m orchestrator",
                                     description="Fuel-cell hybrid vehicle co-simulation")
    commands = parser.add_subparsers(dest="command", required=True)
    standalone = commands.add_parser("standalone", help="build the FMUs and run each one alone")
    standalone.add_argument("--out", type=Path, required=True, help="folder for the CSV results")
    standalone.add_argument("--fmu-dir", type=Path, default=DEFAULT_OUT,
                            help="where to build the FMUs (default: build/fmus)")
    standalone.set_defaults(func=_standalone)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except FmuBuildError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
