"""Ultracapacitor.fmu: 120 x BCAP1200 on the DC bus (Stern model, Table IV-4).

The module closes the bus node: its current is ``i_uc_a = i_load_a - i_fc_bus_a - i_bat_bus_a``
and its terminal voltage is the bus voltage ``v_bus_v = V_oc(Q_T) - ESR * i_uc_a``. Both follow
the current inputs at once (direct feedthrough through the ESR), so a master can iterate the bus
node within a step without stepping the FMU.
"""

from fmu_support import ComponentSlave
from pythonfmu import DefaultExperiment, Fmi2Causality, Fmi2Initial, Fmi2Variability, Real

from components.ultracapacitor import DATA_FILE, UltracapacitorDatasheet
from components.ultracapacitor import Ultracapacitor as UltracapacitorModel


class Ultracapacitor(ComponentSlave):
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
        for name, getter, text in (
            ("v_bus_v", lambda: self._outputs().v_bus_v,
             "Terminal voltage of the module = DC bus voltage (V)"),
            ("i_uc_a", self._node_current, "Module current, positive when discharging (A)"),
            ("p_uc_w", lambda: self._outputs().p_uc_w,
             "Module terminal power, positive when discharging (W)"),
        ):
            self.register_variable(Real(name, causality=Fmi2Causality.output,
                                        variability=Fmi2Variability.continuous,
                                        initial=Fmi2Initial.exact, getter=getter, description=text))
        self.soc = 0.0
        self.v_oc_v = 0.0
        self.register_output("soc", "State of charge, Q_T / (C * V_max) (1)")
        self.register_output("v_oc_v", "Open-circuit voltage of the module (V)")
        self._publish_state()

    def _node_current(self) -> float:
        return self.model.node_current(self.i_load_a, self.i_fc_bus_a, self.i_bat_bus_a)

    def _outputs(self):
        return self.model.outputs(self.state, self._node_current())

    def _publish_state(self) -> None:
        out = self._outputs()
        self.soc, self.v_oc_v = out.soc, out.v_oc_v

    def exit_initialization_mode(self):
        self.model = UltracapacitorModel(self.datasheet_values(UltracapacitorDatasheet))
        self.check_inputs(0.0)
        initial = self.model.initial_state()
        self.state.q_c, self.state.rest_time_s, self.state.i_leak_a = initial.q_c, 0.0, 0.0
        self._publish_state()

    def do_step(self, current_time, step_size):
        self.check_inputs(current_time)
        self.model.step(self.state, self._node_current(), step_size)
        self._publish_state()
        return True
