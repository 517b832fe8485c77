"""A run's records read a chunk of rows at a time, so that what is computed from them (claims,
audits, the report's table, the figures) holds one chunk in memory, whatever the run's length.

:class:`Records` is the rows of a table held in memory (a DataFrame: one chunk) or in a Parquet file
the master streamed (one chunk per row group, :data:`orchestrator.results.recorder.CHUNK_ROWS`
rows). Each :class:`Chunk` after the first starts with the row the one before ended with, so a
difference between consecutive rows (a step's length, a step's energy) spans the joint, and
:attr:`Chunk.new` marks the rows no chunk had before (for counts, means and the first time
something happened).
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd


@dataclass(frozen=True)
class Chunk:
    frame: pd.DataFrame
    """``time`` and the columns asked for: the previous chunk's last row first (except in the first
    chunk), then the rows after it."""
    first: bool
    last: bool

    @property
    def new(self) -> slice:
        """The rows no chunk before held."""
        return slice(0 if self.first else 1, None)

    def __getitem__(self, column: str) -> np.ndarray:
        return self.frame[column].to_numpy()

    def __contains__(self, column: str) -> bool:
        return column in self.frame


class Records:
    """The rows of a run's records (a DataFrame, or a Parquet file with a ``time`` column), read
    as :class:`Chunk` objects by :meth:`chunks`."""

    def __init__(self, source: pd.DataFrame | Path | str, columns: list[str] | None = None):
        self.source = source if isinstance(source, pd.DataFrame) else Path(source)
        if isinstance(self.source, pd.DataFrame):
            names = [c for c in self.source.columns if c != "time"]
        else:
            import pyarrow.parquet as pq

            names = pq.ParquetFile(self.source).schema_arrow.names[1:]
        self.columns = list(names if columns is None else columns)

    def __len__(self) -> int:
        if isinstance(self.source, pd.DataFrame):
            return len(self.source)
        import pyarrow.parquet as pq

        return pq.ParquetFile(self.source).metadata.num_rows

    def __contains__(self, column: str) -> bool:
        return column in self.columns

    def time_span(self) -> tuple[float, float]:
        """The first and the last row's time."""
        first = last = None
        for chunk in self.chunks([]):
            t = chunk["time"]
            if len(t):
                first = float(t[0]) if first is None else first
                last = float(t[-1])
        if first is None:
            raise ValueError("the records hold no row")
        return first, last

    def chunks(self, columns: list[str] | None = None) -> Iterator[Chunk]:
        names = ["time", *(self.columns if columns is None else columns)]
        if isinstance(self.source, pd.DataFrame):
            yield Chunk(self.source[names], True, True)
            return
        import pyarrow.parquet as pq

        # no read-ahead cache and no thread pool: a row group at a time is the point
        source = pq.ParquetFile(self.source, pre_buffer=False)
        carried = None
        groups = [g for g in range(source.num_row_groups) if source.metadata.row_group(g).num_rows]
        for n, group in enumerate(groups):
            table = source.read_row_group(group, columns=names, use_threads=False)
            values = np.empty((len(table) + (carried is not None), len(names)))
            for j, column in enumerate(table.columns):
                values[(carried is not None) :, j] = column.to_numpy()
            if carried is not None:
                values[0] = carried
            carried = values[-1].copy()
            yield Chunk(pd.DataFrame(values, columns=names, copy=False), n == 0, n == len(groups) - 1)
        if not groups:
            yield Chunk(pd.DataFrame(np.empty((0, len(names))), columns=names), True, True)

    def column_parts(self, column: str) -> Iterator[np.ndarray]:
        """One column's values in row order, a row group at a time, each row once (for writers
        that need a column whole, in pieces)."""
        if isinstance(self.source, pd.DataFrame):
            yield self.source[column].to_numpy()
            return
        import pyarrow.parquet as pq

        source = pq.ParquetFile(self.source, pre_buffer=False)
        for group in range(source.num_row_groups):
            yield source.read_row_group(group, columns=[column], use_threads=False).column(0).to_numpy()

    def frame(self, columns: list[str] | None = None) -> pd.DataFrame:
        """Every row at once (for the short tables of tests and studies)."""
        parts = [c.frame.iloc[c.new] for c in self.chunks(columns)]
        return pd.concat(parts, ignore_index=True) if len(parts) > 1 else parts[0].reset_index(drop=True)


def as_records(steps) -> Records:
    """``steps`` as :class:`Records` (a DataFrame is one chunk)."""
    return steps if isinstance(steps, Records) else Records(steps)


def first_and_last(steps, columns: list[str]) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """The values of ``columns`` in the first and the last row."""
    first = last = None
    for chunk in as_records(steps).chunks(columns):
        rows = chunk.frame[columns].to_numpy()
        if len(rows):
            first = tuple(map(float, rows[0])) if first is None else first
            last = tuple(map(float, rows[-1]))
    if first is None:
        raise ValueError("the records hold no row")
    return first, last


def column_mean(steps, column: str) -> float:
    """The mean of a column over every row (values that are not a number left out)."""
    total, count = 0.0, 0
    for chunk in as_records(steps).chunks([column]):
        values = chunk[column][chunk.new]
        known = ~np.isnan(values)
        total += float(np.sum(values[known]))
        count += int(np.count_nonzero(known))
    return total / count if count else float("nan")


def forward_steps(chunk: Chunk) -> tuple[pd.DataFrame, np.ndarray]:
    """The rows of ``chunk`` whose following step this chunk holds, each with that step's length
    (the run's last row with 0): the rows of records judged over the step after them, each row
    once over the chunks."""
    t = chunk["time"]
    if chunk.last:
        return chunk.frame, np.diff(t, append=t[-1]) if len(t) else t
    return chunk.frame.iloc[:-1], np.diff(t)
