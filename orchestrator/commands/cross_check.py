"""``cross-check``: the FMUs with inputs, reference results and options in the FMI cross-check
repository's layout, for both FMI versions."""

from __future__ import annotations

from pathlib import Path

from orchestrator.commands.options import add_out


def register(commands) -> None:
    parser = commands.add_parser(
        "cross-check",
        help="the FMUs with inputs, reference results and options in the FMI cross-check repository's layout",
    )
    add_out(parser)
    parser.add_argument(
        "--fmu-dir",
        type=Path,
        default=None,
        help="the FMUs to check (built there if missing); default: built afresh into OUT/fmus, so that the FMUs "
        "in build/fmus, which a user may have handed out, are never rebuilt by this command",
    )
    parser.set_defaults(func=main)


def main(args) -> int:
    from importlib.metadata import version

    from orchestrator.exchange.build import FMI_VERSIONS, build_all, ensure_built, fmu_folder
    from orchestrator.exchange.cross_check import write_cross_check
    from orchestrator.results.output_folder import WorkFolder

    with WorkFolder(args.out, "cross-check", resume=True):
        fmu_dir = args.fmu_dir
        if fmu_dir is None:
            fmu_dir = args.out / "fmus"
            build_all(fmu_dir, fmi_versions=FMI_VERSIONS)
        for fmi_version in FMI_VERSIONS:
            ensure_built(fmu_dir, fmi_version=fmi_version)
            fmus = fmu_folder(fmu_dir, fmi_version)
            for folder in write_cross_check(fmus, args.out, version("fchev-cosim"), fmi_version):
                print(f"wrote {folder}")
    return 0
