"""``cross-check``: the FMUs with inputs, reference results and options in the FMI cross-check
repository's layout, for both FMI versions."""

from __future__ import annotations

from orchestrator.commands.options import add_fmu_dir, add_out


def register(commands) -> None:
    parser = commands.add_parser(
        "cross-check",
        help="the FMUs with inputs, reference results and options in the FMI cross-check repository's layout",
    )
    add_fmu_dir(parser)
    add_out(parser)
    parser.set_defaults(func=main)


def main(args) -> int:
    from importlib.metadata import version

    from orchestrator.exchange.build import FMI_VERSIONS, ensure_built, fmu_folder
    from orchestrator.exchange.cross_check import write_cross_check
    from orchestrator.results.output_folder import WorkFolder

    with WorkFolder(args.out, "cross-check", resume=True):
        for fmi_version in FMI_VERSIONS:
            ensure_built(args.fmu_dir, fmi_version=fmi_version)
            fmus = fmu_folder(args.fmu_dir, fmi_version)
            for folder in write_cross_check(fmus, args.out, version("fchev-cosim"), fmi_version):
                print(f"wrote {folder}")
    return 0
