"""Run an ``.ssp`` in libcosim, the Open Simulation Platform's co-simulation library (PyPI
``libcosimpy``): a second, independent master for the same FMUs and system file.

libcosim reads the SSD itself: components, inline parameter bindings (String selectors included),
connections, the base step and each instance's step-size hint. Its fixed-step algorithm steps all
instances from the same time (Jacobi: each uses the inputs transferred at the end of the previous
step) and does not iterate algebraic loops, so the bus loop (load current <-> bus voltage) is closed
with a one-step delay; an instance with a longer step gets its inputs, and hands out its outputs,
only at the end of that longer step.

The signals named in ``record`` are read through libcosim's last-value observer after every step,
giving a per-step table in the same ``time`` / ``<instance>.<variable>`` layout as this project's
master. libcosim aborts its process when an FMU raises during initialisation or a step, so
:func:`run_ssp_isolated` (used by ``python -m orchestrator libcosim``) runs it in a child process
that records into a memory-mapped file: the parent reports the FMU's message and keeps the steps
done until the failure.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

NANOSECONDS = 1_000_000_000


class LibcosimError(RuntimeError):
    """libcosim could not load or step the system; the message says where and when."""

    def __init__(self, message: str, steps: pd.DataFrame | None = None):
        super().__init__(message)
        self.steps = steps if steps is not None else pd.DataFrame(columns=["time"])
        """The steps done before the failure (none if it failed before the first)."""


@dataclass
class LibcosimResult:
    steps: pd.DataFrame
    """Every step's recorded signals, ``time`` first (the initial state is not observable)."""
    wall_time_s: float
    """The stepping loop, reading the recorded signals after each step included."""
    load_time_s: float
    """Reading the SSP and loading and instantiating its FMUs."""
    step_s: float


def _last_error() -> str:
    try:
        from libcosimpy._internal import get_last_error_message

        return get_last_error_message() or "no message"
    except Exception:  # the private helper is not part of libcosimpy's API
        return "no message"


