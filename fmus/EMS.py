"""EMS.fmu: the energy management system (thesis Sec. 4.7).

``strategy`` (``flc``; ``ann``, the network trained from ``flc``; ``rule``, a thermostat; ``ecms``,
the equivalent consumption minimisation with SOC feedback) sets
the FC power from the 25 s low-pass filtered load power and the battery SOC; the SOC supervision
adds the recharging power below 60 % and stops charging at 90 %. ``fuzzy_rules_file`` ("" for
the shipped design ``ems_fuzzy.toml``, ``calibrated`` for the sets calibrated to the thesis's
operating points, or a file) holds the membership functions and the rules of Table IV-13;
``ann_weights_file`` ("" for the shipped ``ann_ems.json``, ``thesis`` for the shipped (80, 60, 30)
network, ``calibrated`` for the network trained from the calibrated sets, or a weights file) the
network's weights.
"""

from dataclasses import fields
from pathlib import Path

from fchev_fmu.components.drive_cycle import load_cycle
from fchev_fmu.components.ems.ann import load_network
from fchev_fmu.components.ems.fuzzy import default_surface
from fchev_fmu.components.ems.learned import load_policy
from fchev_fmu.components.ems.mpc import DEFAULT_PREDICTOR, PREDICTORS
from fchev_fmu.components.ems.strategies import (
    DATA_FILE,
    NAMED_NETWORKS,
    NAMED_POLICIES,
    NAMED_RULES,
    STRATEGIES,
    EmsParameters,
    EmsState,
    EnergyManager,
    shipped_file,
)
from fchev_fmu.components.vehicle import LoadProfile, load_vehicle
from fchev_fmu.fmu_support import ComponentSlave
from pythonfmu import DefaultExperiment, Integer, String


