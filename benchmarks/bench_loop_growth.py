"""Whether the stepping loop slows down as a run goes on: one long run of repeated UDDS
(``drive_cycle.after_end = repeat``) in this process, its records streamed to a temporary folder
as ``run`` streams them, timed by tenth of the run.

    python benchmarks/bench_loop_growth.py [--hours 6]

Prints per tenth the time per step, the garbage collector's time per step and the Python objects
alive at its end, then the last tenth's time per step against the first's. A loop whose cost
grows with the run (a cache or a record that keeps growing, the collector walking more objects)
shows as a trend here; the machine's noise shows as a spread without one.
"""

from __future__ import annotations

import argparse
import dataclasses
import gc
import itertools
import tempfile
import time
from pathlib import Path

from record import figure  # benchmarks/record.py

from orchestrator.case import Case
from orchestrator.exchange.build import DEFAULT_OUT, ensure_built
from orchestrator.masters.master import run_system


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hours", type=float, default=6.0)
    args = parser.parse_args()
    if not args.hours > 0:
        parser.error(f"--hours {args.hours:g}: the run's length must be positive")
    stop_s = args.hours * 3600.0
    fmu_dir = ensure_built(DEFAULT_OUT)[0].parent  # the FMUs run uses, built only when stale
    with tempfile.TemporaryDirectory() as tmp:
        case = Case(overrides={"drive_cycle.after_end": "repeat"}, stop_time_s=stop_s)
        options = dataclasses.replace(case.options(), record_dir=Path(tmp) / "records")
        n_steps = stop_s / options.step_s

        collecting = [0.0, 0.0]  # time in the collector so far, start of the collection under way

        def on_collection(phase: str, _info: dict) -> None:
            if phase == "start":
                collecting[1] = time.perf_counter()
            else:
                collecting[0] += time.perf_counter() - collecting[1]

        marks = []  # (fraction, wall, collector time, objects alive) at each tenth

        def progress(fraction: float) -> None:
            if not marks or int(fraction * 10 + 1e-9) > int(marks[-1][0] * 10 + 1e-9):
                marks.append((fraction, time.perf_counter(), collecting[0], len(gc.get_objects())))

        gc.callbacks.append(on_collection)
        try:
            run_system(case.system(), fmu_dir, options, progress)
            marks.append((1.0, time.perf_counter(), collecting[0], len(gc.get_objects())))  # with the files closed
        finally:
            gc.callbacks.remove(on_collection)
    print(f"{args.hours:g} h of repeated UDDS at {options.step_s:g} s, {n_steps:.0f} steps")
    print(f"{'tenth':>9} {'us/step':>8} {'gc us/step':>10} {'objects':>8}")
    per_step = []
    for (f0, t0, g0, _), (f1, t1, g1, objects) in itertools.pairwise(marks):
        steps = (f1 - f0) * n_steps
        per_step.append((t1 - t0) / steps * 1e6)
        print(f"{f0:4.2f}-{f1:4.2f} {per_step[-1]:8.1f} {(g1 - g0) / steps * 1e6:10.2f} {objects:8d}")
    growth = per_step[-1] / per_step[0]
    print(f"last tenth / first: x{growth:.3f}; spread of the tenths {min(per_step):.1f}-{max(per_step):.1f} us")
    figure("time per step, first tenth", per_step[0], "us")
    figure("time per step, last tenth", per_step[-1], "us")
    figure("last tenth / first tenth", growth, "ratio", spread_us=[min(per_step), max(per_step)])
    figure("objects alive at the end", marks[-1][3], "count", at_first_tenth=marks[1][3])


if __name__ == "__main__":
    main()
