"""The converter pair: FC boost and BAT buck-boost, averaged models with cascade control.

Averaged power stage (thesis Sec. 2.4-2.6, Appendix C-2), inductor current i (A) on the source side:

    FC boost:        L di/dt = V_fc  - (1 - d)  V_bus      I_bus = eta (1 - d) i
    BAT boost (i>0): L di/dt = V_bat - (1 - d1) V_bus      I_bus = eta (1 - d1) i
    BAT buck  (i<0): L di/dt = V_bat - d2 V_bus            I_bus = d2 i / eta

Control (thesis Figures III-1, III-6, III-7): per converter an outer bus-voltage loop on
e = V_ref - V_bus gives the current reference, limited to [0, i_fc_max] (FC) or
[-i_bat_chg_max, i_bat_max] (BAT, intersected with the controller's own saturation); an inner PI on
the current sets the duty cycle. The inner PI commands the inductor voltage u, and the duty cycle
realises it with the measured voltages (feed-forward), d = 1 - (V_in - u)/V_bus, so the current
loop sees the plant 1/(L s) of eq. 3.24 at any operating point.

Why this is exact at any communication step (validated from 1 ms to 0.5 s): over a step the FMU's inputs (the voltages,
the limits) are held. The outer PI's output is then piecewise linear in time (a ramp that may stop
at a limit; see :func:`components.control.pi.output_segments`), and the inner loop with its plant
is linear, so each piece is propagated by the exact transition matrix of the 2-state inner loop
(in closed form, :mod:`components.control.propagator`; cached per piece length). Only when the
duty cycle a current step demands leaves [0, duty_max] (a large jump of the reference) is the
step integrated in substeps with the duty clamped and the inner integrator held (anti-windup).
The RWNN runs at its own sample time; the WNN and RWNN outputs are held over a step like the
error they see.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields

from .control.pi import (
    PIController,
    PIGains,
    check_limits,
    clamp,
    hz_to_rad_s,
    output_segments,
    pole_placement_pi,
)
from .control.propagator import ramp_propagator
from .control.wavelet import MOTHER_WAVELETS, RecurrentWaveletNetwork, WaveletNetwork
from .parameters import (
    ParameterError,
    data_files,
    dataclass_from_table,
    load_table,
    require_finite,
    require_finite_input,
    require_in_range,
    require_non_negative,
    require_positive,
)

DATA_FILE = "converters.toml"
THESIS_PRESET_FILE = "battery_control_thesis.toml"
THESIS_FC_LOOP_FILE = "converters_fc_loop_thesis.toml"
"""The FC converter as the thesis has it (Sec. 3.1): its loop on the single 300 V reference."""
TUNED_PRESET_FILE = "battery_control_tuned.toml"
"""Each battery controller tuned by the controller study (``python -m orchestrator controller-study``):
one table per controller with its parameters and their provenance (cycle, seed, fitness history)."""
BATTERY_CONTROLS = ("pi", "wnn_pi", "rwnn_pi")
WNN_SIZE = 8
RWNN_SIZE = 4
SUBSTEP_S = 20e-6
PROPAGATOR_CACHE_SIZE = 4096
MODE_IDLE, MODE_BOOST, MODE_BUCK = 0, 1, -1


@dataclass(frozen=True)
class ConverterDatasheet:
    efficiency: float
    fc_inductance_h: float
    fc_capacitance_f: float
    bat_inductance_h: float
    bat_capacitance_f: float
    v_bus_ref_v: float
    duty_max: float
    idle_current_a: float
    bat_ref_max_a: float
    bat_ref_min_a: float
    current_loop_bandwidth_hz: float
    current_loop_damping: float
    fc_voltage_loop_bandwidth_hz: float
    bat_voltage_loop_bandwidth_hz: float
    voltage_loop_damping: float
    bus_capacitance_f: float
    v_fc_design_v: float
    v_bat_design_v: float
    rwnn_sample_time_s: float
    morlet_frequency: float
    rwnn_phi: float
    rwnn_r: float
    fc_v_ref_offset_v: float
    fc_ref_min_a: float = 0.0

    @classmethod
    def default(cls, **overrides) -> ConverterDatasheet:
        return dataclass_from_table(cls, load_table(DATA_FILE), **overrides)

    def validate(self) -> None:
        require_in_range("efficiency", self.efficiency, 1e-3, 1.0)
        for name in (
            "fc_inductance_h",
            "bat_inductance_h",
            "v_bus_ref_v",
            "current_loop_bandwidth_hz",
            "current_loop_damping",
            "fc_voltage_loop_bandwidth_hz",
            "bat_voltage_loop_bandwidth_hz",
            "voltage_loop_damping",
            "bus_capacitance_f",
            "v_fc_design_v",
            "v_bat_design_v",
            "rwnn_sample_time_s",
        ):
            require_positive(name, getattr(self, name))
        require_non_negative("fc_capacitance_f", self.fc_capacitance_f)
        require_non_negative("bat_capacitance_f", self.bat_capacitance_f)
        require_non_negative("idle_current_a", self.idle_current_a)
        require_finite("fc_v_ref_offset_v", self.fc_v_ref_offset_v)
        require_in_range("fc_ref_min_a", self.fc_ref_min_a, 0.0, 320.0)
        require_in_range("duty_max", self.duty_max, 0.01, 0.99)
        check_limits(self.bat_ref_min_a, self.bat_ref_max_a, "bat_ref_min_a", "bat_ref_max_a")
        if self.bat_ref_max_a < 0 or self.bat_ref_min_a > 0:
            raise ParameterError(
                "bat_ref_max_a" if self.bat_ref_max_a < 0 else "bat_ref_min_a",
                "the battery controller's saturation must include zero current",
            )


def design_gains(ds: ConverterDatasheet) -> dict[str, float]:
    """Default loop gains by pole placement (eq. 3.23-3.24) from the datasheet's design inputs.

    Current loops: plant 1/(L s) with u in volts. Voltage loops: the bus capacitance fed through
    the converter, d(V_bus)/dt = eta * V_in / V_bus / C_bus * i (i in source amperes)."""
    w_c = hz_to_rad_s(ds.current_loop_bandwidth_hz)
    fc_c = pole_placement_pi(1.0 / ds.fc_inductance_h, w_c, ds.current_loop_damping)
    bat_c = pole_placement_pi(1.0 / ds.bat_inductance_h, w_c, ds.current_loop_damping)
    g_fc = ds.efficiency * ds.v_fc_design_v / ds.v_bus_ref_v / ds.bus_capacitance_f
    g_bat = ds.efficiency * ds.v_bat_design_v / ds.v_bus_ref_v / ds.bus_capacitance_f
    fc_v = pole_placement_pi(g_fc, hz_to_rad_s(ds.fc_voltage_loop_bandwidth_hz), ds.voltage_loop_damping)
    bat_v = pole_placement_pi(g_bat, hz_to_rad_s(ds.bat_voltage_loop_bandwidth_hz), ds.voltage_loop_damping)
    return {
        "fc_kpv": fc_v.kp,
        "fc_kiv": fc_v.ki,
        "fc_kpc": fc_c.kp,
        "fc_kic": fc_c.ki,
        "bat_kpc": bat_c.kp,
        "bat_kic": bat_c.ki,
        "pi_kp": bat_v.kp,
        "pi_ki": bat_v.ki,
        "wnn_kp": bat_v.kp,
        "wnn_ki": bat_v.ki,
        "rwnn_kp": bat_v.kp,
        "rwnn_ki": bat_v.ki,
    }


def thesis_network_defaults(data_dir: str | None = None) -> dict[str, float]:
    """The wavelet-network shapes of the thesis preset (a, b, w): the default networks."""
    values = load_table(THESIS_PRESET_FILE, data_dir).values()
    return {k: v for k, v in values.items() if k.startswith(("wnn_a", "wnn_b", "wnn_w", "rwnn_a", "rwnn_b", "rwnn_w"))}


def load_tuned_preset(battery_control: str, data_dir: str | None = None) -> dict[str, float]:
    """The study-tuned parameters of ``battery_control`` (:data:`TUNED_PRESET_FILE`)."""
    import tomllib
    from pathlib import Path

    if data_dir is None:
        text = data_files().joinpath(TUNED_PRESET_FILE).read_text(encoding="utf-8")
    else:
        text = (Path(data_dir) / TUNED_PRESET_FILE).read_text(encoding="utf-8")
    raw = tomllib.loads(text)
    if battery_control not in raw:
        held = ", ".join(k for k in raw if isinstance(raw[k], dict))
        raise ParameterError(
            "preset", f"no tuned preset for battery control '{battery_control}' in {TUNED_PRESET_FILE}; it holds {held}"
        )
    return {name: float(entry["value"]) for name, entry in raw[battery_control]["parameters"].items()}


def load_preset(preset: str, data_dir: str | None = None, battery_control: str = "wnn_pi") -> dict[str, float]:
    """Parameter values of a named preset (``thesis``; ``thesis_fc_loop``, the FC loop on the
    thesis's single reference; ``tuned``, the study's preset of
    ``battery_control``) or a preset file (TOML with a ``[parameters]`` table of
    ``name = {value = ...}``, as the tuner writes). The keys must be converter parameters."""
    from pathlib import Path

    if preset == "thesis":
        values = load_table(THESIS_PRESET_FILE, data_dir).values()
    elif preset == "thesis_fc_loop":
        values = load_table(THESIS_FC_LOOP_FILE, data_dir).values()
    elif preset == "tuned":
        values = load_tuned_preset(battery_control, data_dir)
    else:
        path = Path(preset)
        if not path.is_file():
            raise ParameterError(
                "preset", f"'{preset}' is neither 'thesis', 'thesis_fc_loop', 'tuned' nor an existing preset file"
            )
        try:
            values = load_table(path.name, path.parent).values()
        except Exception as exc:
            raise ParameterError("preset", f"{path}: not a preset file ({exc})") from None
    known = set(gain_parameter_names()) | {f for f in ConverterDatasheet.__dataclass_fields__}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ParameterError("preset", f"unknown parameter '{unknown[0]}' in preset '{preset}'")
    return values


def gain_parameter_names() -> list[str]:
    names = [
        "fc_kpv",
        "fc_kiv",
        "fc_kpc",
        "fc_kic",
        "bat_kpc",
        "bat_kic",
        "pi_kp",
        "pi_ki",
        "wnn_kp",
        "wnn_ki",
        "rwnn_kp",
        "rwnn_ki",
    ]
    names += [f"wnn_{p}_{k}" for p in "abw" for k in range(1, WNN_SIZE + 1)]
    names += [f"rwnn_{p}_{k}" for p in "abw" for k in range(1, RWNN_SIZE + 1)]
    return names


def default_gains(ds: ConverterDatasheet, data_dir: str | None = None) -> dict[str, float]:
    """Pole-placement loop gains and the thesis' network shapes; ``data_dir`` is where the data
    files are read from (default: the shipped package data)."""
    return {**design_gains(ds), **thesis_network_defaults(data_dir)}


class InnerCurrentLoop:
    """Inductor with its feed-forward-linearised PI: x = (i, z), L di/dt = kp (r - i) + ki z,
    dz/dt = r - i. Propagated exactly for a reference r(t) = r0 + s t."""

    def __init__(self, inductance_h: float, gains: PIGains):
        self.inductance_h = inductance_h
        self.kp, self.ki = gains.kp, gains.ki
        self._cache: dict[float, tuple[float, ...]] = {}

    def _coefficients(self, tau: float) -> tuple[float, ...]:
        """Transition coefficients for a piece of ``tau`` s (closed form, see
        :mod:`components.control.propagator`), kept per piece length: a run meets a few hundred
        distinct lengths (the communication step, the multi-rate steps, the substeps)."""
        c = self._cache.get(tau)
        if c is None:
            c = ramp_propagator(self.kp, self.ki, self.inductance_h, tau)
            if len(self._cache) >= PROPAGATOR_CACHE_SIZE:
                self._cache.clear()
            self._cache[tau] = c
        return c

    def propagate(self, i: float, z: float, r0: float, slope: float, tau: float) -> tuple[float, float]:
        c = self._coefficients(tau)
        return (c[0] * i + c[1] * z + c[2] * r0 + c[3] * slope, c[4] * i + c[5] * z + c[6] * r0 + c[7] * slope)

    def command_v(self, i: float, z: float, r: float) -> float:
        """Inductor voltage the PI commands."""
        return self.kp * (r - i) + self.ki * z


@dataclass(slots=True)
class ConverterState:
    fc_i_a: float = 0.0
    fc_z: float = 0.0
    """Integral of the FC current-loop error (A s)."""
    fc_zv: float = 0.0
    """Integral of the bus-voltage error in the FC outer loop (V s)."""
    bat_i_a: float = 0.0
    bat_z: float = 0.0
    bat_zv: float = 0.0
    rwnn_psi_1: float = 0.0
    rwnn_psi_2: float = 0.0
    rwnn_psi_3: float = 0.0
    rwnn_psi_4: float = 0.0
    rwnn_y: float = 0.0
    rwnn_clock_s: float = 0.0
    """Time since the RWNN's last sample."""


