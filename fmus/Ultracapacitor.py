"""Ultracapacitor.fmu: 120 x BCAP1200 on the DC bus (Stern model, Table IV-4).

The module closes the bus node: its current is ``i_uc_a = i_load_a - i_fc_bus_a - i_bat_bus_a``
and its terminal voltage is the bus voltage ``v_bus_v = V_oc(Q_T) - ESR * i_uc_a``. Both follow
the current inputs at once (direct feedthrough through the ESR): they are recomputed whenever
inputs are set, so a master can iterate the bus node within a step without stepping the FMU.
"""

from fchev_fmu.components.ultracapacitor import DATA_FILE, UltracapacitorDatasheet
from fchev_fmu.components.ultracapacitor import Ultracapacitor as UltracapacitorModel
from fchev_fmu.fmu_support import NodeSlave
from pythonfmu import Boolean, DefaultExperiment

DIRECT_FEEDTHROUGH = {
    name: ("i_load_a", "i_fc_bus_a", "i_bat_bus_a") for name in ("v_bus_v", "i_uc_a", "p_uc_w", "p_loss_w")
}
"""Outputs that follow the inputs within a step: the node current and the terminal voltage through
the ESR."""


class Ultracapacitor(NodeSlave):
    INPUT_RANGES = {name: (-10000.0, 10000.0) for name in ("i_load_a", "i_fc_bus_a", "i_bat_bus_a")}
    """Ten times the BCAP1200's short-circuit current order (about 1 kA): beyond it the module's voltage
    leaves any physical value in one step (at 1e6 A it would show -70 kV)."""
    description = "Ultracapacitor module on the DC bus, MathWorks Supercapacitor block (Stern), 10 F"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=100.0, step_size=0.01)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        defaults = self.register_datasheet(UltracapacitorDatasheet, DATA_FILE)
        self.register_input("i_load_a", 0.0, "Current drawn from the bus by the load (A)")
        self.register_input("i_fc_bus_a", 0.0, "Current into the bus from the FC converter (A)")
        self.register_input("i_bat_bus_a", 0.0, "Current into the bus from the BAT converter (A)")
        self.model = UltracapacitorModel(defaults)
        self.register_state("state", self.model.initial_state())
        for name, text in (
            ("v_bus_v", "Terminal voltage of the module = DC bus voltage (V)"),
            ("i_uc_a", "Module current, positive when discharging (A)"),
            ("p_uc_w", "Module terminal power, positive when discharging (W)"),
            ("soc", "State of charge, Q_T / (C * V_max) (1)"),
            ("v_oc_v", "Open-circuit voltage of the module (V)"),
            ("e_stored_j", "Energy stored: the open-circuit voltage integrated over the charge (J)"),
            ("p_loss_w", "Loss in the ESR plus the self-discharge (W)"),
            ("e_terminal_j", "Energy delivered at the terminals so far, with the current each step held (J)"),
            ("e_loss_j", "ESR and self-discharge loss so far (J)"),
        ):
            self.register_output(name, text)
        self.register_output(
            "limit_active",
            "Empty and discharged, or at the surge voltage and charged: the charge "
            "stays at its bound and the current is not stored",
            kind=Boolean,
        )
        self._refresh()

    def _node_current(self) -> float:
        return self.model.node_current(self.i_load_a, self.i_fc_bus_a, self.i_bat_bus_a)

    def refresh_outputs(self) -> None:
        self.publish(self.model.outputs(self.state, self._node_current()))

    def exit_initialization_mode(self):
        self.model = UltracapacitorModel(self.datasheet_values(UltracapacitorDatasheet))
        self.check_inputs(0.0)
        initial = self.model.initial_state()
        self.state.q_c, self.state.rest_time_s, self.state.i_leak_a = initial.q_c, 0.0, 0.0
        self.state.e_terminal_j = self.state.e_loss_j = 0.0
        self._refresh()

    def do_step(self, current_time, step_size):
        self.check_inputs(current_time)
        self.model.step(self.state, self._node_current(), step_size)
        self._refresh()
        self.warn_while(
            "charge limit",
            self.limit_active,
            lambda: (
                f"the module is {'at its surge voltage' if self.soc > 0.5 else 'empty'} and current "
                f"{self.i_uc_a:.6g} A still flows: it is not stored"
            ),
            current_time,
        )
        return True
