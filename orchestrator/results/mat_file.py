"""The records as a MATLAB file (Level 5 MAT-file, compressed), written a column and a chunk of rows
at a time, so that a 24-hour run's file costs no more memory than a cycle's.

The layout is what ``scipy.io.savemat`` writes for the same data and what MATLAB and Simulink users
load with ``load``: ``time`` as a 1-by-N double, and one struct per instance whose fields are its
variables (``ultracapacitor.v_bus_v`` is ``ultracapacitor.v_bus_v`` in MATLAB too), each a 1-by-N
double. Each top-level variable is one zlib-compressed element (miCOMPRESSED) whose length is
written once its data is; the element sizes inside it follow from the number of rows, known before
the data is read. Format: MathWorks, "MAT-File Format" (Level 5), the data-element and
array-subelement tables.
"""

from __future__ import annotations

import struct
import zlib
from pathlib import Path

import numpy as np

MI_INT8, MI_INT32, MI_UINT32, MI_DOUBLE, MI_MATRIX, MI_COMPRESSED = 1, 5, 6, 9, 14, 15
MX_STRUCT, MX_DOUBLE = 2, 6
MAX_FIELD_NAME = 63
"""MATLAB's longest variable and field name (``namelengthmax``)."""


def _pad8(n: int) -> int:
    return (n + 7) // 8 * 8


def _tag(kind: int, n_bytes: int) -> bytes:
    return struct.pack("<II", kind, n_bytes)


def _name(name: str) -> bytes:
    """The array-name subelement (the small-element form up to four characters)."""
    data = name.encode("ascii")
    if len(data) <= 4:
        return struct.pack("<HH", MI_INT8, len(data)) + data.ljust(4, b"\0")
    return _tag(MI_INT8, len(data)) + data.ljust(_pad8(len(data)), b"\0")


def _matrix_head(mx_class: int, dims: tuple[int, int], name: str, content_after: int) -> bytes:
    """An miMATRIX tag and its flags, dimensions and name; ``content_after`` bytes follow them."""
    head = _tag(MI_UINT32, 8) + struct.pack("<II", mx_class, 0)
    head += _tag(MI_INT32, 8) + struct.pack("<ii", *dims) + _name(name)
    return _tag(MI_MATRIX, len(head) + content_after) + head


def _double_row_head(name: str, n: int) -> bytes:
    return _matrix_head(MX_DOUBLE, (1, n), name, 8 + 8 * n) + _tag(MI_DOUBLE, 8 * n)


def _double_row_size(name: str, n: int) -> int:
    return len(_double_row_head(name, n)) + 8 * n


def _check_name(name: str, what: str) -> None:
    if not (name and len(name) <= MAX_FIELD_NAME and name.isidentifier() and name.isascii()):
        raise ValueError(f"{what} '{name}' is not a MATLAB name (letters, digits, underscores, at most 63)")


class _Compressed:
    """One miCOMPRESSED element: its tag written with a length patched in by :meth:`close`."""

    def __init__(self, f):
        self.f, self.start = f, f.tell()
        self.z = zlib.compressobj()
        self.n = 0
        f.write(_tag(MI_COMPRESSED, 0))

    def write(self, data: bytes) -> None:
        out = self.z.compress(data)
        self.f.write(out)
        self.n += len(out)

    def close(self) -> None:
        out = self.z.flush()
        self.f.write(out)
        self.n += len(out)
        end = self.f.tell()
        self.f.seek(self.start)
        self.f.write(_tag(MI_COMPRESSED, self.n))
        self.f.seek(end)


def write_mat(records, path: Path) -> None:
    """``records`` (a DataFrame or :class:`~orchestrator.results.records.Records` with ``time``
    and ``<instance>.<variable>`` columns) as a MAT-file at ``path``."""
    from orchestrator.results.records import as_records

    records = as_records(records)
    n = len(records)
    groups: dict[str, list[str]] = {}
    for column in records.columns:
        instance, _, variable = column.partition(".")
        _check_name(instance, "instance")
        _check_name(variable, "variable")
        groups.setdefault(instance, []).append(column)

    def column_data(column: str):
        for part in records.column_parts(column):
            yield np.ascontiguousarray(part, dtype="<f8").tobytes()

    with open(path, "wb") as f:
        text = b"MATLAB 5.0 MAT-file, written by fchev-cosim"
        f.write(text.ljust(116, b" ") + b"\0" * 8 + struct.pack("<H", 0x0100) + b"IM")
        element = _Compressed(f)
        element.write(_double_row_head("time", n))
        for data in column_data("time"):
            element.write(data)
        element.close()
        for instance, columns in groups.items():
            fields = [c.partition(".")[2] for c in columns]
            width = max(len(x) for x in fields) + 1
            names = b"".join(x.encode("ascii").ljust(width, b"\0") for x in fields)
            names_element = _tag(MI_INT8, len(names)) + names.ljust(_pad8(len(names)), b"\0")
            width_element = struct.pack("<HHi", MI_INT32, 4, width)
            fields_size = sum(_double_row_size("", n) for _ in fields)
            element = _Compressed(f)
            element.write(
                _matrix_head(MX_STRUCT, (1, 1), instance, len(width_element) + len(names_element) + fields_size)
                + width_element
                + names_element
            )
            for column in columns:
                element.write(_double_row_head("", n))
                for data in column_data(column):
                    element.write(data)
            element.close()