def run_ssp(ssp_path: str | Path, stop_time_s: float, record: Sequence[str], step_s: float | None = None,
            progress=None, record_to: str | Path | None = None) -> LibcosimResult:
    """Co-simulate ``ssp_path`` from 0 to ``stop_time_s`` in libcosim, in this process, recording
    ``record`` (``instance.variable`` Real signals) at every step. ``step_s`` overrides the SSP's
    base step. With ``record_to``, the rows go into that ``.npy`` file as they are made (column 0
    the time, NaN until a step is done), so they survive the process."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    from orchestrator.exchange.ssp import read_ssp

    ssp_path = Path(ssp_path)
    _, experiment = read_ssp(ssp_path)  # the same checks as our master before libcosim sees the file
    step = step_s if step_s is not None else experiment.step_s
    if step is None:
        raise LibcosimError(f"{ssp_path}: no base step in the SSP; give one")
    if stop_time_s <= 0:
        raise LibcosimError(f"stop time {stop_time_s} s must be positive")
    log_output_level(CosimLogLevel.ERROR)
    started = time.perf_counter()
    try:
        execution = (CosimExecution.from_ssp_file(str(ssp_path)) if step_s is None else
                     CosimExecution.from_ssp_file(str(ssp_path), round(step_s * NANOSECONDS)))
    except AssertionError:
        raise LibcosimError(f"libcosim cannot load {ssp_path}: {_last_error()}") from None
    observer = CosimObserver.create_last_value()
    execution.add_observer(observer)
    reads = _observed(execution, record, ssp_path)
    load_time = time.perf_counter() - started

    n_steps = int(round(stop_time_s / step))
    if not record:  # nothing to observe: libcosim steps to the end in one call
        started = time.perf_counter()
        if not execution.simulate_until(round(n_steps * step * NANOSECONDS)):
            raise LibcosimError(f"libcosim: the run to {stop_time_s:g} s failed: {_last_error()}")
        return LibcosimResult(pd.DataFrame(columns=["time"]), time.perf_counter() - started, load_time, step)
    values = _rows(n_steps, len(record), record_to)
    report_every = max(1, n_steps // 100)
    started = time.perf_counter()
    done = 0
    for k in range(n_steps):
        if progress is not None and k % report_every == 0:
            progress(k / n_steps)
        if not execution.step():
            break
        row, column = values[k], 1
        for index, references in reads:
            row[column:column + len(references)] = observer.last_real_values(index, references)
            column += len(references)
        row[0] = (k + 1) * step
        done = k + 1
    wall = time.perf_counter() - started
    steps = _frame(values[:done], record)
    if isinstance(values, np.memmap):
        values.flush()
    if done < n_steps:
        raise LibcosimError(f"libcosim: the step from t = {done * step:.6g} s failed: {_last_error()}", steps)
    return LibcosimResult(steps, wall, load_time, step)


def _observed(execution, record: Sequence[str], ssp_path: Path) -> list[tuple[int, list[int]]]:
    """(slave index, value references) per run of consecutive signals of one instance."""
    slaves = {info.name.decode(): info.index for info in execution.slave_infos()}
    variables: dict[str, dict[str, int]] = {}
    reads: list[tuple[int, list[int]]] = []
    for name in record:
        instance, _, variable = name.partition(".")
        if instance not in slaves:
            raise LibcosimError(f"'{name}': no instance '{instance}' in {ssp_path}")
        if instance not in variables:
            variables[instance] = {v.name.decode(): v.reference for v in execution.slave_variables(slaves[instance])}
        references = variables[instance]
        if variable not in references:
            raise LibcosimError(f"'{name}': {instance} has no variable '{variable}'")
        if reads and reads[-1][0] == slaves[instance]:
            reads[-1][1].append(references[variable])
        else:
            reads.append((slaves[instance], [references[variable]]))
    return reads


def _rows(n_steps: int, n_signals: int, record_to: str | Path | None) -> np.ndarray:
    if record_to is None:
        return np.full((n_steps, 1 + n_signals), np.nan)
    rows = np.lib.format.open_memmap(str(record_to), mode="w+", dtype=np.float64, shape=(n_steps, 1 + n_signals))
    rows[:] = np.nan
    return rows


def _frame(rows: np.ndarray, record: Sequence[str]) -> pd.DataFrame:
    done = rows[~np.isnan(rows[:, 0])]
    return pd.DataFrame(done, columns=["time", *record])


def run_ssp_isolated(ssp_path: str | Path, stop_time_s: float, record: Sequence[str],
                     step_s: float | None = None, progress=None) -> LibcosimResult:
    """:func:`run_ssp` in a child process: an FMU failure that aborts libcosim (it does so when
    an FMU raises during initialisation or a step) becomes a :class:`LibcosimError` that carries the
    FMU's message and the steps recorded until then."""
    with tempfile.TemporaryDirectory(prefix="libcosim_") as folder:
        rows_path = Path(folder) / "rows.npy"
        command = [sys.executable, "-m", "orchestrator.masters.libcosim", str(Path(ssp_path).resolve()),
                   repr(float(stop_time_s)), repr(float(step_s)) if step_s else "-", str(rows_path), *record]
        child = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        while child.poll() is None:
            time.sleep(0.25)
            if progress is not None and rows_path.is_file():
                try:
                    rows = np.load(rows_path, mmap_mode="r")
                    progress(float(np.count_nonzero(~np.isnan(rows[:, 0]))) / max(1, len(rows)))
                except (ValueError, OSError):  # the header is still being written
                    pass
        out, err = child.communicate()
        steps = _frame(np.load(rows_path), record) if rows_path.is_file() else pd.DataFrame(columns=["time"])
        if child.returncode != 0:
            how = (f"aborted (signal {-child.returncode})" if child.returncode < 0
                   else f"failed (exit status {child.returncode})")
            when = f" after t = {steps['time'].iloc[-1]:g} s" if len(steps) else \
                " during loading or initialisation"
            raise LibcosimError(f"libcosim {how}{when}: {_failure_message(err)}", steps)
        timing = json.loads(out.strip().splitlines()[-1])
        return LibcosimResult(steps, timing["wall_time_s"], timing["load_time_s"], timing["step_s"])


def _failure_message(stderr: str) -> str:
    """The FMU's or libcosim's own words from a child's error output."""
    lines = [line.strip() for line in stderr.strip().splitlines() if line.strip()]
    for k, line in enumerate(lines):
        if line.startswith("what():"):
            return " ".join([line[len("what():"):].strip(), *lines[k + 1:k + 3]])
    for line in reversed(lines):
        if "error" in line.lower():
            return line
    return lines[-1] if lines else "no message"


def _worker(argv: list[str]) -> int:
    ssp, stop, step, rows, *record = argv
    try:
        result = run_ssp(ssp, float(stop), record, None if step == "-" else float(step), record_to=rows)
    except LibcosimError as exc:
        print(str(exc), file=sys.stderr)
        return 1
    print(json.dumps({"wall_time_s": result.wall_time_s, "load_time_s": result.load_time_s,
                      "step_s": result.step_s}))
    return 0


if __name__ == "__main__":
    sys.exit(_worker(sys.argv[1:]))
