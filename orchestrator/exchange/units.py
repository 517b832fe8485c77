"""Units for the FMUs' modelDescription.xml, from the unit suffix every variable name carries.

pythonfmu writes no ``unit`` attributes; the build adds ``<UnitDefinitions>`` and a ``unit`` on
each Real variable whose name ends in a known suffix (``_v``, ``_a``, ``_w``, ``_lpm``...), so that
importing tools (OpenModelica, Simulink, other masters) show and check units.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET

# unit name -> (SI base-unit exponents, factor, offset)
UNITS: dict[str, tuple[dict[str, int], float, float]] = {
    "V": ({"kg": 1, "m": 2, "s": -3, "A": -1}, 1.0, 0.0),
    "A": ({"A": 1}, 1.0, 0.0),
    "W": ({"kg": 1, "m": 2, "s": -3}, 1.0, 0.0),
    "J": ({"kg": 1, "m": 2, "s": -2}, 1.0, 0.0),
    "s": ({"s": 1}, 1.0, 0.0),
    "Hz": ({"s": -1}, 1.0, 0.0),
    "g": ({"kg": 1}, 1e-3, 0.0),
    "kg": ({"kg": 1}, 1.0, 0.0),
    "m": ({"m": 1}, 1.0, 0.0),
    "m2": ({"m": 2}, 1.0, 0.0),
    "m/s": ({"m": 1, "s": -1}, 1.0, 0.0),
    "m/s2": ({"m": 1, "s": -2}, 1.0, 0.0),
    "kg/m3": ({"kg": 1, "m": -3}, 1.0, 0.0),
    "l/min": ({"m": 3, "s": -1}, 1e-3 / 60.0, 0.0),
    "A.h": ({"A": 1, "s": 1}, 3600.0, 0.0),
    "1/(A.h)": ({"A": -1, "s": -1}, 1 / 3600.0, 0.0),
    "C": ({"A": 1, "s": 1}, 1.0, 0.0),
    "1/C": ({"A": -1, "s": -1}, 1.0, 0.0),
    "1/s": ({"s": -1}, 1.0, 0.0),
    "Ohm": ({"kg": 1, "m": 2, "s": -3, "A": -2}, 1.0, 0.0),
    "F": ({"kg": -1, "m": -2, "s": 4, "A": 2}, 1.0, 0.0),
    "F/m": ({"kg": -1, "m": -3, "s": 4, "A": 2}, 1.0, 0.0),
    "H": ({"kg": 1, "m": 2, "s": -2, "A": -2}, 1.0, 0.0),
    "V/s": ({"kg": 1, "m": 2, "s": -4, "A": -1}, 1.0, 0.0),
    "V/C": ({"kg": 1, "m": 2, "s": -4, "A": -2}, 1.0, 0.0),
    "V/A": ({"kg": 1, "m": 2, "s": -3, "A": -2}, 1.0, 0.0),
    "J/mol": ({"kg": 1, "m": 2, "s": -2, "mol": -1}, 1.0, 0.0),
    "atm": ({"kg": 1, "m": -1, "s": -2}, 101325.0, 0.0),
    "degC": ({"K": 1}, 1.0, 273.15),
    "K": ({"K": 1}, 1.0, 0.0),
    "A/V": ({"kg": -1, "m": -2, "s": 3, "A": 2}, 1.0, 0.0),
    "A/(V.s)": ({"kg": -1, "m": -2, "s": 2, "A": 2}, 1.0, 0.0),
    "V/(A.s)": ({"kg": 1, "m": 2, "s": -4, "A": -2}, 1.0, 0.0),
    "A.s": ({"A": 1, "s": 1}, 1.0, 0.0),
    "V.s": ({"kg": 1, "m": 2, "s": -2, "A": -1}, 1.0, 0.0),
    "W/s": ({"kg": 1, "m": 2, "s": -4}, 1.0, 0.0),
    "%": ({}, 0.01, 0.0),
    "%/h": ({"s": -1}, 0.01 / 3600.0, 0.0),
    "1": ({}, 1.0, 0.0),
}

# names without a unit suffix: the converters' loop gains (A/V on the bus-voltage error, V/A on
# the current error) and their integrator states
NAMED = {
    "fc_kpv": "A/V",
    "fc_kiv": "A/(V.s)",
    "fc_kpc": "V/A",
    "fc_kic": "V/(A.s)",
    "bat_kpc": "V/A",
    "bat_kic": "V/(A.s)",
    "pi_kp": "A/V",
    "pi_ki": "A/(V.s)",
    "wnn_kp": "A/V",
    "wnn_ki": "A/(V.s)",
    "rwnn_kp": "A/V",
    "rwnn_ki": "A/(V.s)",
    "rwnn_r": "V/A",  # the RWNN's output feedback: its output current back onto its input error
    "state.fc_z": "A.s",
    "state.bat_z": "A.s",
    "state.fc_zv": "V.s",
    "state.bat_zv": "V.s",
    "state.rwnn_y": "A",
}
NAMED_PATTERNS = (
    (re.compile(r"r?wnn_[ab]_\d+$"), "V"),  # a wavelon's dilation and translation act on the error in V
    (re.compile(r"r?wnn_w_\d+$"), "A"),  # its weight scales its output to a current
)

# name suffix -> unit; the longest matching suffix wins
SUFFIXES = {
    "_v": "V",
    "_a": "A",
    "_w": "W",
    "_s": "s",
    "_hz": "Hz",
    "_g": "g",
    "_kg": "kg",
    "_m": "m",
    "_m2": "m2",
    "_mps": "m/s",
    "_mps2": "m/s2",
    "_kg_per_m3": "kg/m3",
    "_lpm": "l/min",
    "_ah": "A.h",
    "_per_ah": "1/(A.h)",
    "_c": "C",
    "_per_c": "1/C",
    "_per_s": "1/s",
    "_ohm": "Ohm",
    "_f": "F",
    "_f_per_m": "F/m",
    "_h": "H",
    "_v_per_s": "V/s",
    "_v_per_c": "V/C",
    "_j_per_mol": "J/mol",
    "_j": "J",
    "_atm": "atm",
    "_a_per_v": "A/V",
    "_a_per_vs": "A/(V.s)",
    "_v_per_v": "1",
    "_w_per_s": "W/s",
    "_pct": "%",
    "_pct_per_cycle": "%",
    "_pct_per_h": "%/h",
    "temperature_c": "degC",
    "temperature_k": "K",
}


def unit_of(name: str) -> str | None:
    """The unit of a variable from its name; None when the name says none (see :func:`real_unit`)."""
    if name in NAMED:
        return NAMED[name]
    for pattern, unit in NAMED_PATTERNS:
        if pattern.fullmatch(name):
            return unit
    local = name.rsplit(".", 1)[-1]
    best = None
    for suffix, unit in SUFFIXES.items():
        if local.endswith(suffix) and (best is None or len(suffix) > len(best[0])):
            best = (suffix, unit)
    return best[1] if best else None


def unit_element(unit: str, unit_tag: str = "Unit", base_tag: str = "BaseUnit") -> ET.Element:
    """``<Unit name=...><BaseUnit .../></Unit>``: the same shape in FMI 2.0 and SSP 1.0 (whose
    tags are ``ssc:Unit`` and ``ssc:BaseUnit``)."""
    exponents, factor, offset = UNITS[unit]
    element = ET.Element(unit_tag, name=unit)
    base = ET.SubElement(element, base_tag, {k: str(v) for k, v in exponents.items()})
    if factor != 1.0:
        base.set("factor", repr(factor))
    if offset != 0.0:
        base.set("offset", repr(offset))
    return element


def add_units(xml_text: bytes) -> bytes:
    """The modelDescription with UnitDefinitions and unit attributes added."""
    root = ET.fromstring(xml_text)
    used = set()
    for var in root.iter("ScalarVariable"):
        real = var.find("Real")
        if real is None:
            continue
        # a Real whose name carries no unit is a ratio (efficiency, duty cycle, SOC, coefficient)
        unit = unit_of(var.get("name", "")) or "1"
        real.set("unit", unit)
        used.add(unit)
    if used:
        definitions = ET.Element("UnitDefinitions")
        for unit in sorted(used):
            definitions.append(unit_element(unit))
        children = list(root)
        position = next((k + 1 for k, c in enumerate(children) if c.tag in ("CoSimulation", "ModelExchange")), 0)
        root.insert(position, definitions)
    ET.indent(root)
    return ET.tostring(root, encoding="UTF-8", xml_declaration=True)
