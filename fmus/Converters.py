"""Converters.fmu: the FC boost and BAT buck-boost converters with their cascade controllers.

Selectors (String parameters): ``battery_control`` (``pi``, ``wnn_pi``, ``rwnn_pi``) chooses the
BAT converter's outer loop; ``mother_wavelet`` (``mexican_hat``, ``mexican_hat_derivative``,
``morlet``) the wavelet of the networks; ``preset`` ("" for the parameters as set, ``thesis`` for
the thesis' PSO-tuned gains, ``tuned`` for this project's controller study's preset of the selected
controller, or the path of a preset file) overrides the parameters it names. Default gains come
from pole placement (eq. 3.23-3.24); the wavelet-network shapes default to the thesis' Tables
IV-12 and IV-18. The vehicle (``orchestrator/data/vehicle.toml``) runs the tuned presets, set as
parameters.
"""

import dataclasses

from fchev_fmu.components.converters import (
    DATA_FILE,
    ConverterDatasheet,
    ConverterInputs,
    ConverterPair,
    ConverterState,
    default_gains,
    gain_parameter_names,
    load_preset,
)
from fchev_fmu.fmu_support import ComponentSlave
from pythonfmu import DefaultExperiment, Integer, String

INPUTS = (
    ("v_bus_v", 300.0, "DC bus voltage (V)"),
    ("v_fc_v", 52.5, "FC stack voltage (V)"),
    ("v_bat_v", 50.0, "Battery terminal voltage (V)"),
    ("i_fc_max_a", 0.0, "FC current limit from the EMS (A, >= 0)"),
    ("i_bat_max_a", 80.0, "Battery discharge current limit from the EMS (A, >= 0)"),
    ("i_bat_chg_max_a", 20.0, "Battery charge current limit from the EMS (A, >= 0)"),
)
OUTPUTS = (
    ("i_fc_a", "FC current drawn from the stack (A)"),
    ("i_bat_a", "Battery current, positive when discharging (A)"),
    ("i_fc_bus_a", "Current the FC converter feeds into the bus (A)"),
    ("i_bat_bus_a", "Current the BAT converter feeds into the bus, negative when charging (A)"),
    ("d_fc", "FC boost duty cycle (1)"),
    ("d_bat_boost", "BAT converter boost-switch duty cycle d1 (1)"),
    ("d_bat_buck", "BAT converter buck-switch duty cycle d2 (1)"),
    ("i_fc_ref_a", "FC current reference from the outer voltage loop (A)"),
    ("i_bat_ref_a", "Battery current reference from the outer voltage loop (A)"),
    ("p_fc_loss_w", "FC converter loss: input power at the switch less output (W)"),
    ("p_bat_loss_w", "BAT converter loss: input power at the switch less output (W)"),
)


class Converters(ComponentSlave):
    description = "FC boost and BAT buck-boost averaged converters with cascade bus-voltage control"
    default_experiment = DefaultExperiment(start_time=0.0, stop_time=10.0, step_size=0.01)

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        defaults = self.register_datasheet(ConverterDatasheet, DATA_FILE)
        gains = default_gains(defaults, str(self.data_dir))
        for name in gain_parameter_names():
            self.register_parameter(name, gains[name], _gain_description(name))
        self.register_parameter("battery_control", "wnn_pi", "BAT outer loop: pi, wnn_pi or rwnn_pi", kind=String)
        self.register_parameter(
            "mother_wavelet",
            "mexican_hat",
            "Mother wavelet: mexican_hat, mexican_hat_derivative or morlet",
            kind=String,
        )
        self.register_parameter(
            "preset",
            "",
            "Gain preset overriding the parameters it names: "
            "'' (none), 'thesis', 'tuned' (the controller study's preset of "
            "the selected battery_control), or a preset file",
            kind=String,
        )
        for name, start, text in INPUTS:
            self.register_input(name, start, text)
        self.model = None
        self.register_state("state", ConverterState())
        for name, text in OUTPUTS:
            self.register_output(name, text)
        self.register_output(
            "bat_mode", "BAT converter mode: 1 boost (discharge), -1 buck (charge), 0 idle", kind=Integer
        )

    def exit_initialization_mode(self):
        values = {name: getattr(self, name) for name in self._parameter_names}
        if self.preset:
            values.update(load_preset(self.preset, str(self.data_dir), self.battery_control))
        datasheet = ConverterDatasheet(**{f: values[f] for f in ConverterDatasheet.__dataclass_fields__})
        self.model = ConverterPair(
            datasheet,
            {n: values[n] for n in gain_parameter_names()},
            battery_control=self.battery_control,
            mother_wavelet=self.mother_wavelet,
            data_dir=str(self.data_dir),
        )
        self.check_inputs(0.0)
        self._inputs().validate()
        initial = self.model.initial_state()
        for name in (f.name for f in dataclasses.fields(initial)):
            setattr(self.state, name, getattr(initial, name))

    def _inputs(self) -> ConverterInputs:
        return ConverterInputs(
            self.v_bus_v, self.v_fc_v, self.v_bat_v, self.i_fc_max_a, self.i_bat_max_a, self.i_bat_chg_max_a
        )

    def do_step(self, current_time, step_size):
        inputs = self._inputs()
        try:
            inputs.validate()
        except ValueError as exc:
            raise ValueError(f"{self.instance_name} at t = {current_time:.6g} s: {exc}") from None
        if not (inputs.v_bus_v > 0 and inputs.v_fc_v > 0 and inputs.v_bat_v > 0) or self._warning_active:
            for name in ("v_bus_v", "v_fc_v", "v_bat_v"):
                value = getattr(inputs, name)
                self.warn_while(
                    name,
                    not value > 0,
                    lambda n=name, v=value: (
                        f"input '{n}' = {v:g} V is not up: "
                        f"{'both converters' if n == 'v_bus_v' else 'that converter'} idle until it is"
                    ),
                    current_time,
                )
        self.publish(self.model.step(self.state, inputs, step_size))
        return True


def _gain_description(name: str) -> str:
    loops = {
        "fc_kpv": "FC voltage loop Kp (A/V)",
        "fc_kiv": "FC voltage loop Ki (A/(V s))",
        "fc_kpc": "FC current loop Kp (V/A)",
        "fc_kic": "FC current loop Ki (V/(A s))",
        "bat_kpc": "BAT current loop Kp (V/A)",
        "bat_kic": "BAT current loop Ki (V/(A s))",
    }
    if name in loops:
        return loops[name] + "; default by pole placement"
    kind, _, rest = name.partition("_")
    if rest in ("kp", "ki"):
        return f"{kind.upper()} battery voltage controller {rest.capitalize()} (A/V, A/(V s))"
    what = {"a": "dilation", "b": "translation (V)", "w": "weight (A)"}[rest[0]]
    return f"{kind.upper()} wavelon {rest[2:]} {what}; default thesis Table IV-{12 if kind == 'wnn' else 18}"