class EMS(ComponentSlave):
    description = "Energy management: fuzzy (Table IV-13), neural, rule-based or ECMS FC power, SOC supervision"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=100.0, step_size=0.1)
    INPUT_RANGES = {
        "soc_bat": (0.0, 1.0),
        "soc_uc": (0.0, 1.2),  # charged to its surge voltage, a bank's SOC (charge over rated) passes 1
        "p_load_w": (-1e6, 1e6),
        "p_fc_request_w": (-1e6, 1e6),
    }
    """A state of charge is a fraction (an SOC in percent, 52.36, is refused naming the input); the
    powers far beyond every rating. The bus voltage, which a strategy only reads, is the bus's to
    judge (the Ultracapacitor and the master's physical ranges)."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.register_datasheet(EmsParameters, DATA_FILE)
        self.register_parameter(
            "strategy", "flc", f"FC power strategy, one of the registered: {', '.join(STRATEGIES)}", kind=String
        )
        self.register_parameter(
            "fuzzy_rules_file",
            "",
            "Membership functions and rules of the "
            "flc strategy ('' = shipped design, 'calibrated' = "
            "calibrated to the thesis, or a file)",
            kind=String,
        )
        self.register_parameter(
            "ann_weights_file",
            "",
            "Weights of the ann strategy's network "
            "('' = shipped, 'thesis' = the shipped (80, 60, 30) "
            "network, 'calibrated' = trained from the calibrated "
            "sets, or a file)",
            kind=String,
        )
        self.register_parameter(
            "learned_policy_file",
            "",
            "The learned strategy's policy ('' = the shipped one, trained by train-policy, or a policy file)",
            kind=String,
        )
        self.register_parameter(
            "mpc_predictor",
            DEFAULT_PREDICTOR,
            f"The mpc strategy's load predictor, one of {', '.join(PREDICTORS)}",
            kind=String,
        )
        self.register_parameter(
            "preview_cycle",
            "",
            "The cycle the preview predictor is given: a shipped cycle's name or a cycle file, driven by the "
            "shipped vehicle ('' = none)",
            kind=String,
        )
        for name, start, text in (
            ("p_load_w", 0.0, "Load power drawn from the bus (W)"),
            ("soc_bat", 0.7, "Battery state of charge (1)"),
            ("soc_uc", 0.85, "Ultracapacitor state of charge (1); not used by flc or rule"),
            ("v_fc_v", 52.5, "FC stack voltage (V, > 0)"),
            ("v_bus_v", 300.0, "DC bus voltage (V); not used by flc or rule"),
            ("p_fc_request_w", 0.0, "FC bus power asked for from outside (W); read by the external strategy only"),
        ):
            self.register_input(name, start, text)
        self.model = None
        self.register_state("state", EmsState())
        for name, text in (
            ("p_fc_ref_w", "FC power reference, bus side (W)"),
            ("i_fc_max_a", "FC current limit, p_fc_ref_w / (v_fc_v * 0.88), capped at the rating (A)"),
            ("i_bat_max_a", "Battery discharge current limit (A)"),
            ("i_bat_chg_max_a", "Battery charge current limit, 0 while the battery is full (A)"),
            ("p_load_filtered_w", "Load power after the 25 s low-pass filter (W)"),
            (
                "decision_wall_time_s",
                "Wall-clock time of the strategy's last plan (s; 0 for a strategy that does not plan)",
            ),
        ):
            self.register_output(name, text)
        self.register_output(
            "decisions", "Plans the strategy has made (1; 0 for a strategy that does not plan)", kind=Integer
        )
        self.register_output(
            "supervisor_mode",
            "SOC supervision: 0 normal, 1 recharging by the FC, 2 full (charging stopped)",
            kind=Integer,
        )

    def exit_initialization_mode(self):
        params = self.datasheet_values(EmsParameters)
        rules = shipped_file(self.fuzzy_rules_file, NAMED_RULES, self.data_dir)
        surface = default_surface(rules) if self.strategy == "flc" else None
        network, options = None, {}
        if self.strategy == "learned":
            options["policy"] = load_policy(shipped_file(self.learned_policy_file, NAMED_POLICIES, self.data_dir))
        if self.strategy == "ann":
            network = load_network(shipped_file(self.ann_weights_file, NAMED_NETWORKS, self.data_dir))
        if self.strategy == "mpc":
            options["predictor"] = self.mpc_predictor
            if self.preview_cycle:
                options["preview"] = self._preview(self.preview_cycle)
        self.model = EnergyManager(params, self.strategy, surface, network, **options)
        self.check_inputs(0.0)
        initial = self.model.initial_state(self.p_load_w, self.soc_bat)
        for field in fields(EmsState):  # the registered state object itself, reset
            setattr(self.state, field.name, getattr(initial, field.name))
        self.state.p_fc_request_w, self.state.v_bus_v = self.p_fc_request_w, self.v_bus_v
        self._publish()

    def _preview(self, cycle):
        """The load the shipped vehicle draws on ``cycle``, as the DriveCycle FMU draws it: its mean
        over an interval (the cycle repeats past its end)."""
        profile = LoadProfile(load_cycle(cycle, search=[Path(self.resources) / "cycles"]), load_vehicle(), "repeat")
        return profile.mean_power_w

    def _publish(self):
        out = self.model.outputs(self.state, self.soc_bat, self.v_fc_v)
        self.publish(out)
        self.supervisor_mode = int(out.supervisor_mode)
        self.state.p_fc_previous_w = out.p_fc_ref_w
        self.decision_wall_time_s = getattr(self.model.decide, "last_wall_time_s", 0.0)
        self.decisions = int(self.state.decisions)

    def do_step(self, current_time, step_size):
        self.check_inputs(current_time)
        self.warn_while(
            "fc down",
            not self.v_fc_v > 0,
            lambda: f"input 'v_fc_v' = {self.v_fc_v:g} V: the stack is not up, no FC current is allowed until it is",
            current_time,
        )
        self.model.step(self.state, self.p_load_w, self.soc_bat, step_size)
        self.state.p_fc_request_w, self.state.v_bus_v = self.p_fc_request_w, self.v_bus_v
        self._publish()
        return True
