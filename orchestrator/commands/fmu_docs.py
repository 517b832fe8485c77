"""``fmu-docs``: a documentation page per FMU from its modelDescription.xml."""

from __future__ import annotations

from orchestrator.commands.options import add_fmu_dir, add_out


def register(commands) -> None:
    parser = commands.add_parser("fmu-docs", help="a documentation page per FMU from its modelDescription")
    add_fmu_dir(parser)
    add_out(parser)
    parser.set_defaults(func=main)


def main(args) -> int:
    from orchestrator.exchange.build import build_all
    from orchestrator.exchange.fmu_pages import write_docs
    from orchestrator.results.output_folder import WorkFolder

    build_all(args.fmu_dir)
    with WorkFolder(args.out, "fmu-docs", resume=True):
        for page in write_docs(args.fmu_dir, args.out):
            print(f"wrote {page}")
    return 0
