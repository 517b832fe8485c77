"""Wall time of the controller study serially against Dask workers, in one run.

    python benchmarks/bench_controller_study.py [--particles 6] [--iterations 2] [--stop-time 600]

Runs the same reduced study (the three controllers, one seed, ``--particles`` x ``--iterations``,
each tuning and judged run ``--stop-time`` s of its cycle, FLC/ANN/rule judged too) with
``--workers 0`` (one process after another) and with a local Dask cluster of 1 and 2 workers,
and prints each wall time and its ratio to the serial one. The co-simulations are independent
and each holds one core (the FMUs run Python), so the ideal is the number of cores.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

from record import figure  # benchmarks/record.py

from orchestrator.tuning.controller_study import StudyConfig, run_study


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--particles", type=int, default=6)
    parser.add_argument("--iterations", type=int, default=2)
    parser.add_argument("--stop-time", type=float, default=600.0)
    args = parser.parse_args()
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for label, workers in (("serial", 0), ("Dask, 1 worker", 1), ("Dask, 2 workers", 2)):
            config = StudyConfig(
                seeds=(0,),
                particles=args.particles,
                iterations=args.iterations,
                tune_stop_time_s=args.stop_time,
                judge_stop_time_s=args.stop_time,
                workers=workers,
                fmu_dir=Path(tmp) / "fmus",
            )
            started = time.perf_counter()
            study = run_study(config, Path(tmp) / label.replace(" ", "-").replace(",", ""), log=lambda *_: None)
            rows.append((label, time.perf_counter() - started, study["co_simulations"]))
    serial = rows[0][1]
    print(f"{'evaluation':<18} {'wall (s)':>9} {'co-simulations':>15} {'speed-up':>9}")
    for label, wall, n in rows:
        print(f"{label:<18} {wall:>9.1f} {n:>15} {serial / wall:>9.2f}")
        figure(f"reduced controller study, {label}", wall, "s", co_simulations=n, speed_up=serial / wall)


if __name__ == "__main__":
    main()
