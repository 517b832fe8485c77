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


TABLE_IV_1 = {  # thesis Table IV-1
    "udds": (1369, 7.45, 56.7, 19.58, 4.84, -4.84, 259, 17),
    "ftp": (2477, 11.04, 56.7, 16.04, 4.84, -4.84, 360, 22),
    "occ": (1909, 6.54, 40.63, 12.33, 5.95, -7.52, 407, 31),
}


def _cycles(args: argparse.Namespace) -> int:
    from components.drive_cycle import CycleError, load_cycle
    from components.vehicle import LoadProfile, load_vehicle

    vehicle = load_vehicle(args.vehicle)
    header = ("duration s", "distance mi", "max mph", "mean mph", "max accel ft/s2",
              "max decel ft/s2", "idle s", "stops")
    for name in args.cycles:
        try:
            cycle = load_cycle(name)
        except CycleError as exc:
            print(f"{name}: {exc}", file=sys.stderr)
            continue
        stats = list(cycle.statistics().as_dict().values())
        print(f"\n{cycle.name} ({cycle.source})")
        thesis = TABLE_IV_1.get(cycle.name)
        for k, label in enumerate(header):
            ref = f"   Table IV-1: {thesis[k]}" if thesis else ""
            print(f"  {label:16s} {stats[k]:10.4g}{ref}")
        load = LoadProfile(cycle, vehicle).summary()
        print(f"  load ({args.vehicle}): peak {load.peak_power_w / 1e3:.3f} kW at "
              f"{load.peak_time_s:.0f} s, mean {load.mean_power_w / 1e3:.3f} kW signed, "
              f"{load.mean_positive_power_w / 1e3:.3f} kW positive part, traction "
              f"{load.traction_energy_j / 3.6e6:.3f} kWh, braking {load.braking_energy_j / 3.6e6:.3f} kWh")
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
    cycles = commands.add_parser("cycles", help="statistics of drive cycles beside thesis Table IV-1, "
                                                "and the vehicle's load on them")
    cycles.add_argument("cycles", nargs="*", default=["udds", "ftp", "occ"],
                        help="cycle names or files (default: udds ftp occ; occ is looked up on "
                             "FCHEV_CYCLE_PATH)")
    cycles.add_argument("--vehicle", default="thesis",
                        help="vehicle preset (thesis, advisor_fc_car) or TOML file")
    cycles.set_defaults(func=_cycles)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except FmuBuildError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
