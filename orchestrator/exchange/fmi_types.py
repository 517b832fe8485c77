"""A variable's type named the FMI 2.0 way, whatever the FMU's FMI version.

This project's FMUs come as FMI 2.0 and FMI 3.0 builds with the same variables; 3.0 names the types
``Float64`` and ``Int32`` where 2.0 says ``Real`` and ``Integer`` (``Boolean`` and ``String`` are
the same). Code that handles both (the master, the SSP export, the parameter checks) asks
:func:`kind` instead of reading the type name itself.
"""

from __future__ import annotations

KINDS = ("Real", "Integer", "Boolean", "String")
_FMI3 = {"Float64": "Real", "Int32": "Integer"}


def kind(variable) -> str:
    """``Real``, ``Integer``, ``Boolean`` or ``String`` for an fmpy model variable of FMI 2.0 or
    3.0 (another FMI 3.0 type keeps its own name)."""
    return _FMI3.get(variable.type, variable.type)
