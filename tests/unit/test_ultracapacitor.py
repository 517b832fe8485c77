"""The Stern ultracapacitor model against the reference values of the design (SYSTEM.md 3.3)."""

import pytest

from components.parameters import ParameterError
from components.ultracapacitor import (
    Ultracapacitor,
    UltracapacitorDatasheet,
    charge_at_voltage,
    open_circuit_voltage,
)


@pytest.fixture(scope="module")
def uc() -> Ultracapacitor:
    return Ultracapacitor()


@pytest.mark.parametrize(
    "name, expected",
    [
        ("area_m2", 1993.3),
        ("alpha_v_per_c", 0.099989),
        ("beta_v", 6.1662),
        ("lambda_per_c", 0.010077),
        ("q_init_c", 2752.7),
    ],
)
def test_stern_constants_match_the_reference(uc, name, expected):
    assert getattr(uc.constants, name) == pytest.approx(expected, rel=5e-4)


def test_initial_charge_inverts_the_open_circuit_voltage(uc):
    assert open_circuit_voltage(uc.constants, uc.constants.q_init_c) == pytest.approx(300.0, abs=1e-6)
    assert charge_at_voltage(uc.constants, 0.0) == 0.0


def test_40_amp_discharge_for_10_seconds_from_300_volts(uc):
    state = uc.initial_state()
    for _ in range(1000):
        uc.step(state, 40.0, 0.01)
    assert uc.outputs(state, 40.0).v_bus_v == pytest.approx(256.3, abs=0.5)


def test_soc_at_300_volts_reads_about_0_85(uc):
    assert uc.outputs(uc.initial_state(), 0.0).soc == pytest.approx(0.85, abs=0.005)


def test_node_current_closes_kirchhoff(uc):
    assert uc.node_current(30.0, 20.0, 5.0) == pytest.approx(5.0)
    assert uc.node_current(-10.0, 0.0, 5.0) == pytest.approx(-15.0)


def test_charge_is_conserved_over_a_charge_discharge_cycle(uc):
    state = uc.initial_state()
    q0 = state.q_c
    for current in (-40.0, 25.0, 15.0):
        for _ in range(100):
            uc.step(state, current, 0.1)
    assert state.q_c == pytest.approx(q0, abs=1e-9)


def test_self_discharge_only_at_rest(uc):
    ds = uc.datasheet
    state = uc.initial_state()
    for _ in range(1000):
        uc.step(state, 0.0, 1.0)
    # leak current C * rate through a first-order lag of time constant R*C
    tau = ds.esr_ohm * ds.c_rated_f
    leak_a = ds.c_rated_f * ds.leakage_rate_3_v_per_s
    assert uc.constants.q_init_c - state.q_c == pytest.approx(leak_a * (1000.0 - tau), rel=1e-3)
    moving = uc.initial_state()
    uc.step(moving, 1.0, 10.0)
    uc.step(moving, -1.0, 10.0)
    assert moving.q_c == pytest.approx(uc.constants.q_init_c)


@pytest.mark.parametrize(
    "override, name",
    [
        ({"c_rated_f": -10.0}, "c_rated_f"),
        ({"n_series": 0}, "n_series"),
        ({"esr_ohm": -1.0}, "esr_ohm"),
        ({"v_init_v": 400.0}, "v_init_v"),
        ({"leakage_stage_2_end_s": 1.0}, "leakage_stage_2_end_s"),
    ],
)
def test_impossible_datasheets_are_rejected_by_name(override, name):
    with pytest.raises(ParameterError) as err:
        Ultracapacitor(UltracapacitorDatasheet.default(**override))
    assert err.value.name == name