@dataclass(slots=True)
class ConverterInputs:
    v_bus_v: float
    v_fc_v: float
    v_bat_v: float
    i_fc_max_a: float
    i_bat_max_a: float
    i_bat_chg_max_a: float

    def validate(self) -> None:
        """Non-finite values and negative limits are errors. A voltage at or below zero is not: it
        is a bus or source that is not up yet (a master that starts its inputs at 0), and the
        converter concerned stays idle (:meth:`ConverterPair.step`)."""
        for name in CONVERTER_INPUT_NAMES:
            require_finite_input(name, getattr(self, name))
        for name in ("i_fc_max_a", "i_bat_max_a", "i_bat_chg_max_a"):
            if getattr(self, name) < 0:
                raise ValueError(f"input '{name}' is a limit and must not be negative, got {getattr(self, name)}")


CONVERTER_INPUT_NAMES = tuple(f.name for f in fields(ConverterInputs))


@dataclass(slots=True)
class ConverterOutputs:
    i_fc_a: float
    i_bat_a: float
    i_fc_bus_a: float
    i_bat_bus_a: float
    d_fc: float
    d_bat_boost: float
    d_bat_buck: float
    bat_mode: int
    i_fc_ref_a: float
    i_bat_ref_a: float
    p_fc_loss_w: float = 0.0
    """FC converter loss: its input power at the switch less its output, (1 - eta)*(1 - d)*V_bus*i."""
    p_bat_loss_w: float = 0.0
    """BAT converter loss: (1 - eta)*(1 - d1)*V_bus*i boosting, (1/eta - 1)*d2*V_bus*|i| bucking."""


