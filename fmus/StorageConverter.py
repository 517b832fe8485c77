"""StorageConverter.fmu: a bidirectional buck-boost converter between one storage element (the
battery or the ultracapacitor) and the DC bus, for the topologies of thesis Figs. II-4 and II-5.

``mode`` (String): ``bus_voltage``, the BAT converter's cascade (outer PI on the bus voltage,
inner PI on the inductor current, averaged power stage propagated exactly over the step) with a
fixed or tracking reference; ``bus_forming``, the converter holds the DC link (its capacitance a
parameter) against the currents ``i_load_a``, ``i_fc_bus_a`` and ``i_bat_bus_a``, with a resolved
voltage loop whose set point droops with the storage voltage,
``v_bus_ref_v + droop_v_per_v * (v_store_v - v_store_ref_v)``; its currents are the step's means. The
defaults serve the 19-cell ultracapacitor of Table IV-5 behind the converter, the battery on the
bus (Fig. II-5); ``orchestrator/data/topologies/`` sets the others.
"""

import dataclasses

from fchev_fmu.components.storage_converter import (
    DATA_FILE,
    CannotHoldBus,
    StorageConverterDatasheet,
    StorageConverterInputs,
    StorageConverterState,
)
from fchev_fmu.components.storage_converter import StorageConverter as StorageConverterModel
from fchev_fmu.fmu_support import ComponentSlave
from pythonfmu import DefaultExperiment, Integer, String

INPUTS = (
    ("v_bus_v", 300.0, "DC bus voltage (V); bus_voltage mode"),
    ("v_store_v", 47.5, "Storage terminal voltage (V)"),
    ("i_max_a", 1000.0, "Storage discharge current limit from outside (A, >= 0); the datasheet's own applies too"),
    ("i_chg_max_a", 1000.0, "Storage charge current limit from outside (A, >= 0); the datasheet's own applies too"),
    ("i_load_a", 0.0, "Current drawn from the bus by the load (A); bus_forming mode"),
    ("i_fc_bus_a", 0.0, "Current into the bus from the FC converter (A); bus_forming mode"),
    ("i_bat_bus_a", 0.0, "Current into the bus from the BAT converter (A); bus_forming mode"),
)
OUTPUTS = (
    ("i_store_a", "Storage-side current, positive when discharging the storage; bus_forming: the step's mean (A)"),
    (
        "i_bus_a",
        "Current the converter feeds into the bus, negative when charging the storage; bus_forming: the "
        "step's mean (A)",
    ),
    ("v_bus_held_v", "DC-link voltage the converter holds (bus_forming); the input v_bus_v otherwise (V)"),
    ("d_boost", "Boost-switch duty cycle (1)"),
    ("d_buck", "Buck-switch duty cycle (1)"),
    ("i_ref_a", "Storage current reference of the outer loop (A)"),
    ("v_ref_v", "Bus-voltage reference of the outer loop over the last step (V)"),
    ("p_loss_w", "Converter loss (W)"),
)


class StorageConverter(ComponentSlave):
    description = (
        "Bidirectional buck-boost averaged converter for a battery or ultracapacitor, cascade bus-voltage control"
    )
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=0.01)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.register_datasheet(StorageConverterDatasheet, DATA_FILE)
        self.register_parameter(
            "mode",
            "bus_voltage",
            "bus_voltage (cascade on the bus voltage) or bus_forming (holds the DC link, the bus node)",
            kind=String,
        )
        for name, start, text in INPUTS:
            self.register_input(name, start, text)
        self.model = None
        self.register_state("state", StorageConverterState())
        for name, text in OUTPUTS:
            self.register_output(name, text)
        self.register_output("conv_mode", "1 boost (discharging the storage), -1 buck (charging), 0 idle", kind=Integer)

    def _inputs(self) -> StorageConverterInputs:
        return StorageConverterInputs(
            self.v_bus_v,
            self.v_store_v,
            self.i_max_a,
            self.i_chg_max_a,
            self.i_load_a,
            self.i_fc_bus_a,
            self.i_bat_bus_a,
        )

    def _publish(self, out) -> None:
        self.publish(out)
        self.v_bus_held_v = out.v_bus_v
        self.conv_mode = int(out.mode)

    def exit_initialization_mode(self):
        datasheet = self.datasheet_values(StorageConverterDatasheet)
        self.model = StorageConverterModel(datasheet, self.mode)
        self.check_inputs(0.0)
        self._inputs().validate()
        initial = self.model.initial_state()
        for name in (f.name for f in dataclasses.fields(initial)):
            setattr(self.state, name, getattr(initial, name))
        try:
            self._publish(self.model.outputs_at_rest(self.state, self._inputs()))
        except CannotHoldBus as exc:
            raise ValueError(f"{self.instance_name} at t = 0 s: {exc}") from None

    def do_step(self, current_time, step_size):
        inputs = self._inputs()
        try:
            inputs.validate()
            out = self.model.step(self.state, inputs, step_size)
        except ValueError as exc:  # CannotHoldBus is one
            raise ValueError(f"{self.instance_name} at t = {current_time:.6g} s: {exc}") from None
        self._publish(out)
        low, high = self.model.limits(inputs)
        self.warn_while(
            "current limit",
            self.model.mode == "bus_forming" and not low < out.i_ref_a < high,
            lambda: (
                f"the storage current is at its limit ({out.i_ref_a:.4g} A): the DC link is not held at "
                f"{out.v_ref_v:.4g} V (it is at {out.v_bus_v:.4g} V)"
            ),
            current_time,
        )
        self.warn_while(
            "storage down",
            self.model.mode == "bus_voltage" and not inputs.v_store_v > 0,
            lambda: f"input 'v_store_v' = {inputs.v_store_v:g} V is not up: the converter is idle until it is",
            current_time,
        )
        return True
