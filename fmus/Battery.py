"""Battery.fmu: 4 x Valence U1-12XP Li-ion pack (Tremblay-Dessaint model, Table IV-3).

Input ``i_bat_a`` is the pack current, positive when discharging, when a converter sits between
the pack and the bus (the vehicle's topology). With the pack directly on the bus (the topology of
thesis Fig. II-5) it closes the bus node instead, as the ultracapacitor does in the vehicle: the
node currents ``i_load_a``, ``i_fc_bus_a`` and ``i_uc_bus_a`` are connected and the pack carries
``i_bat_a + i_load_a - i_fc_bus_a - i_uc_bus_a``; its terminal voltage then is the bus voltage and
follows those inputs within a step (recomputed when read). ``modules_in_series`` sizes the string.
The datasheet current limits are parameters; ``within_limits`` reports whether the present current
respects them, and a violation is logged once per episode. The pack's capacity fade (Wang et al.
2011: Ah-throughput, C-rate, cell temperature) accumulates over the run from its current.
"""

import dataclasses

from fchev_fmu.components.battery import DATA_FILE, BatteryDatasheet
from fchev_fmu.components.battery import Battery as BatteryModel
from fchev_fmu.components.wear import PackFade, PackFadeDatasheet, PackFadeState
from fchev_fmu.fmu_support import NodeSlave
from pythonfmu import Boolean, DefaultExperiment
from pythonfmu.enums import Fmi2Status

NODE_INPUTS = ("i_bat_a", "i_load_a", "i_fc_bus_a", "i_uc_bus_a")
DIRECT_FEEDTHROUGH = {name: NODE_INPUTS for name in ("v_bat_v", "p_bat_w", "p_ohmic_w", "p_polarisation_w")}
"""The terminal voltage and power follow the current within a step through the resistance."""


class Battery(NodeSlave):
    INPUT_RANGES = {name: (-2000.0, 2000.0) for name in NODE_INPUTS}
    """About seventeen times the pack's 120 A peak rating: beyond it the model's voltage leaves any
    physical value (a pack at -1e6 A would show 39 kV)."""
    description = "Li-ion battery pack, MathWorks Battery block (Tremblay-Dessaint), U1-12XP modules (4: 48 V 40 Ah)"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=100.0, step_size=0.01)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        defaults = self.register_datasheet(BatteryDatasheet, DATA_FILE)
        self.register_input("i_bat_a", 0.0, "Pack current from a converter (A, positive when discharging)")
        self.register_input("i_load_a", 0.0, "On the bus: current drawn from the bus by the load (A)")
        self.register_input("i_fc_bus_a", 0.0, "On the bus: current into the bus from the FC converter (A)")
        self.register_input("i_uc_bus_a", 0.0, "On the bus: current into the bus from the UC converter (A)")
        self.model = BatteryModel(defaults)
        self.register_state("state", self.model.initial_state())
        self.fade_model = PackFade(self.register_datasheet(PackFadeDatasheet, DATA_FILE), defaults.q_rated_ah)
        self.register_state("fade", PackFadeState())
        self._violating = False
        for name, text in (
            ("v_bat_v", "Pack terminal voltage (V)"),
            ("soc", "State of charge, 1 - it/Q_max (1)"),
            ("p_bat_w", "Pack terminal power, positive when discharging (W)"),
            ("it_ah", "Extracted charge (Ah)"),
            ("i_filtered_a", "Current through the response-time filter, i* (A)"),
            ("v_oc_v", "Equilibrium open-circuit voltage at the extracted charge (V)"),
            ("p_ohmic_w", "Loss in the internal resistance R*i^2 (W)"),
            (
                "p_polarisation_w",
                "Power of the polarisation term, its drop K*Q/(Q-it)*i* (charging K*Q/(it+0.1Q)*i*) times the "
                "current (W): the branch's net energy rate, negative while it gives energy back, not a loss",
            ),
        ):
            self.register_output(name, text)
        for name, text in (
            ("capacity_fade_pct", "Wear: capacity lost since the start of the run, share of the rated capacity (%)"),
            (
                "pack_life_used",
                "Wear: share of the pack's life throughput used, (capacity_fade_pct / end_of_life_fade_pct)^(1/z) (1)",
            ),
            ("throughput_ah", "Wear: charge through the pack since the start of the run, both directions (Ah)"),
        ):
            self.register_output(name, text)
        self.publish(self.fade)
        self.register_output("within_limits", "Current within the datasheet limits", kind=Boolean)
        self.register_output(
            "limit_active",
            "Full and charged, or empty and discharged: the charge stays at its bound and the current is not stored",
            kind=Boolean,
        )
        self.publish(self.model.outputs(self.state, 0.0))

    def _pack_current(self) -> float:
        return self.i_bat_a + self.i_load_a - self.i_fc_bus_a - self.i_uc_bus_a

    def refresh_outputs(self) -> None:
        self.publish(self.model.outputs(self.state, self._pack_current()))

    def exit_initialization_mode(self):
        self.model = BatteryModel(self.datasheet_values(BatteryDatasheet))
        self.fade_model = PackFade(self.datasheet_values(PackFadeDatasheet), self.model.datasheet.q_rated_ah)
        for field in dataclasses.fields(self.fade):
            setattr(self.fade, field.name, 0.0)
        self.publish(self.fade)
        self.check_inputs(0.0)
        initial = self.model.initial_state()
        self.state.it_ah = initial.it_ah
        self.state.i_filtered_a = self._pack_current()
        self.state.peak_time_s = 0.0
        self._refresh()

    def do_step(self, current_time, step_size):
        self.check_inputs(current_time)
        current = self._pack_current()
        self.model.step(self.state, current, step_size)
        out = self.model.outputs(self.state, current)
        self.fade_model.step(self.fade, current, step_size)
        self.publish_with(out, self.fade)
        self._stale = False
        if not out.within_limits and not self._violating:
            self.log(
                f"{self.instance_name}: current {current:.6g} A at t = "
                f"{current_time + step_size:.6g} s exceeds the pack's limits",
                Fmi2Status.warning,
            )
        self._violating = not out.within_limits
        self.warn_while(
            "charge limit",
            out.limit_active,
            lambda: (
                f"the pack is {'full' if out.soc >= 0.5 else 'empty'} and current {current:.6g} A still flows: it is "
                "not stored"
            ),
            current_time,
        )
        return True
