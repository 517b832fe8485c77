"""What every benchmark shares: the machine calibration and its figures written as JSON.

A benchmark calls :func:`figure` for each number it prints. When it runs under
``benchmarks/run.py`` (``FCHEV_BENCH_JSON`` names the file), the figures are written there at exit
with the machine they were taken on: cores, Python, the default step and the calibration, a fixed
pure-Python workload (a loop of float arithmetic and calls, like the models' step) timed here, so
that two machines' figures compare after dividing by it."""

from __future__ import annotations

import atexit
import json
import os
import sys
import time
from pathlib import Path

from orchestrator.masters.master import DEFAULT_STEP_S  # imported now: nothing is imported at exit

ENV = "FCHEV_BENCH_JSON"
FIGURES: list[dict] = []


def calibration_s() -> float:
    """Seconds for a fixed pure-Python workload (best of five)."""

    def work(n: int) -> float:
        x, y = 0.5, 0.25
        for k in range(n):
            x = min(max(x * 0.999 + y * 0.001 + (k & 7) * 1e-6, -1.0), 1.0)
            y = abs(x - y) * 0.5
        return x + y

    best = float("inf")
    for _ in range(5):
        start = time.perf_counter()
        work(1_000_000)
        best = min(best, time.perf_counter() - start)
    return best


def figure(name: str, value: float, unit: str, **detail) -> None:
    """One measured figure (``detail``: its target, whether it is met, a note, ...)."""
    FIGURES.append({"figure": name, "value": value, "unit": unit, **detail})


def machine(calibration: float | None = None) -> dict:
    return {
        "step_s": DEFAULT_STEP_S,
        "cores": os.cpu_count(),
        "python": sys.version.split()[0],
        "calibration_s": calibration_s() if calibration is None else calibration,
        "measured_at": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }


def write(path: Path, calibration: float | None = None) -> Path:
    """The figures recorded so far, with the machine, as JSON at ``path``."""
    record = {**machine(calibration), "benchmark": Path(sys.argv[0]).stem, "figures": FIGURES}
    path.write_text(json.dumps(record, indent=2) + "\n")
    return path


@atexit.register
def write_if_asked() -> None:
    """Write the figures where ``benchmarks/run.py`` asked (call it before ``os._exit``)."""
    path = os.environ.get(ENV)
    if path and FIGURES:
        write(Path(path))


CHILD_UDDS = """
import sys
from orchestrator.case import Case, run_case
result = run_case(Case(), sys.argv[1])
if len(sys.argv) > 2:
    result.steps.to_parquet(sys.argv[2])
print(result.wall_time_s)
"""


def udds_in_child(fmu_dir: Path, steps_to: Path | None = None) -> float:
    """The UDDS loop's wall time with the FMUs of ``fmu_dir`` in a fresh process (the first FMU a
    process loads gives every later one its ``fchev_fmu`` package, compiled or not, so two builds
    compare only in processes of their own); its steps written to ``steps_to`` if given."""
    import subprocess

    args = [sys.executable, "-c", CHILD_UDDS, str(fmu_dir), *([str(steps_to)] if steps_to else [])]
    done = subprocess.run(args, capture_output=True, text=True)
    if done.returncode != 0:
        raise RuntimeError(f"the UDDS run with {fmu_dir} failed:\n{done.stderr[-2000:]}")
    return float(done.stdout.split()[-1])
