"""Other masters (libcosim, ecos) run in a child process that records into a memory-mapped file.

Both may abort or crash their process when an FMU fails (libcosim on an uncaught C++ exception,
ecos by a segfault), so this project runs each in a child: the child records every step's signals
into a ``.npy`` file as it goes (column 0 the time, NaN until a step is done), and the parent turns
a failure into an :class:`ExternalMasterError` that carries the master's own message and the steps
done until then. The child protocol is ``python -m <module> SSP STOP STEP|- ROWS.npy SIGNAL...``; it
prints one JSON line of timings on success.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

MODULES = {"libcosim": "orchestrator.masters.libcosim", "ecos": "orchestrator.masters.ecos"}


class ExternalMasterError(RuntimeError):
    """The master could not load or step the system; the message says where and when."""

    def __init__(self, message: str, steps: pd.DataFrame | None = None):
        super().__init__(message)
        self.steps = steps if steps is not None else pd.DataFrame(columns=["time"])
        """The steps done before the failure (none if it failed before the first)."""


@dataclass
class ExternalResult:
    steps: pd.DataFrame
    """Every step's recorded signals, ``time`` first (the initial state is not recorded)."""
    wall_time_s: float
    """The stepping loop, reading the recorded signals after each step included."""
    load_time_s: float
    """Reading the SSP and loading and instantiating its FMUs."""
    step_s: float


def checked_step(ssp_path: Path, stop_time_s: float, step_s: float | None, error: type[ExternalMasterError]) -> float:
    """The SSP read with the same checks as our master's before the other master sees it, and the
    step to use (``step_s``, else the SSP's base step)."""
    from orchestrator.exchange.ssp import read_ssp

    _, experiment = read_ssp(ssp_path)
    step = step_s if step_s is not None else experiment.step_s
    if step is None:
        raise error(f"{ssp_path}: no base step in the SSP; give one")
    if not 0 < stop_time_s < float("inf"):
        raise error(f"stop time {stop_time_s} s must be finite and positive")
    return step


def rows_for(n_steps: int, n_signals: int, record_to: str | Path | None) -> np.ndarray:
    """The table a run records into: in memory, or in a ``.npy`` file that outlives the process."""
    if record_to is None:
        return np.full((n_steps, 1 + n_signals), np.nan)
    rows = np.lib.format.open_memmap(str(record_to), mode="w+", dtype=np.float64, shape=(n_steps, 1 + n_signals))
    rows[:] = np.nan
    return rows


class StepFailed(Exception):
    """Raised by a master's ``advance`` when its step failed; the message says how."""


def step_and_record(
    n_steps: int, step_s: float, record: Sequence[str], record_to, advance, progress=None
) -> tuple[pd.DataFrame, float, str | None]:
    """Step ``n_steps`` times through ``advance()``, which steps the master once and returns the
    recorded signals (raising StepFailed when the step failed). Returns the steps done, the wall
    time of the loop, and the failure's message (None if every step was done)."""
    values = rows_for(n_steps, len(record), record_to)
    report_every = max(1, n_steps // 100)
    started = time.perf_counter()
    failure = None
    done = 0
    for k in range(n_steps):
        if progress is not None and k % report_every == 0:
            progress(k / n_steps)
        try:
            values[k, 1:] = advance()
        except StepFailed as exc:
            failure = f"the step from t = {k * step_s:.6g} s failed: {exc}"
            break
        values[k, 0] = (k + 1) * step_s
        done = k + 1
    wall = time.perf_counter() - started
    if isinstance(values, np.memmap):
        values.flush()
    return frame(values[:done], record), wall, failure


def frame(rows: np.ndarray, record: Sequence[str]) -> pd.DataFrame:
    done = rows[~np.isnan(rows[:, 0])]
    return pd.DataFrame(done, columns=["time", *record])


def run_isolated(
    master: str,
    ssp_path: str | Path,
    stop_time_s: float,
    record: Sequence[str],
    step_s: float | None = None,
    progress=None,
    error: type[ExternalMasterError] = ExternalMasterError,
) -> ExternalResult:
    """Run ``master`` (``libcosim`` or ``ecos``) on ``ssp_path`` in a child process; a failure is
    raised as ``error``."""
    from orchestrator.scratch import scratch

    with scratch(master) as folder:
        rows_path = Path(folder) / "rows.npy"
        command = [
            sys.executable,
            "-m",
            MODULES[master],
            str(Path(ssp_path).resolve()),
            repr(float(stop_time_s)),
            repr(float(step_s)) if step_s else "-",
            str(rows_path),
            *record,
        ]
        # the master's own extraction of the SSP's FMUs (ecos: $TMPDIR/ecos_ssp_*) goes into this
        # folder, removed with it whatever the child's end
        failures = Path(folder) / "fmu-failures.log"  # every error an FMU logs (the runtime's own file)
        env = {**os.environ, "TMPDIR": str(folder), "FCHEV_FMU_FAILURE_LOG": str(failures)}
        child = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
        while child.poll() is None:
            time.sleep(0.25)
            if progress is not None and rows_path.is_file():
                try:
                    rows = np.load(rows_path, mmap_mode="r")
                    progress(float(np.count_nonzero(~np.isnan(rows[:, 0]))) / max(1, len(rows)))
                except (ValueError, OSError):  # the header is still being written
                    pass
        out, err = child.communicate()
        steps = frame(np.load(rows_path), record) if rows_path.is_file() else pd.DataFrame(columns=["time"])
        if child.returncode != 0:
            how = (
                f"aborted (signal {-child.returncode})"
                if child.returncode < 0
                else f"failed (exit status {child.returncode})"
            )
            when = f" after t = {steps['time'].iloc[-1]:g} s" if len(steps) else " during loading or initialisation"
            raise error(f"{master} {how}{when}: {failure_message(err)}", steps)
        failed = failures.read_text(errors="replace").strip().splitlines() if failures.is_file() else []
        if failed:  # the master ran on past an FMU's failure (ecos does not act on fmi2Error)
            raise error(
                f"{master} ran on, but an FMU failed during the run ({len(failed)} error(s); the records after the "
                f"first are not the model's): {failed[0]}",
                steps,
            )
        timing = json.loads(out.strip().splitlines()[-1])
        return ExternalResult(steps, timing["wall_time_s"], timing["load_time_s"], timing["step_s"])


def failure_message(stderr: str) -> str:
    """The FMU's or the master's own words from a child's error output."""
    lines = [line.strip() for line in stderr.strip().splitlines() if line.strip()]
    for k, line in enumerate(lines):
        if line.startswith("what():"):
            return " ".join([line[len("what():") :].strip(), *lines[k + 1 : k + 3]])
    for line in reversed(lines):
        if "error" in line.lower():
            return line
    return lines[-1] if lines else "no message"


def child_main(run_ssp: Callable[..., ExternalResult], argv: list[str]) -> int:
    """The child's side of the protocol, for a master's ``run_ssp``."""
    ssp, stop, step, rows, *record = argv
    try:
        result = run_ssp(ssp, float(stop), record, None if step == "-" else float(step), record_to=rows)
    except ExternalMasterError as exc:
        print(str(exc), file=sys.stderr)
        return 1
    print(json.dumps({"wall_time_s": result.wall_time_s, "load_time_s": result.load_time_s, "step_s": result.step_s}))
    return 0
