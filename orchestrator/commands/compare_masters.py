"""``compare-masters``: an SSP run in this master, in libcosim and in ecos, compared step by step."""

from __future__ import annotations

import sys
from pathlib import Path

from orchestrator.commands.options import add_out


def register(commands) -> None:
    from orchestrator.masters.master import ALGORITHMS

    parser = commands.add_parser(
        "compare-masters", help="run an .ssp in this master, in libcosim and in ecos, and compare them step by step"
    )
    parser.add_argument("--ssp", type=Path, required=True)
    parser.add_argument("--stop-time", type=float, default=300.0, help="default 300 s")
    parser.add_argument("--step", type=float, default=None, help="default: the SSP's base step")
    parser.add_argument(
        "--algorithm",
        choices=ALGORITHMS,
        default="gauss_seidel",
        help="our master's scheme (jacobi with --algebraic-iterations 0 is libcosim's)",
    )
    parser.add_argument("--algebraic-iterations", type=int, default=1)
    parser.add_argument("--masters", default="libcosim,ecos", help="the others, comma-separated (default both)")
    add_out(parser)
    parser.set_defaults(func=main)


def main(args) -> int:
    from orchestrator.masters.compare import CrosscheckError, compare_masters
    from orchestrator.results.output_folder import WorkFolder

    try:
        with WorkFolder(args.out, "compare-masters", resume=True):
            result = compare_masters(
                args.ssp,
                args.out,
                args.stop_time,
                args.algorithm,
                args.algebraic_iterations,
                args.step,
                tuple(m.strip() for m in args.masters.split(",") if m.strip()),
            )
    except CrosscheckError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print((args.out / "comparison.md").read_text())
    for master, error in result["did_not_run"].items():
        print(f"note: {master} did not run: {error.splitlines()[0]}", file=sys.stderr)
    return 0
