"""Memory of long runs: a whole ``run`` command over one UDDS, 2.4 hours and 24 hours of repeated
UDDS (``--set drive_cycle.after_end=repeat``), each in a fresh process.

    python benchmarks/bench_long_run.py [--hours 0.38 2.4 24]

Prints per run the simulated time, the wall time, the peak resident memory of the command and of
its figure-drawing child, and the size of the output files. The records are streamed to the output
folder as the run steps (``orchestrator/results/recorder.py``), so what grows with the length is
the evaluation afterwards (the per-step signals read back for the claims and the table) and the
MATLAB file's conversion, not the stepping.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from record import figure  # benchmarks/record.py


def run(hours: float, out: Path) -> dict:
    command = [
        sys.executable,
        "-m",
        "orchestrator",
        "run",
        "--cycle",
        "udds",
        "--stop-time",
        f"{hours * 3600:g}",
        "--set",
        "drive_cycle.after_end=repeat",
        "--out",
        str(out),
        "--replace",
    ]
    started = time.perf_counter()
    proc = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    _, status, usage = os.wait4(proc.pid, 0)
    wall = time.perf_counter() - started
    files = sum(p.stat().st_size for p in out.iterdir())
    return {
        "hours": hours,
        "exit": os.waitstatus_to_exitcode(status),
        "wall_s": wall,
        "peak_mb": usage.ru_maxrss / 1024,
        "files_mb": files / 2**20,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hours", type=float, nargs="+", default=[1369 / 3600, 2.4, 24.0])
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        print(f"{'simulated':>10} {'exit':>4} {'wall (s)':>9} {'peak RSS (MB)':>14} {'files (MB)':>11}")
        for hours in args.hours:
            r = run(hours, Path(tmp) / f"run-{hours:g}h")
            print(f"{hours:>8.2f} h {r['exit']:>4} {r['wall_s']:>9.1f} {r['peak_mb']:>14.0f} {r['files_mb']:>11.0f}")
            figure(f"{hours:g} h of repeated UDDS, peak memory", r["peak_mb"], "MB", **r)


if __name__ == "__main__":
    main()
