"""Which recorded signal plays which role in a topology: the one place the evaluation (claims,
audits, limits, report, regulation measures, tuning and studies) learns where a quantity is.

A role's signal is, by default, a variable of the FMU that provides it (:data:`FMU_ROLES`: the
FMUs' variable names are a contract, docs/fmus), prefixed with the name of the topology's instance
of that FMU: the battery's state of charge is ``<the Battery instance>.soc`` whatever the instance
is called. What the wiring decides is the system description's ``[signals]`` table: the bus
voltage (the element that closes the bus node), and any role whose default does not hold in that
topology, given another signal, or ``""`` where the topology has no such quantity (the battery's
converter current when the battery sits on the bus). ``converter_losses`` lists every converter's
loss signal. A consumer asks :meth:`Roles.has` and leaves out what does not apply."""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field

FMU_ROLES: dict[str, tuple[str, str]] = {
    # the drive cycle's load
    "load_power": ("DriveCycle", "p_load_w"),
    "load_current": ("DriveCycle", "i_load_a"),
    "speed": ("DriveCycle", "speed_mps"),
    "cycle_duration": ("DriveCycle", "cycle_duration_s"),
    # the fuel cell stack
    "fc_voltage": ("FuelCell", "v_fc_v"),
    "fc_power": ("FuelCell", "p_fc_w"),
    "fc_efficiency": ("FuelCell", "efficiency"),
    "h2_used": ("FuelCell", "h2_used_g"),
    "h2_consumed": ("FuelCell", "h2_consumed_g"),
    "h2_flow": ("FuelCell", "h2_flow_lpm"),
    "h2_stoich_flow": ("FuelCell", "h2_stoich_lpm"),
    "h2_utilisation": ("FuelCell", "u_h2"),
    "fc_open_circuit_voltage": ("FuelCell", "e_oc_v"),
    "fc_activation_loss_voltage": ("FuelCell", "v_act_v"),
    "fc_ohmic_loss_voltage": ("FuelCell", "v_ohm_v"),
    "fc_voltage_decay": ("FuelCell", "voltage_decay_pct"),
    "fc_cell_voltage_loss": ("FuelCell", "cell_voltage_loss_v"),
    "fc_life_used": ("FuelCell", "stack_life_used"),
    "fc_starts": ("FuelCell", "starts"),
    "fc_load_change_cycles": ("FuelCell", "load_change_cycles"),
    "fc_low_power_time": ("FuelCell", "low_power_time_s"),
    "fc_high_power_time": ("FuelCell", "high_power_time_s"),
    # the battery
    "battery_voltage": ("Battery", "v_bat_v"),
    "battery_soc": ("Battery", "soc"),
    "battery_power": ("Battery", "p_bat_w"),
    "battery_open_circuit_voltage": ("Battery", "v_oc_v"),
    "battery_ohmic_loss": ("Battery", "p_ohmic_w"),
    "battery_polarisation_loss": ("Battery", "p_polarisation_w"),
    "battery_capacity_fade": ("Battery", "capacity_fade_pct"),
    "battery_life_used": ("Battery", "pack_life_used"),
    "battery_throughput": ("Battery", "throughput_ah"),
    # the ultracapacitor, at its own terminals
    "uc_voltage": ("Ultracapacitor", "v_bus_v"),
    "uc_current": ("Ultracapacitor", "i_uc_a"),
    "uc_power": ("Ultracapacitor", "p_uc_w"),
    "uc_soc": ("Ultracapacitor", "soc"),
    "uc_stored_energy": ("Ultracapacitor", "e_stored_j"),
    "uc_terminal_energy": ("Ultracapacitor", "e_terminal_j"),
    "uc_loss_energy": ("Ultracapacitor", "e_loss_j"),
    # the converter pair: the FC's boost and the battery's buck-boost
    "fc_current": ("Converters", "i_fc_a"),
    "fc_bus_current": ("Converters", "i_fc_bus_a"),
    "fc_current_ref": ("Converters", "i_fc_ref_a"),
    "fc_duty": ("Converters", "d_fc"),
    "fc_converter_loss": ("Converters", "p_fc_loss_w"),
    "battery_current": ("Converters", "i_bat_a"),
    "battery_bus_current": ("Converters", "i_bat_bus_a"),
    "battery_current_ref": ("Converters", "i_bat_ref_a"),
    "battery_boost_duty": ("Converters", "d_bat_boost"),
    "battery_buck_duty": ("Converters", "d_bat_buck"),
    "battery_converter_loss": ("Converters", "p_bat_loss_w"),
    # a storage element's own converter (Figs. II-4, II-5: the ultracapacitor's)
    "storage_converter_current": ("StorageConverter", "i_store_a"),
    "storage_converter_bus_current": ("StorageConverter", "i_bus_a"),
    "storage_converter_loss": ("StorageConverter", "p_loss_w"),
    # the EMS's references and limits
    "fc_power_ref": ("EMS", "p_fc_ref_w"),
    "filtered_load_power": ("EMS", "p_load_filtered_w"),
    "fc_current_max": ("EMS", "i_fc_max_a"),
    "battery_discharge_max": ("EMS", "i_bat_max_a"),
    "battery_charge_max": ("EMS", "i_bat_chg_max_a"),
    "decision_wall_time": ("EMS", "decision_wall_time_s"),
    "decisions": ("EMS", "decisions"),
}
"""Role -> (the FMU that provides it, its variable): the default of every role but the wiring's."""

