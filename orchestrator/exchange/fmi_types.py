"""A variable's type named the FMI 2.0 way, whatever the FMU's FMI version.

This project's FMUs come as FMI 2.0 and FMI 3.0 builds with the same variables; 3.0 names the types
``Float64`` and ``Int32`` where 2.0 says ``Real`` and ``Integer`` (``Boolean`` and ``String`` are
the same). Code that handles both (the master, the SSP export, the parameter checks) asks
:func:`kind` instead of reading the type name itself.
"""

from __future__ import annotations

FMI3_TYPE = {"Real": "Float64", "Integer": "Int32", "Boolean": "Boolean", "String": "String"}
"""Each FMI 2.0 type's name in FMI 3.0 (the model description's element, the calls' suffix)."""
_KIND = {fmi3: fmi2 for fmi2, fmi3 in FMI3_TYPE.items()}


def kind(variable) -> str:
    """``Real``, ``Integer``, ``Boolean`` or ``String`` for an fmpy model variable of FMI 2.0 or
    3.0 (another FMI 3.0 type keeps its own name)."""
    return _KIND.get(variable.type, variable.type)


def type_name(value_kind: str, fmi3: bool) -> str:
    """The name of the FMI 2.0 type ``value_kind`` in the FMU's version (in fmpy's and the
    standard's function names: ``getReal`` / ``getFloat64``)."""
    return FMI3_TYPE[value_kind] if fmi3 else value_kind