@dataclass
class BatteryController:
    """The selectable outer loop of the BAT converter: PI, WNN-PI or RWNN-PI (PI plus a wavelet
    network on the same voltage error, the network's output added to the PI's).

    The network's output is taken relative to its output at rest (zero error, and for the RWNN
    its settled recurrence): with the thesis' translations b != 0 a network gives a constant bias
    at zero error, which the PI integrator would only have to cancel. Relative to rest the network
    shapes the response to an error and leaves the operating point to the PI."""

    kind: str
    pi: PIController
    wnn: WaveletNetwork | None = None
    rwnn: RecurrentWaveletNetwork | None = None
    rwnn_sample_time_s: float = 0.01
    rest_output: float = 0.0
    _memory: list[float] = field(default_factory=lambda: [0.0] * RWNN_SIZE)

    def network_output(self, error: float, state: ConverterState, dt: float) -> float:
        """The network's contribution held over the coming step; advances the RWNN's clock."""
        if self.kind == "wnn_pi":
            assert self.wnn is not None  # build_battery_controller gives each kind its network
            return self.wnn(error) - self.rest_output
        if self.kind == "rwnn_pi":
            assert self.rwnn is not None
            state.rwnn_clock_s += dt
            if state.rwnn_clock_s + 1e-12 >= self.rwnn_sample_time_s:
                memory = self._memory
                memory[0], memory[1], memory[2], memory[3] = (
                    state.rwnn_psi_1,
                    state.rwnn_psi_2,
                    state.rwnn_psi_3,
                    state.rwnn_psi_4,
                )
                while state.rwnn_clock_s + 1e-12 >= self.rwnn_sample_time_s:
                    state.rwnn_y = self.rwnn.sample(error, memory, state.rwnn_y)
                    state.rwnn_clock_s -= self.rwnn_sample_time_s
                (state.rwnn_psi_1, state.rwnn_psi_2, state.rwnn_psi_3, state.rwnn_psi_4) = memory
            return state.rwnn_y - self.rest_output
        return 0.0

    def initial_state(self) -> ConverterState:
        state = ConverterState()
        if self.kind == "rwnn_pi":
            assert self.rwnn is not None
            memory, y = self.rwnn.rest_state()
            (state.rwnn_psi_1, state.rwnn_psi_2, state.rwnn_psi_3, state.rwnn_psi_4) = memory
            state.rwnn_y = y
        return state


