"""Physics and control of a fuel-cell / battery / ultracapacitor hybrid vehicle, without FMI.

Each model is a frozen parameter dataclass (datasheet values, loaded from :mod:`components.data`),
an extraction step that turns the datasheet into model constants and validates it, a small mutable
state, and a ``step`` function. The FMU wrappers in ``fmus/``, the in-process reference and the
tuner all call the same code.

The records a model makes at every step (its outputs, the converters' inputs) are
``dataclass(slots=True)`` and not frozen, although nothing changes them once made: a frozen
dataclass's ``__init__`` sets each field through ``object.__setattr__``, which for a record of 14
fields costs 4.5 µs against 1.4 µs (CPython 3.11), and the vehicle makes about seven such records
a communication step.

The modules the FMUs step through are type-checked as mypyc compiles them (the FMU build, see
``orchestrator/exchange/compiled.py``): their annotations are the types the values have.
"""
