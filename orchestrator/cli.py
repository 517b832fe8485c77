"""Command line of the project: ``python -m orchestrator COMMAND ...`` (or ``fchev COMMAND``).

Each command is a module of :mod:`orchestrator.commands`; this module builds the parser from them
and turns the errors a command raises for its input into one ``error:`` line and exit status 1."""

from __future__ import annotations

import argparse
import sys


def build_parser() -> argparse.ArgumentParser:
    from orchestrator.commands import COMMANDS

    parser = argparse.ArgumentParser(
        prog="python -m orchestrator", description="Fuel-cell hybrid vehicle co-simulation"
    )
    commands = parser.add_subparsers(dest="command", required=True)
    for command in COMMANDS:
        command.register(commands)
    from orchestrator.commands.options import fill_help

    fill_help(parser)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run a command; the process then exits normally (the FMUs' runtime does nothing at exit)."""
    args = sys.argv[1:] if argv is None else argv
    if hasattr(sys.stdout, "reconfigure"):  # progress lines as they happen, into a pipe or file as well
        sys.stdout.reconfigure(line_buffering=True)
    if args[:1] == ["build-fmus"]:  # the build's own command line (build_fmus.py in a checkout)
        from orchestrator.exchange.build import main as build_main

        return build_main(args[1:])
    if args == ["--version"]:
        from importlib.metadata import version

        print(f"fchev-cosim {version('fchev-cosim')}")
        return 0
    return _main(argv)


def _main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from components.drive_cycle import CycleError
    from components.parameters import ParameterError
    from orchestrator.exchange.build import FmuBuildError
    from orchestrator.masters.master import MasterError
    from orchestrator.results.output_folder import OutputFolderError

    try:
        return args.func(args)
    except (FmuBuildError, CycleError, ParameterError, ValueError, OutputFolderError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    except OSError as exc:  # a path that cannot be read or written, named by the system's message
        print(f"error: {exc}", file=sys.stderr)
        return 1
    except MasterError as exc:  # a co-simulation of a study failed: named, or a Ctrl-C inside an FMU's step
        if "KeyboardInterrupt" not in str(exc):
            print(f"error: {exc}", file=sys.stderr)
            _end_children()
            return 1
        return _interrupted(args)
    except KeyboardInterrupt:  # a Ctrl-C that reached no command's own handling: one line, no traceback
        return _interrupted(args)


def _interrupted(args) -> int:
    out = getattr(args, "out", None)
    kept = f"; what it wrote is in {out}" if out is not None else ""
    print(f"interrupted: {args.command} stopped{kept}", file=sys.stderr)
    _end_children()
    return 130


def _end_children() -> None:
    """Terminate the processes the command started (a local Dask cluster's workers, a master's
    child) so that none outlives it; then close what Dask still holds open."""
    import multiprocessing

    for child in multiprocessing.active_children():
        child.terminate()
    for child in multiprocessing.active_children():
        child.join(timeout=5)
