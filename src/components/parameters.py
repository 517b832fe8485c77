"""Parameter tables: datasheet values kept as data, each with its unit, description and source.

A table is a TOML file in :mod:`components.data`::

    title = "Hydrogenics HyPM HD12 PEM fuel cell stack"
    source = "Thesis Table IV-2; Appendix B-1"

    [parameters.n_cells]
    value = 65
    unit = "1"
    description = "Number of cells in series"
    source = "Table IV-2"

Component models take their parameters as frozen dataclasses whose field names are the
table's keys; :func:`dataclass_from_table` builds one from a table (with overrides), and
the FMU wrappers register one FMU parameter per entry.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, TypeVar

T = TypeVar("T")


class ParameterError(ValueError):
    """A parameter value from which no valid model can be built.

    ``name`` is the parameter's name as the table and the FMU spell it.
    """

    def __init__(self, name: str, message: str):
        super().__init__(f"parameter '{name}': {message}")
        self.name = name
        self.reason = message


DATA_PACKAGE = f"{__package__}.data"
"""The shipped data files' package: ``components.data``, or the copy inside an FMU's resources."""


def data_files():
    """The folder of the shipped data files (an importlib resource: also inside a wheel)."""
    return resources.files(DATA_PACKAGE)


@dataclass(frozen=True)
class Parameter:
    """One datasheet value with its metadata."""

    name: str
    value: float | int | str
    unit: str
    description: str
    source: str


@dataclass(frozen=True)
class ParameterTable:
    """A named set of parameters loaded from a data file."""

    title: str
    source: str
    parameters: dict[str, Parameter]

    def values(self) -> dict[str, Any]:
        return {name: p.value for name, p in self.parameters.items()}


def load_table(filename: str, directory: str | Path | None = None) -> ParameterTable:
    """Load a parameter table from ``directory``, by default the files shipped in
    :mod:`components.data`."""
    if directory is None:
        text = data_files().joinpath(filename).read_text(encoding="utf-8")
    else:
        text = (Path(directory) / filename).read_text(encoding="utf-8")
    raw = tomllib.loads(text)
    params = {}
    for name, entry in raw["parameters"].items():
        params[name] = Parameter(
            name=name,
            value=entry["value"],
            unit=entry.get("unit", ""),
            description=entry.get("description", ""),
            source=entry.get("source", raw.get("source", "")),
        )
    return ParameterTable(title=raw.get("title", filename), source=raw.get("source", ""), parameters=params)


def dataclass_from_table(cls: type[T], table: ParameterTable, **overrides: Any) -> T:
    """Build the parameter dataclass ``cls`` from a table, with values overridden by keyword."""
    fields = {f.name for f in dataclasses.fields(cls)}  # type: ignore[arg-type]  # cls is a dataclass
    unknown = set(overrides) - fields
    if unknown:
        raise ParameterError(sorted(unknown)[0], f"unknown parameter of {cls.__name__}")
    values = {k: v for k, v in table.values().items() if k in fields}
    values.update(overrides)
    missing = fields - set(values)
    if missing:
        raise ParameterError(sorted(missing)[0], f"missing from table '{table.title}'")
    return cls(**values)


def require_finite(name: str, value: float) -> None:
    if not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ParameterError(name, f"must be a finite number, got {value!r}")


def require_positive(name: str, value: float) -> None:
    require_finite(name, value)
    if value <= 0:
        raise ParameterError(name, f"must be positive, got {value!r}")


def require_non_negative(name: str, value: float) -> None:
    require_finite(name, value)
    if value < 0:
        raise ParameterError(name, f"must not be negative, got {value!r}")


def require_in_range(name: str, value: float, low: float, high: float) -> None:
    """Require ``low <= value <= high``."""
    require_finite(name, value)
    if not low <= value <= high:
        raise ParameterError(name, f"must lie in [{low}, {high}], got {value!r}")


def require_count(name: str, value: float) -> None:
    """Require a whole number of at least one (cells, modules, layers)."""
    require_finite(name, value)
    if value < 1 or value != int(value):
        raise ParameterError(name, f"must be a whole number >= 1, got {value!r}")


def require_finite_input(name: str, value: float) -> None:
    """Reject a NaN or infinite input signal (raised as a plain ValueError)."""
    if not math.isfinite(value):
        raise ValueError(f"input '{name}' is not finite: {value!r}")
