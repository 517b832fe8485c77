"""Speed and accuracy of the vehicle co-simulation.

    python benchmarks/bench_vehicle.py [--quick]

Prints: the wall time and real-time factor of the UDDS, FTP and OCC co-simulations at the default
step; the ratio of each co-simulation's wall time to the in-process model's (the same component
code without FMI) at the same step, measured in the same process; the error of the UDDS
co-simulation against the fine-step (1 ms) in-process reference at 1, 5, 10 and 20 ms; and where
the time of one co-simulation goes (a profile of the top functions).
OCC needs ADVISOR's CYC_OCC.mat on FCHEV_CYCLE_PATH (it defaults to ../shared/cycles here).
"""

from __future__ import annotations

import argparse
import cProfile
import io
import os
import pstats
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
os.environ.setdefault("FCHEV_CYCLE_PATH", str(REPO.parent / "shared" / "cycles"))

from orchestrator.claims import MONITORED  # noqa: E402
from orchestrator.fmu_build import DEFAULT_OUT, ensure_built  # noqa: E402
from orchestrator.master import MasterOptions, run_system  # noqa: E402
from orchestrator.reference import run_reference  # noqa: E402
from orchestrator.run import reference_errors  # noqa: E402
from orchestrator.system import vehicle_system  # noqa: E402

STEP_S = 0.02  # the command line's default communication step


def cosim(cycle: str, step: float, stop: float | None = None):
    return run_system(vehicle_system(cycle), DEFAULT_OUT, MasterOptions(step_s=step, stop_time_s=stop,
                                                                         monitor=MONITORED))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="first 300 s of each cycle only")
    args = parser.parse_args()
    stop = 300.0 if args.quick else None
    ensure_built(DEFAULT_OUT)

    print(f"co-simulation at the default step {STEP_S * 1e3:g} ms (Gauss-Seidel, 1 algebraic exchange)")
    print(f"{'cycle':6s} {'sim s':>7s} {'co-sim s':>9s} {'RTF':>6s} {'in-process s':>13s} {'ratio':>6s}")
    for cycle in ("udds", "ftp", "occ"):
        result = cosim(cycle, STEP_S, stop)
        ref = run_reference(vehicle_system(cycle), STEP_S, result.stop_time_s)
        print(f"{cycle:6s} {result.stop_time_s:7.0f} {result.wall_time_s:9.2f} "
              f"{result.stop_time_s / result.wall_time_s:6.0f} {ref.wall_time_s:13.2f} "
              f"{result.wall_time_s / ref.wall_time_s:6.2f}")

    print("\nUDDS error against the in-process reference at 1 ms (exact bus)")
    fine = run_reference(vehicle_system("udds"), 1e-3, stop, record_every=10)
    print(f"  reference: {fine.wall_time_s:.1f} s wall")
    print(f"{'step ms':>8s} {'wall s':>7s} {'v_bus max V':>12s} {'v_bus RMS V':>12s} {'SOC max pp':>11s} "
          f"{'H2 %':>8s}")
    for step in (0.001, 0.005, 0.01, 0.02):
        result = cosim("udds", step, stop)
        err = reference_errors(result.steps, fine.steps, 1e-3)
        print(f"{step * 1e3:8g} {result.wall_time_s:7.2f} {err['v_bus_max_v']:12.3f} {err['v_bus_rms_v']:12.4f} "
              f"{err['soc_bat_max_pp']:11.4f} {100 * err['h2_relative']:8.4f}")

    print("\nwhere the time goes (UDDS, 300 s at the default step, cProfile, top 15 by own time)")
    profiler = cProfile.Profile()
    profiler.enable()
    cosim("udds", STEP_S, 300.0)
    profiler.disable()
    text = io.StringIO()
    pstats.Stats(profiler, stream=text).sort_stats("tottime").print_stats(15)
    print("\n".join(line for line in text.getvalue().splitlines() if line.strip())[:6000])


if __name__ == "__main__":
    main()
