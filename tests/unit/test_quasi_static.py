"""The quasi-static vehicle: its vectorised expressions against the components' own, its power
inversions, and the bus control it resolves over a step."""

import numpy as np
import pytest

from components.quasi_static import QuasiStaticVehicle


@pytest.fixture(scope="module")
def model():
    return QuasiStaticVehicle()


@pytest.mark.parametrize("soc, i_bat, i_fc", [(0.9, 60.0, 10.0), (0.7, -18.0, 120.0), (0.62, 0.0, 240.0)])
def test_the_expressions_are_the_components(model, soc, i_bat, i_fc):
    q = model.q_uc_min_c + 0.3 * (model.q_uc_max_c - model.q_uc_min_c)
    for name, (vectorised, component) in model.check_against_components(soc, i_bat, i_fc, q).items():
        assert vectorised == pytest.approx(component, rel=1e-12), name


def test_battery_current_delivers_the_bus_power(model):
    soc = np.array([0.6, 0.75, 0.9])
    for p_bus in (-1100.0, -200.0, 0.0, 500.0, 3400.0):
        i, ok = model.battery_current_a(soc, p_bus)
        assert ok.all()
        p_term = model.battery_voltage_v(soc, i) * i
        expected = p_bus / model.eta if p_bus >= 0 else p_bus * model.eta
        assert p_term == pytest.approx(np.full(3, expected), abs=1e-9)
        assert np.all(np.sign(i) == np.sign(p_bus))
    # beyond the pack's maximum power there is no current
    assert not model.battery_current_a(0.7, 1e6)[1]


def test_fc_current_for_bus_power_inverts_the_curve(model):
    p = np.array([0.0, 100.0, 4000.0, 9000.0])
    i = model.fc_current_for_bus_power_a(p)
    assert model.fc_bus_power_w(i) == pytest.approx(p, abs=1e-6)
    grid = model.fc_current_grid_a(5)
    assert model.fc_bus_power_w(grid) == pytest.approx([0, 2250, 4500, 6750, 9000], abs=1e-6)


def test_the_battery_holds_the_bus_while_it_can(model):
    q = model.q_uc_ref_c
    r = model.step(0.7, q, 50.0, 3000.0, 1.0)
    p_fc = float(model.fc_bus_power_w(50.0))
    assert float(r.p_bat_bus_w) == pytest.approx(3000.0 - p_fc)
    assert float(r.q_uc_next_c) == pytest.approx(q, abs=1e-9)
    charge_ah = float(r.i_bat_a) / 3600.0
    assert float(r.soc_next) == pytest.approx(0.7 - charge_ah / model.battery.constants.q_max_ah)
    assert float(r.h2_g) == pytest.approx(model.h2_g_per_a_s * 50.0)
    assert bool(r.feasible)


def test_beyond_the_battery_limit_the_uc_takes_the_rest_and_comes_back(model):
    q = model.q_uc_ref_c
    lo, hi = model.battery_bus_limits_w(0.7)
    braking = model.step(0.7, q, 0.0, float(lo) - 2000.0, 1.0)
    assert float(braking.p_bat_bus_w) == pytest.approx(float(lo))
    assert float(braking.p_uc_w) == pytest.approx(-2000.0)
    assert float(braking.q_uc_next_c) > q
    v_before, v_after = float(model.uc_voltage_v(q)), float(model.uc_voltage_v(braking.q_uc_next_c))
    stored = 0.5 * (v_before + v_after) * (float(braking.q_uc_next_c) - q)
    assert stored == pytest.approx(2000.0, rel=0.01)  # the UC's ESR takes a little
    # standing next: the battery charges at its limit until the UC is back at its reference
    after = model.step(float(braking.soc_next), float(braking.q_uc_next_c), 0.0, 0.0, 1.0)
    assert float(after.p_bat_bus_w) == pytest.approx(float(model.battery_bus_limits_w(after.soc_next)[0]), rel=0.01)
    # beyond what the bus band holds the step is infeasible
    assert not bool(model.step(0.7, q, 0.0, float(lo) - 200000.0, 1.0).feasible)
    assert not bool(model.step(0.7, q, 0.0, float(hi) + 200000.0, 1.0).feasible)


