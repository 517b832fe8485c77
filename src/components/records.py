"""The records a model makes at every step (its outputs, the converters' inputs).

They are slots dataclasses and are not frozen, although nothing changes them once made: a frozen
dataclass's ``__init__`` sets each field through ``object.__setattr__``, which for a record of 14
fields costs 4.5 µs against 1.4 µs (CPython 3.11), and the vehicle makes about seven such records
a communication step.
"""

from __future__ import annotations

from dataclasses import dataclass

step_record = dataclass(slots=True)
"""Class decorator for a record made every step."""
