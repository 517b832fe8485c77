"""``fmu-docs``: a documentation page per FMU from its modelDescription.xml."""

from __future__ import annotations

from orchestrator.commands.options import add_fmu_dir, add_out, built_fmus


def register(commands) -> None:
    parser = commands.add_parser("fmu-docs", help="a documentation page per FMU from its modelDescription")
    add_fmu_dir(parser)
    add_out(parser)
    parser.set_defaults(func=main)


def main(args) -> int:
    from orchestrator.exchange.fmu_pages import write_docs
    from orchestrator.results.output_folder import WorkFolder

    fmu_dir = built_fmus(args)  # built if missing or stale, never rebuilt over fresh FMUs a user may have handed out
    with WorkFolder(args.out, "fmu-docs", resume=True):
        for page in write_docs(fmu_dir, args.out):
            print(f"wrote {page}")
    return 0
