"""A bidirectional buck-boost converter between one storage element (battery or ultracapacitor)
and the DC bus: what the topologies of thesis Figs. II-4 and II-5 put in front of a storage
element that the selected topology (Fig. II-6) leaves on the bus.

Two ways of running it (``mode``):

* ``bus_voltage``: the cascade of the vehicle's BAT converter (thesis Figs. III-1, III-7): an
  outer PI on the bus-voltage error gives the storage-side current reference within
  [i_ref_min_a, i_ref_max_a] and the EMS-style limits, an inner PI on the inductor current sets the
  duty cycle with the voltages fed forward. The power stage and both loops are the vehicle's
  converter pair's BAT half (:class:`components.converters.ConverterPair`), so the exact
  piecewise propagation and its validation carry over. The reference is ``v_bus_ref_v``, or with
  ``v_ref_time_constant_s > 0`` the bus voltage itself low-passed with that time constant: the
  converter then answers the bus's fast deviations only (with the battery on the bus, Fig. II-5,
  the bus voltage is the battery's and no fixed reference is reachable). ``restore_gain`` lowers
  the reference by that many volts per volt the storage is below ``v_store_ref_v`` (and raises it
  above), so the converter keeps its storage element charged.

* ``bus_forming``: the converter closes the bus node (Fig. II-4, where no storage element sits on
  the bus): it holds the DC link, the capacitance ``dc_link_capacitance_f`` of the converters'
  output capacitors, against the current the other converters and the load put into it (held
  over the step), C dv/dt = i_fc_bus + i_bat_bus - i_load + i_bus. Its outer PI on the DC-link
  voltage (pole placement on the plant eta v_store / (v_bus C) at ``forming_bandwidth_hz``) sets
  the storage current reference within its limits, with the integrator held while the reference
  is saturated; the inner current loop (1 kHz, fifty times faster) is taken as tracking its
  reference. The bus power is the storage's through the efficiency, i_bus = eta v_store i / v
  (discharging) or v_store i / (eta v) (charging). The step is integrated by RK4 in substeps of at
  most ``FORMING_SUBSTEP_S``; the currents it reports are the step's means, so the storage behind
  it is charged with what flowed. The set point droops with the storage's voltage,
  ``v_bus_ref_v + droop_v_per_v * (v_store - v_store_ref_v)``, which tells the other converters'
  bus-voltage loops how charged the storage is; ``droop_v_per_v = C_store v_store / (C_bus v_bus)``
  makes them see the bus capacitance they were designed for (docs/topologies.md). A DC link that
  falls to the storage's voltage cannot be held by a boost stage: that is an error.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, fields

from .control.pi import hz_to_rad_s, pole_placement_pi
from .converters import (
    MODE_BOOST,
    MODE_BUCK,
    MODE_IDLE,
    ConverterDatasheet,
    ConverterInputs,
    ConverterPair,
    ConverterState,
)
from .parameters import (
    ParameterError,
    dataclass_from_table,
    load_table,
    require_finite_input,
    require_in_range,
    require_non_negative,
    require_positive,
)

DATA_FILE = "storage_converter.toml"
MODES = ("bus_voltage", "bus_forming")
FORMING_SUBSTEP_S = 1e-3
"""RK4 substep of the bus-forming loop: a twentieth of the 20 Hz loop's period (the answer moves by
less than 1e-6 V against 0.1 ms substeps, tests/unit/test_storage_converter.py)."""


@dataclass(frozen=True)
class StorageConverterDatasheet:
    efficiency: float
    inductance_h: float
    v_bus_ref_v: float
    duty_max: float
    idle_current_a: float
    i_ref_max_a: float
    i_ref_min_a: float
    current_loop_bandwidth_hz: float
    current_loop_damping: float
    kp_v_a_per_v: float
    ki_v_a_per_vs: float
    v_ref_time_constant_s: float
    v_store_ref_v: float
    restore_gain: float
    droop_v_per_v: float
    dc_link_capacitance_f: float
    forming_bandwidth_hz: float
    forming_damping: float

    @classmethod
    def default(cls, **overrides) -> StorageConverterDatasheet:
        return dataclass_from_table(cls, load_table(DATA_FILE), **overrides)

    def validate(self) -> None:
        require_in_range("efficiency", self.efficiency, 1e-3, 1.0)
        for name in (
            "inductance_h",
            "v_bus_ref_v",
            "current_loop_bandwidth_hz",
            "current_loop_damping",
            "v_store_ref_v",
            "dc_link_capacitance_f",
            "forming_bandwidth_hz",
            "forming_damping",
        ):
            require_positive(name, getattr(self, name))
        for name in (
            "idle_current_a",
            "kp_v_a_per_v",
            "ki_v_a_per_vs",
            "v_ref_time_constant_s",
            "restore_gain",
            "droop_v_per_v",
        ):
            require_non_negative(name, getattr(self, name))
        require_in_range("duty_max", self.duty_max, 0.01, 0.99)
        if not self.i_ref_min_a <= 0.0 <= self.i_ref_max_a:
            raise ParameterError(
                "i_ref_max_a" if self.i_ref_max_a < 0 else "i_ref_min_a",
                f"the current range [{self.i_ref_min_a}, {self.i_ref_max_a}] A must include zero",
            )

    def pair_datasheet(self) -> ConverterDatasheet:
        """The converter pair's datasheet whose BAT half is this converter (its FC half stays idle)."""
        return dataclasses.replace(
            ConverterDatasheet.default(),
            efficiency=self.efficiency,
            bat_inductance_h=self.inductance_h,
            v_bus_ref_v=self.v_bus_ref_v,
            duty_max=self.duty_max,
            idle_current_a=self.idle_current_a,
            bat_ref_max_a=self.i_ref_max_a,
            bat_ref_min_a=self.i_ref_min_a,
            current_loop_bandwidth_hz=self.current_loop_bandwidth_hz,
            current_loop_damping=self.current_loop_damping,
        )


