"""Physical limits are signalled, not crossed: a full battery takes no more charge, an empty one
gives no more, the ultracapacitor stays within 0 V and its surge voltage, and a stack current
above the maximum operating point is flagged."""

import pytest

from components.battery import Battery, BatteryDatasheet
from components.fuel_cell import FuelCell
from components.ultracapacitor import Ultracapacitor, open_circuit_voltage


def test_a_full_battery_takes_no_more_charge_and_says_so():
    battery = Battery(BatteryDatasheet.default(soc_init=1.0))
    state = battery.initial_state()
    for _ in range(60):
        battery.step(state, -20.0, 1.0)  # charging a full pack
    out = battery.outputs(state, -20.0)
    assert out.soc == pytest.approx(1.0) and out.limit_active
    assert not battery.outputs(state, 10.0).limit_active  # discharging is fine


def test_an_empty_battery_gives_no_more_and_says_so():
    battery = Battery()
    state = battery.initial_state()
    for _ in range(4000):
        battery.step(state, 80.0, 1.0)
    out = battery.outputs(state, 80.0)
    assert out.soc == pytest.approx(1e-4, abs=1e-3) and out.limit_active


def test_the_ultracapacitor_stops_at_its_surge_voltage_and_at_zero():
    uc = Ultracapacitor()
    state = uc.initial_state()
    for _ in range(200):
        uc.step(state, -100.0, 1.0)  # 20 kC into a 10 F module
    out = uc.outputs(state, -100.0)
    assert open_circuit_voltage(uc.constants, state.q_c) == pytest.approx(uc.datasheet.v_surge_v, rel=1e-9)
    assert out.limit_active
    for _ in range(400):
        uc.step(state, 100.0, 1.0)
    assert state.q_c == 0.0 and uc.outputs(state, 100.0).limit_active
    assert not uc.outputs(state, -1.0).limit_active  # charging an empty module is fine


def test_a_stack_current_above_the_maximum_is_flagged():
    fc = FuelCell()
    state = fc.initial_state(300.0)
    assert not fc.outputs(state, 300.0).limit_active
    assert fc.outputs(state, 330.0).limit_active
