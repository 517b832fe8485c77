"""Results of a run: the signals that matter at every communication step, all outputs at the
output interval.

The master writes each step's connected and monitored outputs into one preallocated row (claims
and energies are evaluated on every step, so no extreme falls between samples), and every output
(Real, Integer, Boolean) at the output interval. :meth:`Recorder.frame` is the table at the output
interval with columns ``time`` and ``<instance>.<variable>``; :meth:`Recorder.steps` the per-step
signals. :meth:`Recorder.write` saves the first as ``timeseries.csv``, ``.parquet`` and ``.mat``, the
second as ``steps.parquet`` (the MATLAB file by :mod:`orchestrator.results.mat_file`).

Two ways to hold the records. In memory (no ``spill_dir``): buffers for the whole run, for the
short runs of tuning and tests. Streamed (a ``spill_dir``): buffers of :data:`CHUNK_ROWS` rows that
are appended to ``steps.parquet`` and ``timeseries.parquet`` in that folder whenever they fill, so a
run of any length holds at most one chunk of each while it steps; the CSV and MATLAB files are then
converted from the Parquet files, the CSV a row group at a time and the MATLAB file a column and a
row group at a time (:mod:`orchestrator.results.mat_file`), and the evaluation reads them a chunk at
a time (:mod:`orchestrator.results.records`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from orchestrator.results.mat_file import write_mat
from orchestrator.results.records import Records

CHUNK_ROWS = 1 << 13
"""Rows of a streamed buffer and of a row group of the files: 410 s of steps at the default 0.05 s
step, about 2.7 MB for the vehicle's 41 per-step signals and 3.9 MB for its 59 outputs. Arrow's
reader needs about five times a row group's size to read one, so the row group bounds the memory
of the evaluation that reads the files back (a 24-hour run's steps read with 32,768-row groups:
peak 164 MB; with these: 97 MB)."""
STEPS_FILE, TIMESERIES_FILE = "steps.parquet", "timeseries.parquet"


class Recorder:
    def __init__(
        self,
        step_columns: list[str],
        real_columns: list[str],
        discrete_columns: list[str],
        n_steps: int,
        output_every: int,
        spill_dir: Path | None = None,
    ):
        self.step_columns = step_columns
        self.interval_columns = real_columns + discrete_columns
        self.output_every = max(1, output_every)
        n_rows, n_out = n_steps + 1, n_steps // self.output_every + 2
        self.spill_dir = Path(spill_dir) if spill_dir is not None else None
        if self.spill_dir is not None:
            n_rows, n_out = min(n_rows, CHUNK_ROWS), min(n_out, CHUNK_ROWS)
            self.spill_dir.mkdir(parents=True, exist_ok=True)
        self.time = np.zeros(n_rows)
        self.real = np.full((n_rows, len(step_columns)), np.nan)
        self.interval_time = np.zeros(n_out)
        self.interval = np.full((n_out, len(self.interval_columns)), np.nan)
        self.rows = 0
        """Step rows in the buffer (the absolute row of buffer row 0 is :attr:`row0`)."""
        self.row0 = 0
        self.interval_rows = 0
        self._writers: dict[str, object] = {}
        self._finished = False

    # -- filling ------------------------------------------------------------------------------
    def reserve(self, n_steps: int) -> None:
        """Make room for the next ``n_steps`` steps (and their interval rows) in the buffers,
        appending full buffers to the files when streaming."""
        if self.spill_dir is None:
            return
        if self.rows + n_steps > len(self.time) or self.interval_rows + n_steps // self.output_every + 1 > len(
            self.interval_time
        ):
            self.flush()

    def step_row(self, row: int, time_s: float) -> np.ndarray:
        """The buffer row for absolute step row ``row`` (at ``time_s``), to be filled in place."""
        k = row - self.row0
        self.time[k] = time_s
        self.rows = k + 1
        return self.real[k]

    def next_interval_row(self, time_s: float) -> np.ndarray:
        """The next output-interval row (at ``time_s``), to be filled in place."""
        k = self.interval_rows
        self.interval_time[k] = time_s
        self.interval_rows += 1
        return self.interval[k]

    def flush(self) -> None:
        """Append the buffered rows to the Parquet files and empty the buffers."""
        self._append(STEPS_FILE, self.step_columns, self.time[: self.rows], self.real[: self.rows])
        self._append(
            TIMESERIES_FILE,
            self.interval_columns,
            self.interval_time[: self.interval_rows],
            self.interval[: self.interval_rows],
        )
        self.row0 += self.rows
        self.rows = self.interval_rows = 0

    def _append(self, name: str, columns: list[str], time_s: np.ndarray, rows: np.ndarray) -> None:
        import pyarrow as pa
        import pyarrow.parquet as pq

        arrays = [pa.array(time_s)] + [pa.array(rows[:, j]) for j in range(rows.shape[1])]
        table = pa.Table.from_arrays(arrays, names=["time", *columns])
        if name not in self._writers:
            self._writers[name] = pq.ParquetWriter(self.spill_dir / name, table.schema)
        if len(time_s):
            self._writers[name].write_table(table)

    def finish(self) -> None:
        """The run is over: when streaming, the last rows are appended and the files closed."""
        if self.spill_dir is None or self._finished:
            return
        self.flush()
        for writer in self._writers.values():
            writer.close()
        self._finished = True

    # -- reading ------------------------------------------------------------------------------
    def steps(self, columns: list[str] | None = None) -> pd.DataFrame:
        """Every recorded communication step (connected and monitored outputs, or ``columns``)."""
        if self.spill_dir is not None:
            return self._read(STEPS_FILE, columns)
        frame = pd.DataFrame(self.real[: self.rows], columns=self.step_columns)
        frame.insert(0, "time", self.time[: self.rows])
        return frame if columns is None else frame[["time", *columns]]

    def frame(self, columns: list[str] | None = None) -> pd.DataFrame:
        """Every output at the output interval (or ``columns`` of them)."""
        if self.spill_dir is not None:
            return self._read(TIMESERIES_FILE, columns)
        n = self.interval_rows
        frame = pd.DataFrame(self.interval[:n], columns=self.interval_columns)
        frame.insert(0, "time", self.interval_time[:n])
        return frame if columns is None else frame[["time", *columns]]

    def _read(self, name: str, columns: list[str] | None) -> pd.DataFrame:
        import pyarrow.parquet as pq

        self.finish()
        source = pq.ParquetFile(self.spill_dir / name)
        names = ["time", *(source.schema_arrow.names[1:] if columns is None else columns)]
        # filled a row group at a time into one array: the table costs its own size, not the two
        # or three copies of Arrow's decoding buffers and pandas' conversion
        values = np.empty((source.metadata.num_rows, len(names)))
        row = 0
        for group in range(source.num_row_groups):
            table = source.read_row_group(group, columns=names)
            for j, column in enumerate(table.columns):
                values[row : row + len(table), j] = column.to_numpy()
            row += len(table)
        return pd.DataFrame(values, columns=names, copy=False)

    @property
    def recorded_steps(self) -> int:
        """Step rows recorded so far (written and buffered)."""
        return self.row0 + self.rows

    # -- files --------------------------------------------------------------------------------
    def write(self, out_dir: Path) -> tuple[Records, Records]:
        """Write the records into ``out_dir`` (``timeseries.csv``, ``.parquet``, ``.mat`` and
        ``steps.parquet``) and return them as :class:`~orchestrator.results.records.Records`, the
        steps and the output interval's: a run streamed into ``out_dir`` is read back a chunk at a
        time, not at once."""
        out_dir = Path(out_dir)
        out_dir.mkdir(parents=True, exist_ok=True)
        csv, parquet = out_dir / "timeseries.csv", out_dir / TIMESERIES_FILE
        mat, steps = out_dir / "timeseries.mat", out_dir / STEPS_FILE
        if self.spill_dir is not None and self.spill_dir.resolve() == out_dir.resolve():
            self.finish()
            write_csv_from_parquet(parquet, csv)
            write_mat(Records(parquet), mat)
            return Records(steps), Records(parquet)
        frame = self.frame()
        write_csv(frame, csv)
        frame.to_parquet(parquet, index=False)
        write_mat(frame, mat)
        step_frame = self.steps()
        step_frame.to_parquet(steps, index=False)
        return Records(step_frame), Records(frame)


def _csv_header(columns) -> bytes:
    return (",".join(columns) + "\n").encode("utf-8")


def write_csv(frame: pd.DataFrame, path: Path) -> None:
    """CSV with a plain header line and every value at full precision (shortest round-trip form),
    written by Arrow's C++ writer: a tenth of pandas' time for a UDDS run."""
    import pyarrow as pa
    import pyarrow.csv as pa_csv

    with open(path, "wb") as f:
        f.write(_csv_header(frame.columns))
        pa_csv.write_csv(
            pa.Table.from_pandas(frame, preserve_index=False), f, pa_csv.WriteOptions(include_header=False)
        )


def write_csv_from_parquet(parquet: Path, path: Path) -> None:
    """The same CSV as :func:`write_csv`, converted one row group at a time (Arrow's batch iterator
    buffers the whole file ahead: 280 MB for a 24-hour run against 15 MB a row group)."""
    import pyarrow.csv as pa_csv
    import pyarrow.parquet as pq

    source = pq.ParquetFile(parquet)
    with open(path, "wb") as f:
        f.write(_csv_header(source.schema_arrow.names))
        with pa_csv.CSVWriter(f, source.schema_arrow, write_options=pa_csv.WriteOptions(include_header=False)) as w:
            for group in range(source.num_row_groups):
                w.write_table(source.read_row_group(group))