def test_the_step_broadcasts_and_keeps_float32(model):
    s = np.linspace(0.6, 0.9, 4, dtype=np.float32)[:, None, None]
    q = np.linspace(model.q_uc_min_c, model.q_uc_max_c, 3).astype(np.float32)[None, :, None]
    c = model.fc_current_grid_a(5).astype(np.float32)[None, None, :]
    r = model.step(s, q, c, 2000.0, 1.0)
    assert r.soc_next.shape == (4, 3, 5) and r.soc_next.dtype == np.float32
    one = model.step(float(s[2, 0, 0]), float(q[0, 1, 0]), float(c[0, 0, 3]), 2000.0, 1.0)
    assert float(r.soc_next[2, 1, 3]) == pytest.approx(float(one.soc_next), abs=1e-6)


def test_the_battery_bus_limits_are_its_current_limits_through_the_converter(model):
    for soc in (0.6, 0.75, 0.9):
        lo, hi = model.battery_bus_limits_w(soc)
        v_charge, v_discharge = model.battery_voltage_v(soc, -20.0), model.battery_voltage_v(soc, 80.0)
        assert float(lo) == pytest.approx(float(v_charge) * -20.0 / 0.88, rel=1e-12)
        assert float(hi) == pytest.approx(0.88 * float(v_discharge) * 80.0, rel=1e-12)


def test_the_uc_charge_follows_its_terminal_power_through_the_esr(model):
    """Off its reference, with the battery free, the step brings the UC back exactly; the UC's
    power is its terminal power at the current that does it, ESR included; the SOC moves by the
    battery's charge over the pack's capacity."""
    from components.ultracapacitor import open_circuit_voltage

    q0, dt = model.q_uc_ref_c + 0.5, 0.5
    r = model.step(0.7, q0, 0.0, 1500.0, dt)
    assert float(r.q_uc_next_c) == pytest.approx(model.q_uc_ref_c, abs=1e-9)
    i_uc = 0.5 / dt
    v_oc = open_circuit_voltage(model.ultracapacitor.constants, q0)
    esr = model.ultracapacitor.datasheet.esr_ohm
    assert float(r.p_uc_w) == pytest.approx((v_oc - esr * i_uc) * i_uc, rel=1e-12)
    assert float(r.p_bat_bus_w) == pytest.approx(1500.0 - float(r.p_uc_w), rel=1e-12)
    charge_ah = float(r.i_bat_a) * dt / 3600.0
    assert 0.7 - float(r.soc_next) == pytest.approx(charge_ah / model.battery.constants.q_max_ah, rel=1e-9)
    # at a battery limit the UC's current is the root of V_oc*i - R*i^2 = P_uc
    lo, _ = model.battery_bus_limits_w(0.7)
    braking = model.step(0.7, model.q_uc_ref_c, 0.0, float(lo) - 3000.0, dt)
    i = (model.q_uc_ref_c - float(braking.q_uc_next_c)) / dt
    v_ref = open_circuit_voltage(model.ultracapacitor.constants, model.q_uc_ref_c)
    assert v_ref * i - esr * i * i == pytest.approx(-3000.0, rel=1e-9)


def test_the_hydrogen_is_what_the_stack_is_supplied_and_the_bus_band_is_290_to_325_v(model):
    from components.fuel_cell import FuelCell

    fc = FuelCell()
    state = fc.initial_state(120.0)
    fc.step(state, 120.0, 2.0)
    r = model.step(0.7, model.q_uc_ref_c, 120.0, 3000.0, 2.0)
    assert float(r.h2_g) == pytest.approx(state.h2_used_g, rel=1e-12)
    assert float(model.step(0.7, model.q_uc_ref_c, 0.0, 3000.0, 2.0).h2_g) == 0.0
    assert float(model.uc_voltage_v(model.q_uc_min_c)) == pytest.approx(290.0, abs=1e-6)
    assert float(model.uc_voltage_v(model.q_uc_max_c)) == pytest.approx(325.0, abs=1e-6)
    assert float(model.uc_voltage_v(model.q_uc_ref_c)) == pytest.approx(300.0, abs=1e-6)
