"""The run's sources and car as its evaluation reads them: the stack's, the pack's and the
ultracapacitor's datasheets and the car's data with the run's parameter values, resolved once
before the run starts. A value a run sets (``battery.q_rated_ah``, ``fuel_cell.n_cells``, the car's
mass) is then the one its demand check, audits, SOC correction and cost use; an instance the
system does not have (an SSP of other components) leaves its part None."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any


def _datasheet(cls, data_file: str, parameters: dict[str, Any]):
    """``cls``'s shipped datasheet (``data_file`` of :mod:`components.data`, the one its FMU reads)
    with the parameters of the run that are its fields."""
    from components.parameters import dataclass_from_table, load_table

    names = {f.name for f in dataclasses.fields(cls)}
    return dataclass_from_table(cls, load_table(data_file), **{k: v for k, v in parameters.items() if k in names})


@dataclass(frozen=True)
class Sources:
    car: Any = None
    """:class:`components.vehicle.Vehicle` of the drive cycle's instance (the thesis's car)."""
    stack: Any = None
    """:class:`components.fuel_cell.FuelCellDatasheet`."""
    pack: Any = None
    """:class:`components.battery.BatteryDatasheet` of the string (``modules_in_series``)."""
    pack_q_max_ah: float | None = None
    """The pack model's maximum capacity (the SOC's 100 %), from its datasheet's fit."""
    uc: Any = None
    """:class:`components.ultracapacitor.UltracapacitorDatasheet`."""

    def stack_model(self):
        """:class:`components.fuel_cell.FuelCell` of the run's stack (its flows at a current)."""
        from components.fuel_cell import FuelCell

        return FuelCell(self.stack)

    @property
    def ratings(self) -> dict[str, float]:
        """The stack's rated power (kW, at its maximum operating point) and the pack's rated energy
        (kWh, nominal voltage times rated capacity): what a replacement costs is priced per kW and
        per kWh."""
        ratings = {}
        if self.stack is not None:
            ratings["stack_kw"] = self.stack.v_at_i_max_v * self.stack.i_max_a / 1e3
        if self.pack is not None:
            ratings["pack_kwh"] = self.pack.v_nom_v * self.pack.q_rated_ah / 1e3
        return ratings


def sources_of(system) -> Sources:
    """The :class:`Sources` of a system description, by the FMU model of each instance; a parameter
    value no model can be built from is refused naming the instance and the parameter."""
    from components.parameters import ParameterError
    from orchestrator.system import ConfigurationError

    found: dict[str, Any] = {}
    for component in system.components:
        try:
            found.update(_source(Path(component.fmu).stem, component.parameters))
        except ParameterError as exc:  # as the FMU would refuse it, named by its instance
            raise ConfigurationError(f"parameter '{component.name}.{exc.name}': {exc.reason}") from None
    return Sources(**found)


def _source(model: str, parameters: dict[str, Any]) -> dict[str, Any]:
    """The :class:`Sources` fields one instance of the FMU ``model`` gives."""
    from components import battery, fuel_cell, ultracapacitor, vehicle

    if model == "DriveCycle":
        return {"car": _datasheet(vehicle.Vehicle, vehicle.VEHICLE_PRESETS["thesis"], parameters)}
    if model == "FuelCell":
        return {"stack": _datasheet(fuel_cell.FuelCellDatasheet, fuel_cell.DATA_FILE, parameters)}
    if model == "Battery":
        datasheet = _datasheet(battery.BatteryDatasheet, battery.DATA_FILE, parameters)
        return {"pack": datasheet.pack(), "pack_q_max_ah": battery.extract_constants(datasheet).q_max_ah}
    if model == "Ultracapacitor":
        return {"uc": _datasheet(ultracapacitor.UltracapacitorDatasheet, ultracapacitor.DATA_FILE, parameters)}
    return {}
