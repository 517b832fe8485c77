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
master. libcosim may abort the process when an FMU raises inside a step, so callers that must
survive a failing run start it in a child process (``python -m orchestrator libcosim``).
"""

from __future__ import annotations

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
        self.steps = steps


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
            progress=None) -> LibcosimResult:
    """Co-simulate ``ssp_path`` from 0 to ``stop_time_s`` in libcosim, recording ``record``
    (``instance.variable`` Real signals) at every step. ``step_s`` overrides the SSP's base step."""
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    from orchestrator.ssp import read_ssp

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
    slaves = {info.name.decode(): info.index for info in execution.slave_infos()}
    reads: list[tuple[int, list[int]]] = []
    for name in record:
        instance, _, variable = name.partition(".")
        if instance not in slaves:
            raise LibcosimError(f"'{name}': no instance '{instance}' in {ssp_path}")
        references = {v.name.decode(): v.reference for v in execution.slave_variables(slaves[instance])}
        if variable not in references:
            raise LibcosimError(f"'{name}': {instance} has no variable '{variable}'")
        if reads and reads[-1][0] == slaves[instance]:
            reads[-1][1].append(references[variable])
        else:
            reads.append((slaves[instance], [references[variable]]))
    load_time = time.perf_counter() - started

    n_steps = int(round(stop_time_s / step))
    values = np.full((n_steps, len(record)), np.nan)
    report_every = max(1, n_steps // 100)
    started = time.perf_counter()
    done = 0
    for k in range(n_steps):
        if progress is not None and k % report_every == 0:
            progress(k / n_steps)
        if not execution.step():
            break
        row, column = values[k], 0
        for index, references in reads:
            row[column:column + len(references)] = observer.last_real_values(index, references)
            column += len(references)
        done = k + 1
    wall = time.perf_counter() - started
    steps = pd.DataFrame(values[:done], columns=list(record))
    steps.insert(0, "time", step * np.arange(1, done + 1))
    if done < n_steps:
        raise LibcosimError(f"libcosim: step at t = {done * step:.6g} s failed: {_last_error()}", steps)
    return LibcosimResult(steps, wall, load_time, step)
