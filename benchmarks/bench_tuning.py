"""Cost of tuning: one fitness evaluation, and a PSO run serially and on 2 local Dask workers.

    python benchmarks/bench_tuning.py [--stop-time S] [--particles N] [--iterations K]

The default is the thesis's PSO: 10 particles, 10 iterations, every evaluation a full UDDS
co-simulation at the default step.

Both runs use the same seed, so they must end with the same best fitness; the ratio of their
wall times is the speed-up of the parallel evaluation on this machine.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from record import figure  # noqa: E402  (benchmarks/record.py)

from orchestrator.exchange.build import DEFAULT_OUT, ensure_built  # noqa: E402
from orchestrator.masters.master import DEFAULT_STEP_S  # noqa: E402
from orchestrator.tuning.fitness import FitnessSetup, evaluate_candidate  # noqa: E402
from orchestrator.tuning.tune import TuneConfig, run_tuning  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stop-time", type=float, default=None, help="simulated s per evaluation (default: UDDS)")
    parser.add_argument("--particles", type=int, default=10)
    parser.add_argument("--iterations", type=int, default=10)
    parser.add_argument("--battery-control", default="rwnn_pi")
    args = parser.parse_args()
    ensure_built(DEFAULT_OUT)
    setup = FitnessSetup(args.battery_control, "udds", args.stop_time, DEFAULT_STEP_S, str(DEFAULT_OUT.resolve()))
    start = time.perf_counter()
    value = evaluate_candidate(setup, {})
    figure("one fitness evaluation", time.perf_counter() - start, "s", fitness=value, stop_time_s=args.stop_time)
    span = "full UDDS" if args.stop_time is None else f"{args.stop_time:g} s of UDDS"
    print(
        f"one fitness evaluation, {span} at {DEFAULT_STEP_S:g} s: {time.perf_counter() - start:.2f} s "
        f"(fitness {value:.6g})"
    )
    walls = {}
    for label, workers in (("serial", 0), ("dask, 2 workers", 2)):
        with tempfile.TemporaryDirectory() as tmp:
            config = TuneConfig(
                battery_control=args.battery_control,
                particles=args.particles,
                iterations=args.iterations,
                stop_time_s=args.stop_time,
                workers=workers,
                compare=False,
            )
            start = time.perf_counter()
            result = run_tuning(config, Path(tmp), log=lambda *_: None)
            walls[label] = time.perf_counter() - start
            figure(f"{args.particles}x{args.iterations} PSO, {label}", walls[label], "s", best=result.best_fitness)
            print(
                f"{args.particles}x{args.iterations} PSO, {span} per evaluation, {label}: "
                f"{walls[label]:.1f} s, best fitness {result.best_fitness:.6g}"
            )
    print(f"speed-up with 2 Dask workers: {walls['serial'] / walls['dask, 2 workers']:.2f}")


if __name__ == "__main__":
    main()
