"""Physics and control of a fuel-cell / battery / ultracapacitor hybrid vehicle, without FMI.

Each model is a frozen parameter dataclass (datasheet values, loaded from :mod:`components.data`),
an extraction step that turns the datasheet into model constants and validates it, a small mutable
state, and a ``step`` function. The FMU wrappers in ``fmus/``, the in-process reference and the
tuner all call the same code.
"""
