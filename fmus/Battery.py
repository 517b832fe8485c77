"""Battery.fmu: 4 x Valence U1-12XP Li-ion pack (Tremblay-Dessaint model, Table IV-3).

Input ``i_bat_a`` is the pack current, positive when discharging. The datasheet current limits
are parameters; ``within_limits`` reports whether the present current respects them, and a
violation is logged once per episode (the converter, not the pack, limits the current).
"""

from fmu_support import ComponentSlave, forget_vanished_packages
from pythonfmu import Boolean, DefaultExperiment
from pythonfmu.enums import Fmi2Status

forget_vanished_packages()  # before importing components: see fmu_support
from components.battery import DATA_FILE, BatteryDatasheet  # noqa: E402
from components.battery import Battery as BatteryModel  # noqa: E402


class Battery(ComponentSlave):
    description = "Li-ion battery pack, MathWorks Battery block (Tremblay-Dessaint), 48 V 40 Ah"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=100.0, step_size=0.01)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        defaults = self.register_datasheet(BatteryDatasheet, DATA_FILE)
        self.register_input("i_bat_a", 0.0, "Pack current (A, positive when discharging)")
        self.model = BatteryModel(defaults)
        self.register_state("state", self.model.initial_state())
        self._violating = False
        for name, text in (
            ("v_bat_v", "Pack terminal voltage (V)"),
            ("soc", "State of charge, 1 - it/Q_max (1)"),
            ("p_bat_w", "Pack terminal power, positive when discharging (W)"),
            ("it_ah", "Extracted charge (Ah)"),
            ("i_filtered_a", "Current through the response-time filter, i* (A)"),
            ("v_oc_v", "Equilibrium open-circuit voltage at the extracted charge (V)"),
            ("p_ohmic_w", "Loss in the internal resistance R*i^2 (W)"),
        ):
            self.register_output(name, text)
        self.register_output("within_limits", "Current within the datasheet limits", kind=Boolean)
        self.register_output("limit_active", "Full and charged, or empty and discharged: the charge stays at its "
                                             "bound and the current is not stored", kind=Boolean)
        self.publish(self.model.outputs(self.state, 0.0))

    def exit_initialization_mode(self):
        self.model = BatteryModel(self.datasheet_values(BatteryDatasheet))
        self.check_inputs(0.0)
        initial = self.model.initial_state()
        self.state.it_ah = initial.it_ah
        self.state.i_filtered_a = self.i_bat_a
        self.state.peak_time_s = 0.0
        self.publish(self.model.outputs(self.state, self.i_bat_a))

    def do_step(self, current_time, step_size):
        self.check_inputs(current_time)
        self.model.step(self.state, self.i_bat_a, step_size)
        out = self.model.outputs(self.state, self.i_bat_a)
        self.publish(out)
        if not out.within_limits and not self._violating:
            self.log(f"{self.instance_name}: current {self.i_bat_a:.6g} A at t = "
                     f"{current_time + step_size:.6g} s exceeds the pack's limits", Fmi2Status.warning)
        self._violating = not out.within_limits
        self.warn_while("charge limit", out.limit_active, lambda: (
            f"the pack is {'full' if out.soc >= 0.5 else 'empty'} and current {self.i_bat_a:.6g} A still flows: it is "
            "not stored"), current_time)
        return True