@dataclass(slots=True)
class StorageConverterState:
    i_a: float = 0.0
    """Inductor (storage-side) current, positive when discharging the storage."""
    z: float = 0.0
    """Integral of the current-loop error (A s)."""
    zv: float = 0.0
    """Integral of the bus-voltage error (V s)."""
    v_ref_v: float = 0.0
    """The tracking reference (``v_ref_time_constant_s > 0``); 0 until the bus is first seen."""
    v_link_v: float = 0.0
    """bus_forming: the DC-link voltage; 0 until the first step (it starts at its set point)."""
    z_link: float = 0.0
    """bus_forming: integral of the DC-link voltage error (V s)."""


@dataclass(slots=True)
class StorageConverterInputs:
    v_bus_v: float
    v_store_v: float
    i_max_a: float
    i_chg_max_a: float
    i_load_a: float = 0.0
    i_fc_bus_a: float = 0.0
    i_bat_bus_a: float = 0.0

    def validate(self) -> None:
        for name in STORAGE_INPUT_NAMES:
            require_finite_input(name, getattr(self, name))
        for name in ("i_max_a", "i_chg_max_a"):
            if getattr(self, name) < 0:
                raise ValueError(f"input '{name}' is a limit and must not be negative, got {getattr(self, name)}")


STORAGE_INPUT_NAMES = tuple(f.name for f in fields(StorageConverterInputs))


@dataclass(slots=True)
class StorageConverterOutputs:
    i_store_a: float
    """Storage-side current, positive when discharging the storage."""
    i_bus_a: float
    """Current into the bus."""
    v_bus_v: float
    """The bus voltage: held by this converter in ``bus_forming``, the input otherwise."""
    d_boost: float
    d_buck: float
    mode: int
    i_ref_a: float
    v_ref_v: float
    p_loss_w: float


