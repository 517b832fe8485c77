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
            ref.i_bat_a,
            ref.i_bat_bus_a,
            ref.d_bat_boost,
            ref.d_bat_buck,
            ref.p_bat_loss_w,
        )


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


def _forming(step_s: float, seconds: float, **node) -> tuple:
    converter = StorageConverter(mode="bus_forming")
    state = converter.initial_state()
    converter.outputs_at_rest(state, StorageConverterInputs(0.0, 47.0, 1000.0, 1000.0))
    outs = [
        converter.step(state, StorageConverterInputs(0.0, 47.0, 1000.0, 1000.0, **node), step_s)
        for _ in range(round(seconds / step_s))
    ]
    return converter, state, outs


def test_bus_forming_settles_the_dc_link_at_its_drooped_set_point_and_carries_the_node():
    """A 30 A load against 15 A from the others: at rest the link sits at 300 + 1.0 x (47 - 47.5) V
    and the converter feeds the 15 A missing, drawn from the storage through its efficiency."""
    converter, state, outs = _forming(0.2, 2.0, i_load_a=30.0, i_fc_bus_a=10.0, i_bat_bus_a=5.0)
    ds, last = converter.datasheet, outs[-1]
    assert last.v_bus_v == pytest.approx(ds.v_bus_ref_v + ds.droop_v_per_v * (47.0 - ds.v_store_ref_v), abs=1e-6)
    assert last.i_bus_a == pytest.approx(15.0, rel=1e-6)
    assert 47.0 * last.i_store_a == pytest.approx(last.v_bus_v * last.i_bus_a / ds.efficiency, rel=1e-6)
    assert last.p_loss_w == pytest.approx(47.0 * last.i_store_a - last.v_bus_v * last.i_bus_a, rel=1e-9)


def test_bus_forming_charges_the_storage_when_the_others_feed_the_link():
    _, _, outs = _forming(0.2, 2.0, i_load_a=-10.0, i_fc_bus_a=5.0)
    last = outs[-1]
    assert last.i_bus_a == pytest.approx(-15.0, rel=1e-6) and last.i_store_a < 0
    assert -47.0 * last.i_store_a == pytest.approx(-last.v_bus_v * last.i_bus_a * 0.88, rel=1e-6)


@pytest.mark.parametrize("step_s", [0.001, 0.01, 0.05, 0.2])
def test_bus_forming_gives_the_same_transient_at_every_communication_step(step_s):
    """A load step from rest: the DC link's dip and recovery (a 20 Hz loop) and the charge drawn
    from the storage do not depend on the communication step (its RK4 substeps are at most 1 ms)."""
    _, state, outs = _forming(step_s, 0.4, i_load_a=20.0)
    _, reference, ref_outs = _forming(0.0001, 0.4, i_load_a=20.0)
    assert state.v_link_v == pytest.approx(reference.v_link_v, abs=1e-6)
    charge = sum(o.i_store_a for o in outs) * step_s
    assert charge == pytest.approx(sum(o.i_store_a for o in ref_outs) * 0.0001, rel=1e-5)


def test_bus_forming_dips_and_recovers_after_a_load_step():
    _, _, outs = _forming(0.001, 0.3, i_load_a=20.0)
    v = [o.v_bus_v for o in outs]
    assert min(v) < 299.5 - 1.0 and v[-1] == pytest.approx(299.5, abs=0.01)


def test_bus_forming_at_its_current_limit_lets_the_link_go_and_says_when_it_cannot_hold_it():
    converter = StorageConverter(mode="bus_forming")
    state = converter.initial_state()
    converter.outputs_at_rest(state, StorageConverterInputs(0.0, 47.0, 1000.0, 1000.0))
    out = converter.step(state, StorageConverterInputs(0.0, 47.0, 10.0, 1000.0, 3.0), 0.01)  # 21.8 A needed, 10 allowed
    assert out.i_ref_a == pytest.approx(10.0) and out.v_bus_v < 299.5  # saturated: the link sags
    with pytest.raises(CannotHoldBus, match="cannot hold it"):
        converter.step(state, StorageConverterInputs(0.0, 47.0, 10.0, 1000.0, 200.0), 0.2)
    with pytest.raises(CannotHoldBus, match="storage up"):
        converter.step(state, StorageConverterInputs(0.0, 0.0, 1000.0, 1000.0), 0.2)


@pytest.mark.parametrize(
    "overrides, name",
    [
        ({"i_ref_min_a": 5.0}, "i_ref_min_a"),
        ({"efficiency": 0.0}, "efficiency"),
        ({"kp_v_a_per_v": -1.0}, "kp_v_a_per_v"),
        ({"v_store_ref_v": 0.0}, "v_store_ref_v"),
        ({"droop_v_per_v": -0.5}, "droop_v_per_v"),
        ({"dc_link_capacitance_f": 0.0}, "dc_link_capacitance_f"),
        ({"forming_bandwidth_hz": -1.0}, "forming_bandwidth_hz"),
    ],
)
def test_bad_parameters_are_named(overrides, name):
    with pytest.raises(ParameterError, match=f"parameter '{name}'"):
        StorageConverter(StorageConverterDatasheet.default(**overrides))


def test_an_unknown_mode_is_named():
    with pytest.raises(ParameterError, match="valid: bus_voltage, bus_forming"):
        StorageConverter(mode="voltage")
