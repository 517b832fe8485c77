"""Our master against libcosim on the same ``.ssp`` and step.

    python benchmarks/bench_masters.py [--stop-time 300]

Exports the vehicle (UDDS, flc, wnn_pi, 20 ms) as an SSP and runs it, each run in a fresh child
process, back to back:

- our master, Gauss-Seidel with one bus exchange per step (the default), and Jacobi without loop
  iteration (libcosim's scheme), both recording the monitored signals at every step;
- libcosim recording the same signals at every step (through libcosimpy's last-value observer),
  twice;
- libcosim stepping to the end in one call, recording nothing.

Prints the stepping-loop wall times (set-up excluded, and reported apart), their ratios to our
default master, and the largest differences of the compared signals for both of our schemes.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from orchestrator.exchange.build import DEFAULT_OUT, ensure_built  # noqa: E402
from orchestrator.exchange.ssp import write_ssp  # noqa: E402
from orchestrator.masters.compare import compare_masters  # noqa: E402
from orchestrator.masters.libcosim import run_ssp_isolated  # noqa: E402
from orchestrator.system import vehicle_system  # noqa: E402

STEP_S = 0.02


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--stop-time", type=float, default=300.0)
    args = parser.parse_args()
    ensure_built(DEFAULT_OUT)
    with tempfile.TemporaryDirectory() as folder:
        out = Path(folder)
        ssp = write_ssp(vehicle_system("udds"), DEFAULT_OUT, out / "vehicle.ssp", STEP_S, 1369.0)
        gs = compare_masters(ssp, out / "gs", args.stop_time)
        jacobi = compare_masters(ssp, out / "jacobi", args.stop_time, "jacobi", 0)
        bare = run_ssp_isolated(ssp, args.stop_time, ())
    ours = gs["wall_time_s"]["ours"]
    libcosim = statistics.median([gs["wall_time_s"]["libcosim"], jacobi["wall_time_s"]["libcosim"]])
    print(f"UDDS 0-{args.stop_time:g} s, step {STEP_S * 1e3:g} ms, {round(args.stop_time / STEP_S)} steps; "
          f"stepping-loop wall time (ratio to our default master)")
    rows = [("our master, Gauss-Seidel, 1 bus exchange", ours),
            ("our master, Jacobi, no loop iteration", jacobi["wall_time_s"]["ours"]),
            ("libcosim, every step observed (median of 2)", libcosim),
            ("libcosim, simulate_until, nothing observed", bare.wall_time_s)]
    for label, wall in rows:
        per_step_us = 1e6 * wall * STEP_S / args.stop_time
        print(f"  {label:46s} {wall:7.2f} s   x{wall / ours:5.2f}   {per_step_us:6.0f} us/step")
    print(f"  libcosim loading the SSP (6 FMUs): {bare.load_time_s:.2f} s")
    for label, result in (("Gauss-Seidel", gs), ("Jacobi, no loop iteration", jacobi)):
        print(f"largest differences, our {label} vs libcosim:")
        for name, d in result["signals"].items():
            print(f"  {name:26s} max {d['max_abs']:10.3g} at {d['at_s']:7.2f} s   RMS {d['rms']:9.3g}")
        print(f"  hydrogen used: relative difference {result['h2_used_g']['relative']:.3g}")


if __name__ == "__main__":
    main()