def build_battery_controller(
    kind: str, params: dict[str, float], wavelet: str, ds: ConverterDatasheet
) -> BatteryController:
    if kind not in BATTERY_CONTROLS:
        raise ParameterError("battery_control", f"unknown controller '{kind}'; valid: {', '.join(BATTERY_CONTROLS)}")
    if wavelet not in MOTHER_WAVELETS:
        raise ParameterError(
            "mother_wavelet", f"unknown mother wavelet '{wavelet}'; valid: {', '.join(MOTHER_WAVELETS)}"
        )
    prefix = {"pi": "pi", "wnn_pi": "wnn", "rwnn_pi": "rwnn"}[kind]
    pi = PIController(_gains(params, f"{prefix}_kp", f"{prefix}_ki"))
    if kind == "wnn_pi":
        a, b, w = (tuple(params[f"wnn_{p}_{k}"] for k in range(1, WNN_SIZE + 1)) for p in "abw")
        wnn = WaveletNetwork(a, b, w, wavelet=wavelet, morlet_frequency=ds.morlet_frequency)
        return BatteryController(kind, pi, wnn=wnn, rest_output=wnn(0.0))
    if kind == "rwnn_pi":
        a, b, w = (tuple(params[f"rwnn_{p}_{k}"] for k in range(1, RWNN_SIZE + 1)) for p in "abw")
        rwnn = RecurrentWaveletNetwork(
            a,
            b,
            w,
            self_feedback=(ds.rwnn_phi,) * RWNN_SIZE,
            output_feedback=ds.rwnn_r,
            wavelet=wavelet,
            morlet_frequency=ds.morlet_frequency,
        )
        return BatteryController(
            kind, pi, rwnn=rwnn, rwnn_sample_time_s=ds.rwnn_sample_time_s, rest_output=rwnn.rest_state()[1]
        )
    return BatteryController(kind, pi)


