"""Our master against libcosim and ecos on the same ``.ssp`` and step.

    python benchmarks/bench_masters.py [--stop-time 300]

Exports the vehicle (UDDS, flc, wnn_pi) as an SSP at 20 ms (the EMS at 0.1 s: a multi-rate system)
and runs it, each run in a fresh child process, back to back: our master with Gauss-Seidel and one
bus exchange per step (the default) and with Jacobi without loop iteration (libcosim's scheme),
libcosim and ecos with every step observed, and each of the other two stepping to the end with
nothing observed. Prints the stepping-loop wall times (set-up excluded and reported apart), their
ratios to our default master, and the largest differences of the compared signals.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from record import figure  # noqa: E402  (benchmarks/record.py)

from orchestrator.exchange.build import DEFAULT_OUT, ensure_built  # noqa: E402
from orchestrator.exchange.ssp import write_ssp  # noqa: E402
from orchestrator.masters.compare import compare_masters  # noqa: E402
from orchestrator.masters.external import run_isolated  # noqa: E402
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
        bare = {name: run_isolated(name, ssp, args.stop_time, ()) for name in ("libcosim", "ecos")}
    ours = gs["ours"]["wall_time_s"]
    print(
        f"UDDS 0-{args.stop_time:g} s, step {STEP_S * 1e3:g} ms, {round(args.stop_time / STEP_S)} steps; "
        f"stepping-loop wall time (ratio to our default master)"
    )
    rows = [
        ("our master, Gauss-Seidel, 1 bus exchange", ours),
        ("our master, Jacobi, no loop iteration", jacobi["ours"]["wall_time_s"]),
    ]
    for name in ("libcosim", "ecos"):
        observed = statistics.median([gs["against"][name]["wall_time_s"], jacobi["against"][name]["wall_time_s"]])
        rows += [
            (f"{name}, every step observed (median of 2)", observed),
            (f"{name}, to the end, nothing observed", bare[name].wall_time_s),
        ]
    for label, wall in rows:
        per_step_us = 1e6 * wall * STEP_S / args.stop_time
        print(f"  {label:46s} {wall:7.2f} s   x{wall / ours:5.2f}   {per_step_us:6.0f} us/step")
        figure(label, wall, "s", ratio_to_ours=wall / ours, us_per_step=per_step_us, step_s=STEP_S)
    for name in ("libcosim", "ecos"):
        print(f"  {name} loading the SSP (6 FMUs): {bare[name].load_time_s:.2f} s")
    for label, result in (("Gauss-Seidel", gs), ("Jacobi, no loop iteration", jacobi)):
        for name, d in result["against"].items():
            print(f"largest differences, our {label} vs {name}:")
            for signal, s in d["signals"].items():
                print(f"  {signal:26s} max {s['max_abs']:10.3g} at {s['at_s']:7.2f} s   RMS {s['rms']:9.3g}")
            print(f"  hydrogen used: relative difference {d['h2_used_g']['relative']:.3g}")
            figure(f"hydrogen used, our {label} vs {name}", d["h2_used_g"]["relative"], "relative")


if __name__ == "__main__":
    main()