class CannotHoldBus(ValueError):
    """The bus-forming converter's storage is not up, or its DC link fell to the storage's voltage."""


class StorageConverter:
    def __init__(self, datasheet: StorageConverterDatasheet | None = None, mode: str = "bus_voltage"):
        if mode not in MODES:
            raise ParameterError("mode", f"unknown mode '{mode}'; valid: {', '.join(MODES)}")
        self.datasheet = ds = datasheet or StorageConverterDatasheet.default()
        ds.validate()
        self.mode = mode
        gains = {"pi_kp": ds.kp_v_a_per_v, "pi_ki": ds.ki_v_a_per_vs}
        self.pair = ConverterPair(ds.pair_datasheet(), gains, battery_control="pi")
        plant = ds.efficiency * ds.v_store_ref_v / (ds.v_bus_ref_v * ds.dc_link_capacitance_f)
        self.forming_gains = pole_placement_pi(plant, hz_to_rad_s(ds.forming_bandwidth_hz), ds.forming_damping)
        """The DC-link loop's PI (A/V, A/(V s)), by pole placement as the pair's voltage loops."""

    def initial_state(self) -> StorageConverterState:
        return StorageConverterState()

    def limits(self, inputs: StorageConverterInputs) -> tuple[float, float]:
        """The storage current's range: the datasheet's saturation within the outside limits."""
        ds = self.datasheet
        return max(ds.i_ref_min_a, -inputs.i_chg_max_a), min(ds.i_ref_max_a, inputs.i_max_a)

    def reference(self, state: StorageConverterState, v_bus: float, v_store: float, dt_s: float) -> float:
        """bus_voltage: the bus-voltage reference over the coming step (advances the tracking filter)."""
        ds = self.datasheet
        if ds.v_ref_time_constant_s > 0.0:
            if state.v_ref_v <= 0.0:
                state.v_ref_v = v_bus
            else:
                state.v_ref_v += (v_bus - state.v_ref_v) * -math.expm1(-dt_s / ds.v_ref_time_constant_s)
            base = state.v_ref_v
        else:
            base = ds.v_bus_ref_v
        return base + ds.restore_gain * (v_store - ds.v_store_ref_v)

    def set_point_v(self, v_store: float) -> float:
        """bus_forming: the DC-link set point, drooping with the storage's voltage."""
        ds = self.datasheet
        return ds.v_bus_ref_v + ds.droop_v_per_v * (v_store - ds.v_store_ref_v)

    def step(
        self, state: StorageConverterState, inputs: StorageConverterInputs, dt_s: float
    ) -> StorageConverterOutputs:
        if self.mode == "bus_forming":
            return self.forming_step(state, inputs, dt_s)
        v_ref = self.reference(state, inputs.v_bus_v, inputs.v_store_v, dt_s)
        pair_state = ConverterState(bat_i_a=state.i_a, bat_z=state.z, bat_zv=state.zv)
        out = self.pair.step(
            pair_state,
            ConverterInputs(inputs.v_bus_v, 0.0, inputs.v_store_v, 0.0, inputs.i_max_a, inputs.i_chg_max_a),
            dt_s,
            v_ref,
        )
        state.i_a, state.z, state.zv = pair_state.bat_i_a, pair_state.bat_z, pair_state.bat_zv
        return StorageConverterOutputs(
            out.i_bat_a,
            out.i_bat_bus_a,
            inputs.v_bus_v,
            out.d_bat_boost,
            out.d_bat_buck,
            out.bat_mode,
            out.i_bat_ref_a,
            v_ref,
            out.p_bat_loss_w,
        )

    def outputs_at_rest(self, state: StorageConverterState, inputs: StorageConverterInputs) -> StorageConverterOutputs:
        """The outputs before the first step: no current yet; bus_forming holds its set point."""
        if self.mode == "bus_forming":
            v_store = self._storage_up(inputs)
            v_ref = self.set_point_v(v_store)
            state.v_link_v = v_ref
            return StorageConverterOutputs(0.0, 0.0, v_ref, 0.0, 0.0, MODE_IDLE, 0.0, v_ref, 0.0)
        return StorageConverterOutputs(
            state.i_a, 0.0, inputs.v_bus_v, 0.0, 0.0, MODE_IDLE, 0.0, state.v_ref_v or self.datasheet.v_bus_ref_v, 0.0
        )

    @staticmethod
    def _storage_up(inputs: StorageConverterInputs) -> float:
        if inputs.v_store_v <= 0.0:
            raise CannotHoldBus(
                f"input 'v_store_v' = {inputs.v_store_v:g} V: a bus-forming converter needs its storage up"
            )
        return inputs.v_store_v

    def forming_step(
        self, state: StorageConverterState, inputs: StorageConverterInputs, dt_s: float
    ) -> StorageConverterOutputs:
        """The DC link and its voltage loop over ``dt_s`` (RK4 substeps), the other currents held;
        the currents returned are the step's means."""
        ds = self.datasheet
        v_s = self._storage_up(inputs)
        v_ref = self.set_point_v(v_s)
        if state.v_link_v <= 0.0:
            state.v_link_v = v_ref
        i_ext = inputs.i_fc_bus_a + inputs.i_bat_bus_a - inputs.i_load_a
        low, high = self.limits(inputs)
        kp, ki = self.forming_gains.kp, self.forming_gains.ki
        eta, c = ds.efficiency, ds.dc_link_capacitance_f
        k_dis, k_chg = eta * v_s, v_s / eta

        def rates(v: float, z: float) -> tuple[float, float, float, float]:
            """dv/dt, dz/dt, the storage current and the bus power."""
            e = v_ref - v
            raw = kp * e + ki * z
            r = low if raw < low else high if raw > high else raw
            p_bus = (k_dis if r >= 0.0 else k_chg) * r
            held = (raw > high and e > 0.0) or (raw < low and e < 0.0)  # anti-windup
            return (i_ext + p_bus / v) / c, 0.0 if held else e, r, p_bus

        n = max(1, math.ceil(dt_s / FORMING_SUBSTEP_S - 1e-9))
        h = dt_s / n
        v, z = state.v_link_v, state.z_link
        r_sum = p_sum = 0.0
        for _ in range(n):
            a_v, a_z, a_r, a_p = rates(v, z)
            b_v, b_z, b_r, b_p = rates(v + 0.5 * h * a_v, z + 0.5 * h * a_z)
            c_v, c_z, c_r, c_p = rates(v + 0.5 * h * b_v, z + 0.5 * h * b_z)
            d_v, d_z, d_r, d_p = rates(v + h * c_v, z + h * c_z)
            v += h * (a_v + 2.0 * b_v + 2.0 * c_v + d_v) / 6.0
            z += h * (a_z + 2.0 * b_z + 2.0 * c_z + d_z) / 6.0
            r_sum += (a_r + 2.0 * b_r + 2.0 * c_r + d_r) / 6.0
            p_sum += (a_p + 2.0 * b_p + 2.0 * c_p + d_p) / 6.0
            if v <= v_s:
                raise CannotHoldBus(
                    f"the DC link fell to {v:.4g} V, the storage's {v_s:.4g} V: a boost stage "
                    f"cannot hold it (the others draw {-i_ext:.4g} A)"
                )
        state.v_link_v, state.z_link = v, z
        i_store, p_bus = r_sum / n, p_sum / n
        _, _, r_end, _ = rates(v, z)
        d = 1.0 - v_s / v
        return StorageConverterOutputs(
            i_store,
            p_bus / v,
            v,
            d if r_end >= 0.0 else 0.0,
            0.0 if r_end >= 0.0 else 1.0 - d,
            (MODE_BOOST if r_end > 0 else MODE_BUCK) if r_end else MODE_IDLE,
            r_end,
            v_ref,
            v_s * i_store - p_bus,
        )
