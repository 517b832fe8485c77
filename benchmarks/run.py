"""Run benchmarks and keep their figures: ``python3 benchmarks/run.py [NAME ...] [--out DIR]``.

Each benchmark (``bench_<NAME>.py``; default: all of them, ``--quick`` the ones of a few minutes)
runs in its own process; what it prints is written to ``DIR/<NAME>.txt`` and the figures it
records (:mod:`benchmarks.record`) to ``DIR/<NAME>.json`` beside it, with the machine calibration
they were taken on. ``DIR/index.json`` lists every benchmark run, its exit status and wall time.
Arguments after ``--`` go to every benchmark run."""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
QUICK = ("components", "native_host", "vehicle", "masters", "step_convergence", "wrapper_floor")
"""The benchmarks that take a few minutes each; the others (targets, tuning, controller_study,
long_run, loop_growth) run PSOs or runs of hours."""


def names() -> list[str]:
    return sorted(p.stem.removeprefix("bench_") for p in HERE.glob("bench_*.py"))


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    passed = argv[argv.index("--") + 1 :] if "--" in argv else []
    argv = argv[: argv.index("--")] if "--" in argv else argv
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", choices=[*names(), []], metavar="NAME", help=", ".join(names()))
    parser.add_argument("--quick", action="store_true", help=f"only {', '.join(QUICK)}")
    parser.add_argument("--out", type=Path, default=HERE / "results", help="default benchmarks/results")
    args = parser.parse_args(argv)
    chosen = args.names or (list(QUICK) if args.quick else names())
    args.out.mkdir(parents=True, exist_ok=True)
    index = []
    for name in chosen:
        text, record = args.out / f"{name}.txt", args.out / f"{name}.json"
        record.unlink(missing_ok=True)
        print(f"== {name}", flush=True)
        started = time.perf_counter()
        command = [sys.executable, str(HERE / f"bench_{name}.py"), *passed]
        env = {**os.environ, "FCHEV_BENCH_JSON": str(record), "PYTHONPATH": str(HERE.parent)}
        with (
            text.open("w") as sink,
            subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env) as proc,
        ):
            for line in proc.stdout:
                sys.stdout.write(line)
                sink.write(line)
        index.append(
            {
                "benchmark": name,
                "exit_status": proc.returncode,
                "wall_s": time.perf_counter() - started,
                "text": text.name,
                "figures": record.name if record.is_file() else None,
            }
        )
    (args.out / "index.json").write_text(json.dumps(index, indent=2) + "\n")
    failed = [i["benchmark"] for i in index if i["exit_status"] != 0]
    print(f"written: {args.out}" + (f"; failed: {', '.join(failed)}" if failed else ""))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
