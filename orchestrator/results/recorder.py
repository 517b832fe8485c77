"""Results of a run: the signals that matter at every communication step, all outputs at the
output interval.

The master writes each step's connected and monitored outputs into one preallocated row (claims
and energies are evaluated on every step, so no extreme falls between samples), and every output
(Real, Integer, Boolean) at the output interval. :meth:`Recorder.frame` is the table at the output
interval with columns ``time`` and ``<instance>.<variable>``; :meth:`Recorder.steps` the per-step
signals. :meth:`Recorder.write` saves the first as ``timeseries.csv``, ``.parquet`` and ``.mat``, the
second as ``steps.parquet``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd


class Recorder:
    def __init__(self, step_columns: list[str], real_columns: list[str],
                 discrete_columns: list[str], n_steps: int, output_every: int):
        self.step_columns = step_columns
        self.interval_columns = real_columns + discrete_columns
        self.output_every = max(1, output_every)
        self.time = np.zeros(n_steps + 1)
        self.real = np.full((n_steps + 1, len(step_columns)), np.nan)
        n_out = n_steps // self.output_every + 2
        self.interval_time = np.zeros(n_out)
        self.interval = np.full((n_out, len(self.interval_columns)), np.nan)
        self.rows = 0
        self.interval_rows = 0

    def next_interval_row(self, time_s: float) -> np.ndarray:
        """The next output-interval row (at ``time_s``), to be filled in place."""
        k = self.interval_rows
        self.interval_time[k] = time_s
        self.interval_rows += 1
        return self.interval[k]

    def steps(self) -> pd.DataFrame:
        """Every recorded communication step (connected and monitored outputs)."""
        frame = pd.DataFrame(self.real[:self.rows], columns=self.step_columns)
        frame.insert(0, "time", self.time[:self.rows])
        return frame

    def frame(self) -> pd.DataFrame:
        """Every output at the output interval."""
        n = self.interval_rows
        frame = pd.DataFrame(self.interval[:n], columns=self.interval_columns)
        frame.insert(0, "time", self.interval_time[:n])
        return frame

    def write(self, out_dir: Path) -> list[Path]:
        out_dir.mkdir(parents=True, exist_ok=True)
        frame = self.frame()
        csv = out_dir / "timeseries.csv"
        write_csv(frame, csv)
        parquet = out_dir / "timeseries.parquet"
        frame.to_parquet(parquet, index=False)
        mat = out_dir / "timeseries.mat"
        write_mat(frame, mat)
        steps = out_dir / "steps.parquet"
        self.steps().to_parquet(steps, index=False)
        return [csv, parquet, mat, steps]


def write_csv(frame: pd.DataFrame, path: Path) -> None:
    """CSV with a plain header line and every value at full precision (shortest round-trip form),
    written by Arrow's C++ writer: a tenth of pandas' time for a UDDS run."""
    import pyarrow as pa
    import pyarrow.csv as pa_csv

    with open(path, "wb") as f:
        f.write((",".join(frame.columns) + "\n").encode("utf-8"))
        pa_csv.write_csv(pa.Table.from_pandas(frame, preserve_index=False), f,
                         pa_csv.WriteOptions(include_header=False))


def write_mat(frame: pd.DataFrame, path: Path) -> None:
    """MATLAB file with the same names: ``time`` and one struct per instance, whose fields are its
    variables (``ultracapacitor.v_bus_v`` is ``ultracapacitor.v_bus_v`` in MATLAB too)."""
    from scipy.io import savemat

    data: dict = {"time": frame["time"].to_numpy()}
    for column in frame.columns[1:]:
        instance, _, variable = column.partition(".")
        data.setdefault(instance, {})[variable] = frame[column].to_numpy()
    savemat(str(path), data, long_field_names=True, do_compression=True)
