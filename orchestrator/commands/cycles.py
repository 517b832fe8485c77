"""``cycles``: drive-cycle statistics beside the thesis's Table IV-1, and the vehicle's load on them."""

from __future__ import annotations

import sys

from orchestrator.commands.options import THESIS_CYCLES


def register(commands) -> None:
    parser = commands.add_parser(
        "cycles", help="statistics of drive cycles beside thesis Table IV-1, and the vehicle's load on them"
    )
    parser.add_argument(
        "cycles",
        nargs="*",
        default=list(THESIS_CYCLES),
        help="cycle names or files (default: udds ftp occ; occ is looked up on FCHEV_CYCLE_PATH)",
    )
    parser.add_argument("--vehicle", default="thesis", help="vehicle preset (thesis, advisor_fc_car) or TOML file")
    parser.set_defaults(func=main)


def main(args) -> int:
    from components.drive_cycle import CycleError
    from orchestrator.results.cycle_statistics import cycle_statistics_text

    failed = 0
    for name in args.cycles:
        try:
            print(cycle_statistics_text(name, args.vehicle))
        except CycleError as exc:
            print(f"error: {exc}", file=sys.stderr)
            failed += 1
    return 1 if failed else 0
