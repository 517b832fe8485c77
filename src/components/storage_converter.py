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
  the bus and the DC link's capacitance alone cannot hold it over a communication step). Its
  voltage loop is taken as settled (its bandwidth far above the step rate): the bus is held at
  ``v_bus_ref_v + droop_v_per_v * (v_store - v_store_ref_v)``, and the converter carries whatever
  current the node needs, i_bus = i_load - i_fc_bus - i_bat_bus, through its efficiency. The droop
  signals the storage's charge to the bus so that the other converters' bus-voltage loops
  recharge it; with ``droop_v_per_v = C_store * v_store / (C_bus * v_bus)`` they see the bus
  capacitance they were designed for (docs/topologies.md). Asked for more than its current limits,
  it cannot hold the bus: that is an error, not a clamp.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from components.converters import MODE_BOOST, MODE_BUCK, MODE_IDLE, ConverterDatasheet, ConverterInputs, ConverterPair
from components.parameters import (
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
        base = ConverterDatasheet.default()
        return ConverterDatasheet(
            **{
                **base.__dict__,
                "efficiency": self.efficiency,
                "bat_inductance_h": self.inductance_h,
                "v_bus_ref_v": self.v_bus_ref_v,
                "duty_max": self.duty_max,
                "idle_current_a": self.idle_current_a,
                "bat_ref_max_a": self.i_ref_max_a,
                "bat_ref_min_a": self.i_ref_min_a,
                "current_loop_bandwidth_hz": self.current_loop_bandwidth_hz,
                "current_loop_damping": self.current_loop_damping,
            }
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


@dataclass(frozen=True, slots=True)
class StorageConverterInputs:
    v_bus_v: float
    v_store_v: float
    i_max_a: float
    i_chg_max_a: float
    i_load_a: float = 0.0
    i_fc_bus_a: float = 0.0
    i_bat_bus_a: float = 0.0

    def validate(self) -> None:
        for name in StorageConverterInputs.__slots__:
            require_finite_input(name, getattr(self, name))
        for name in ("i_max_a", "i_chg_max_a"):
            if getattr(self, name) < 0:
                raise ValueError(f"input '{name}' is a limit and must not be negative, got {getattr(self, name)}")


@dataclass(frozen=True, slots=True)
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
    """The bus-forming converter would need more current than its limits."""


class StorageConverter:
    def __init__(self, datasheet: StorageConverterDatasheet | None = None, mode: str = "bus_voltage"):
        if mode not in MODES:
            raise ParameterError("mode", f"unknown mode '{mode}'; valid: {', '.join(MODES)}")
        self.datasheet = ds = datasheet or StorageConverterDatasheet.default()
        ds.validate()
        self.mode = mode
        pair_ds = ds.pair_datasheet()
        self.pair = ConverterPair(pair_ds, {"pi_kp": ds.kp_v_a_per_v, "pi_ki": ds.ki_v_a_per_vs}, battery_control="pi")

    def initial_state(self) -> StorageConverterState:
        return StorageConverterState()

    def reference(self, state: StorageConverterState, v_bus: float, v_store: float, dt_s: float) -> float:
        """The bus-voltage reference over the coming step (advances the tracking filter)."""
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

    def step(
        self, state: StorageConverterState, inputs: StorageConverterInputs, dt_s: float
    ) -> StorageConverterOutputs:
        if self.mode == "bus_forming":
            return self.forming_outputs(inputs)
        v_ref = self.reference(state, inputs.v_bus_v, inputs.v_store_v, dt_s)
        pair_state = self._pair_state(state)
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
        """The outputs before the first step (bus_voltage: the present current, no new control action)."""
        if self.mode == "bus_forming":
            return self.forming_outputs(inputs)
        return StorageConverterOutputs(
            state.i_a, 0.0, inputs.v_bus_v, 0.0, 0.0, MODE_IDLE, 0.0, state.v_ref_v or self.datasheet.v_bus_ref_v, 0.0
        )

    @staticmethod
    def _pair_state(state: StorageConverterState):
        from components.converters import ConverterState

        return ConverterState(bat_i_a=state.i_a, bat_z=state.z, bat_zv=state.zv)

    def forming_outputs(self, inputs: StorageConverterInputs) -> StorageConverterOutputs:
        """The bus held by the droop law, the node's current carried (direct feedthrough)."""
        ds = self.datasheet
        v_store = inputs.v_store_v
        if v_store <= 0.0:
            raise CannotHoldBus(f"input 'v_store_v' = {v_store:g} V: a bus-forming converter needs its storage up")
        v_bus = ds.v_bus_ref_v + ds.droop_v_per_v * (v_store - ds.v_store_ref_v)
        if v_bus <= v_store:
            raise CannotHoldBus(
                f"the bus reference {v_bus:.4g} V is not above the storage's {v_store:.4g} V: a boost "
                "stage cannot hold it"
            )
        i_bus = inputs.i_load_a - inputs.i_fc_bus_a - inputs.i_bat_bus_a
        p_bus = v_bus * i_bus
        eta = ds.efficiency
        p_store = p_bus / eta if p_bus >= 0.0 else p_bus * eta
        i_store = p_store / v_store
        low = max(ds.i_ref_min_a, -inputs.i_chg_max_a)
        high = min(ds.i_ref_max_a, inputs.i_max_a)
        if not low - 1e-9 <= i_store <= high + 1e-9:
            raise CannotHoldBus(
                f"holding the bus at {v_bus:.4g} V needs {i_store:.4g} A from the storage, outside its "
                f"limits [{low:g}, {high:g}] A"
            )
        boost = i_store >= 0.0
        d = 1.0 - v_store / v_bus
        return StorageConverterOutputs(
            i_store,
            i_bus,
            v_bus,
            d if boost else 0.0,
            0.0 if boost else 1.0 - d,
            (MODE_BOOST if i_store > 0 else MODE_BUCK) if i_store else MODE_IDLE,
            i_store,
            v_bus,
            abs(p_store - p_bus),
        )
