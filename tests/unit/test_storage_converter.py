"""The storage converter: the BAT converter's cascade for one storage element, and the bus-forming
mode that holds the bus when no storage element sits on it."""

import math

import pytest

from components.converters import ConverterInputs, ConverterPair, ConverterState
from components.parameters import ParameterError
from components.storage_converter import (
    CannotHoldBus,
    StorageConverter,
    StorageConverterDatasheet,
    StorageConverterInputs,
)


def _fixed(**overrides) -> StorageConverter:
    return StorageConverter(StorageConverterDatasheet.default(v_ref_time_constant_s=0.0, restore_gain=0.0, **overrides))


def test_bus_voltage_mode_is_the_converter_pairs_bat_half():
    """Same datasheet, same PI gains: the same currents and duty cycles step by step."""
    converter = _fixed()
    ds = converter.datasheet
    gains = {"pi_kp": ds.kp_v_a_per_v, "pi_ki": ds.ki_v_a_per_vs}
    pair = ConverterPair(ds.pair_datasheet(), gains, battery_control="pi")
    state, pair_state = converter.initial_state(), ConverterState()
    for k in range(300):
        v_bus = 300.0 + 2.0 * math.sin(0.05 * k)
        out = converter.step(state, StorageConverterInputs(v_bus, 46.0, 1000.0, 1000.0), 0.01)
        ref = pair.step(pair_state, ConverterInputs(v_bus, 0.0, 46.0, 0.0, 1000.0, 1000.0), 0.01)
        assert (out.i_store_a, out.i_bus_a, out.d_boost, out.d_buck, out.p_loss_w) == (
            ref.i_bat_a, ref.i_bat_bus_a, ref.d_bat_boost, ref.d_bat_buck, ref.p_bat_loss_w)


@pytest.mark.parametrize("step_s", [0.001, 0.01, 0.05])
def test_the_step_size_does_not_change_the_answer(step_s):
    """Inputs held: the exact propagation gives the same state at 1 s from 1 ms to 50 ms steps."""
    converter = _fixed()
    state = converter.initial_state()
    for _ in range(round(1.0 / step_s)):
        out = converter.step(state, StorageConverterInputs(299.0, 46.0, 1000.0, 1000.0), step_s)
    ds = converter.datasheet
    expected = ds.kp_v_a_per_v * 1.0 + ds.ki_v_a_per_vs * 1.0 * 1.0  # error 1 V for 1 s
    assert out.i_ref_a == pytest.approx(expected, rel=1e-9)
    assert out.i_store_a == pytest.approx(expected, abs=0.3)  # the inner loop's lag behind a 200 A/s ramp
    assert out.i_bus_a == pytest.approx(ds.efficiency * (1 - out.d_boost) * out.i_store_a, rel=1e-12)


def test_the_tracking_reference_follows_the_bus_with_its_time_constant_and_restores_the_storage():
    converter = StorageConverter(StorageConverterDatasheet.default(restore_gain=0.0))
    state = converter.initial_state()
    converter.step(state, StorageConverterInputs(310.0, 47.5, 1000.0, 1000.0), 0.1)
    for _ in range(100):  # 10 s at 315 V: one time constant
        out = converter.step(state, StorageConverterInputs(315.0, 47.5, 1000.0, 1000.0), 0.1)
    assert out.v_ref_v == pytest.approx(315.0 - 5.0 * math.exp(-1.0), abs=1e-9)
    restoring = StorageConverter(StorageConverterDatasheet.default(restore_gain=0.5))
    state = restoring.initial_state()
    out = restoring.step(state, StorageConverterInputs(310.0, 45.5, 1000.0, 1000.0), 0.1)
    assert out.v_ref_v == pytest.approx(310.0 - 0.5 * 2.0)  # 2 V low: the reference 1 V under the bus
    assert out.i_store_a < 0  # charging the storage


def test_bus_forming_holds_the_droop_law_and_closes_the_node_through_its_efficiency():
    converter = StorageConverter(mode="bus_forming")
    ds = converter.datasheet
    for i_load in (40.0, -25.0):
        out = converter.forming_outputs(StorageConverterInputs(0.0, 46.0, 1000.0, 1000.0, i_load, 10.0, 5.0))
        assert out.v_bus_v == pytest.approx(ds.v_bus_ref_v + ds.droop_v_per_v * (46.0 - ds.v_store_ref_v))
        assert out.i_bus_a == pytest.approx(i_load - 15.0)
        p_bus, p_store = out.v_bus_v * out.i_bus_a, 46.0 * out.i_store_a
        assert p_store == pytest.approx(p_bus / ds.efficiency if p_bus > 0 else p_bus * ds.efficiency)
        assert out.p_loss_w == pytest.approx(abs(p_store - p_bus)) and out.p_loss_w > 0


def test_bus_forming_beyond_its_limits_cannot_hold_the_bus():
    converter = StorageConverter(mode="bus_forming")
    with pytest.raises(CannotHoldBus, match="outside its limits"):
        converter.forming_outputs(StorageConverterInputs(0.0, 46.0, 1000.0, 1000.0, 200.0))
    with pytest.raises(CannotHoldBus, match="outside its limits"):  # an outside charge limit of 10 A
        converter.forming_outputs(StorageConverterInputs(0.0, 46.0, 1000.0, 10.0, -20.0))
    with pytest.raises(CannotHoldBus, match="storage up"):
        converter.forming_outputs(StorageConverterInputs(0.0, 0.0, 1000.0, 1000.0))


@pytest.mark.parametrize("overrides, name", [
    ({"i_ref_min_a": 5.0}, "i_ref_min_a"), ({"efficiency": 0.0}, "efficiency"),
    ({"kp_v_a_per_v": -1.0}, "kp_v_a_per_v"), ({"v_store_ref_v": 0.0}, "v_store_ref_v"),
    ({"droop_v_per_v": -0.5}, "droop_v_per_v"),
])
def test_bad_parameters_are_named(overrides, name):
    with pytest.raises(ParameterError, match=f"parameter '{name}'"):
        StorageConverter(StorageConverterDatasheet.default(**overrides))


def test_an_unknown_mode_is_named():
    with pytest.raises(ParameterError, match="valid: bus_voltage, bus_forming"):
        StorageConverter(mode="voltage")