def _gains(params: dict[str, float], kp: str, ki: str) -> PIGains:
    try:
        return PIGains(params[kp], params[ki])
    except ParameterError as exc:
        raise ParameterError(kp if exc.name == "kp" else ki, str(exc).split(": ", 1)[1]) from None


class ConverterPair:
    """Both converters with their cascade controllers."""

    def __init__(
        self,
        datasheet: ConverterDatasheet | None = None,
        gains: dict[str, float] | None = None,
        battery_control: str = "wnn_pi",
        mother_wavelet: str = "mexican_hat",
        data_dir: str | None = None,
    ):
        self.datasheet = ds = datasheet or ConverterDatasheet.default()
        ds.validate()
        missing = set(gain_parameter_names()) - set(gains or {})
        self.gains = {**(default_gains(ds, data_dir) if missing else {}), **(gains or {})}
        self.fc_outer = PIController(_gains(self.gains, "fc_kpv", "fc_kiv"))
        self.fc_inner = InnerCurrentLoop(ds.fc_inductance_h, _gains(self.gains, "fc_kpc", "fc_kic"))
        self.bat_inner = InnerCurrentLoop(ds.bat_inductance_h, _gains(self.gains, "bat_kpc", "bat_kic"))
        self.bat_outer = build_battery_controller(battery_control, self.gains, mother_wavelet, ds)
        self.battery_control = battery_control

    def initial_state(self) -> ConverterState:
        """Converters idle, controllers at rest."""
        return self.bat_outer.initial_state()

    # -- duty cycles ------------------------------------------------------------------------
    def fc_duty(self, u: float, v_fc: float, v_bus: float) -> float:
        return 1.0 - (v_fc - u) / v_bus

    def bat_duty(self, u: float, v_bat: float, v_bus: float, mode: int) -> float:
        """d1 in boost mode, d2 in buck mode (the same switching node: d2 = 1 - d1)."""
        return 1.0 - (v_bat - u) / v_bus if mode == MODE_BOOST else (v_bat - u) / v_bus

    # -- one converter over one step --------------------------------------------------------
    def _advance_inner(
        self, loop: InnerCurrentLoop, i: float, z: float, pieces, duty_of, du_dd: float, clamp_positive: bool
    ) -> tuple[float, float]:
        """Propagate the inner loop over the reference pieces; fall back to substeps where the
        duty cycle would leave its range. ``duty_of(u)`` is the duty that realises the inductor
        voltage u, ``du_dd`` the inductor voltage per unit of duty."""
        d_max = self.datasheet.duty_max
        for tau, r0, slope in pieces:
            i_new, z_new = loop.propagate(i, z, r0, slope, tau)
            d_start = duty_of(loop.command_v(i, z, r0))
            d_end = duty_of(loop.command_v(i_new, z_new, r0 + slope * tau))
            if 0.0 <= d_start <= d_max and 0.0 <= d_end <= d_max and not (clamp_positive and i_new < 0):
                i, z = i_new, z_new
            else:
                i, z = self._substep(loop, i, z, r0, slope, tau, duty_of, du_dd, clamp_positive)
        return i, z

    def _substep(self, loop, i, z, r0, slope, tau, duty_of, du_dd, clamp_positive):
        """Integrate a piece in which the duty cycle saturates: substeps of SUBSTEP_S, exact where
        unsaturated, the clamped duty's inductor voltage where saturated (the integrator then
        holds). Once the loop is back in range the rest of the piece is propagated exactly."""
        n = max(1, math.ceil(tau / SUBSTEP_S))
        dt = tau / n
        d_max = self.datasheet.duty_max
        inv_l = 1.0 / loop.inductance_h
        for k in range(n):
            t0 = k * dt
            r = r0 + slope * (t0 + 0.5 * dt)
            u = loop.command_v(i, z, r)
            d = duty_of(u)
            if 0.0 <= d <= d_max:
                if k % 8 == 0 and k:
                    rest = tau - t0
                    i_end, z_end = loop.propagate(i, z, r0 + slope * t0, slope, rest)
                    if 0.0 <= duty_of(loop.command_v(i_end, z_end, r0 + slope * tau)) <= d_max and not (
                        clamp_positive and i_end < 0
                    ):
                        return i_end, z_end
                i, z = loop.propagate(i, z, r, 0.0, dt)
            else:
                d_lim = clamp(d, 0.0, d_max)
                i += (u + (d_lim - d) * du_dd) * inv_l * dt
            if clamp_positive and i < 0:
                i = 0.0
        return i, z

    def step(
        self, state: ConverterState, inputs: ConverterInputs, dt_s: float, v_ref_v: float | None = None
    ) -> ConverterOutputs:
        """Advance both converters over ``dt_s`` with the inputs held; outputs at the end.
        ``v_ref_v``: the bus-voltage reference over this step (default the datasheet's).

        With the bus voltage at or below zero (not up yet) both converters are idle and their
        controllers hold; with a source voltage at or below zero that converter is idle."""
        ds = self.datasheet
        v_bus, v_fc, v_bat = inputs.v_bus_v, inputs.v_fc_v, inputs.v_bat_v
        if v_bus <= 0.0:
            state.fc_i_a = state.fc_z = state.bat_i_a = state.bat_z = 0.0
            return ConverterOutputs(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, MODE_IDLE, 0.0, 0.0)
        e = (ds.v_bus_ref_v if v_ref_v is None else v_ref_v) - v_bus

        # FC: outer PI limited to [0, i_fc_max]; the boost only conducts forward
        fc_high = inputs.i_fc_max_a if v_fc > 0.0 else 0.0
        fc_low = min(ds.fc_ref_min_a, fc_high)
        e_fc = e + ds.fc_v_ref_offset_v
        state.fc_zv, fc_pieces = output_segments(self.fc_outer, e_fc, state.fc_zv, dt_s, fc_low, fc_high)
        fc_ref = fc_pieces[-1][1] + fc_pieces[-1][2] * fc_pieces[-1][0]
        if fc_ref <= 0.0 and all(r0 <= 0.0 and slope <= 0.0 for _, r0, slope in fc_pieces):
            # no current asked for: the switch stays open and the diode blocks (V_fc < V_bus), so
            # the inductor current falls to zero within tens of microseconds
            state.fc_i_a, state.fc_z, d_fc = 0.0, 0.0, 0.0
        else:
            state.fc_i_a, state.fc_z = self._advance_inner(
                self.fc_inner,
                state.fc_i_a,
                state.fc_z,
                fc_pieces,
                lambda u: 1.0 - (v_fc - u) / v_bus,
                v_bus,
                clamp_positive=True,
            )
            d_fc = clamp(
                self.fc_duty(self.fc_inner.command_v(state.fc_i_a, state.fc_z, fc_ref), v_fc, v_bus), 0.0, ds.duty_max
            )

        # BAT: selectable outer loop limited to the EMS limits and its own saturation
        bat_up = v_bat > 0.0
        bat_low = max(ds.bat_ref_min_a, -inputs.i_bat_chg_max_a) if bat_up else 0.0
        bat_high = min(ds.bat_ref_max_a, inputs.i_bat_max_a) if bat_up else 0.0
        offset = self.bat_outer.network_output(e, state, dt_s)
        state.bat_zv, bat_pieces = output_segments(self.bat_outer.pi, e, state.bat_zv, dt_s, bat_low, bat_high, offset)
        bat_ref = bat_pieces[-1][1] + bat_pieces[-1][2] * bat_pieces[-1][0]
        mode = MODE_BOOST if bat_ref > ds.idle_current_a else MODE_BUCK if bat_ref < -ds.idle_current_a else MODE_IDLE
        if not bat_up or (mode == MODE_IDLE and abs(state.bat_i_a) <= ds.idle_current_a):
            state.bat_i_a, state.bat_z = 0.0, 0.0
            d1 = d2 = 0.0
        else:
            if mode == MODE_IDLE:
                mode = MODE_BOOST if state.bat_i_a > 0 else MODE_BUCK
            boost = mode == MODE_BOOST
            state.bat_i_a, state.bat_z = self._advance_inner(
                self.bat_inner,
                state.bat_i_a,
                state.bat_z,
                bat_pieces,
                (lambda u: 1.0 - (v_bat - u) / v_bus) if boost else (lambda u: (v_bat - u) / v_bus),
                v_bus if boost else -v_bus,
                clamp_positive=False,
            )
            d = clamp(
                self.bat_duty(self.bat_inner.command_v(state.bat_i_a, state.bat_z, bat_ref), v_bat, v_bus, mode),
                0.0,
                ds.duty_max,
            )
            d1, d2 = (d, 0.0) if mode == MODE_BOOST else (0.0, d)
        i_bat = state.bat_i_a
        eta = ds.efficiency
        i_bat_bus = eta * (1.0 - d1) * i_bat if i_bat >= 0 else d2 * i_bat / eta
        p_bat_loss = (1.0 - eta) * (1.0 - d1) * v_bus * i_bat if i_bat >= 0 else (1.0 / eta - 1.0) * d2 * v_bus * -i_bat
        return ConverterOutputs(
            i_fc_a=state.fc_i_a,
            i_bat_a=i_bat,
            i_fc_bus_a=eta * (1.0 - d_fc) * state.fc_i_a,
            i_bat_bus_a=i_bat_bus,
            d_fc=d_fc,
            d_bat_boost=d1,
            d_bat_buck=d2,
            bat_mode=mode if i_bat != 0.0 else MODE_IDLE,
            i_fc_ref_a=fc_ref,
            i_bat_ref_a=bat_ref,
            p_fc_loss_w=(1.0 - eta) * (1.0 - d_fc) * v_bus * state.fc_i_a,
            p_bat_loss_w=p_bat_loss,
        )