WIRED_ROLES = ("bus_voltage", "storage_converter_store_voltage")
"""Roles only the system description can say: no FMU variable is it in every topology (the bus
voltage; the voltage of the storage behind a StorageConverter, its storage element's output)."""
LIST_ROLES = ("converter_losses",)
"""Roles that are a list of signals."""
ROLE_NAMES = (*WIRED_ROLES, *FMU_ROLES, *LIST_ROLES)


class RoleError(ValueError):
    """A system description's ``[signals]`` names an unknown role, or a role's signal is missing."""


@dataclass(frozen=True)
class Roles:
    """Role -> the recorded column (``instance.variable``) in one topology; ``lists`` the roles that
    are lists of columns."""

    columns: Mapping[str, str] = field(default_factory=dict)
    lists: Mapping[str, tuple[str, ...]] = field(default_factory=dict)

    @classmethod
    def of(cls, signals: Mapping, instances: Mapping[str, str]) -> Roles:
        """The roles of a system: ``signals`` its ``[signals]`` table, ``instances`` instance name ->
        FMU model name. An FMU present once gives its roles their defaults; ``signals`` sets or
        (with ``""``) removes a role."""
        unknown = sorted(set(signals) - set(ROLE_NAMES))
        if unknown:
            raise RoleError(f"[signals]: unknown role(s) {', '.join(unknown)}; the roles are {', '.join(ROLE_NAMES)}")
        by_model: dict[str, list[str]] = {}
        for instance, model in instances.items():
            by_model.setdefault(model, []).append(instance)
        columns = {}
        for role, (model, variable) in FMU_ROLES.items():
            if len(by_model.get(model, ())) == 1:
                columns[role] = f"{by_model[model][0]}.{variable}"
        lists = {}
        for role, value in signals.items():
            if role in LIST_ROLES:
                lists[role] = tuple(value)
            elif value:
                columns[role] = str(value)
            else:
                columns.pop(role, None)
        return cls(columns, lists)

    def has(self, *roles: str) -> bool:
        return all(r in self.columns or r in self.lists for r in roles)

    def __getitem__(self, role: str) -> str:
        try:
            return self.columns[role]
        except KeyError:
            raise RoleError(f"this topology has no signal for the role '{role}'") from None

    def get(self, role: str, default: str | None = None) -> str | None:
        return self.columns.get(role, default)

    def many(self, role: str) -> tuple[str, ...]:
        """A list role's columns (empty when the topology has none)."""
        return self.lists.get(role, ())

    def uc_on_the_bus(self) -> bool:
        """Whether the ultracapacitor closes the bus node (its terminals are the bus), as in the vehicle."""
        return self.has("uc_voltage", "bus_voltage") and self["uc_voltage"] == self["bus_voltage"]

    def present(self, roles: Iterable[str]) -> list[str]:
        """The columns of those of ``roles`` this topology has, in order, once each."""
        return list(dict.fromkeys(self.columns[r] for r in roles if r in self.columns))
