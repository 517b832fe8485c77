"""The PEM stack model against the reference values of the design (SYSTEM.md 3.1)."""

import math

import pytest

from components.fuel_cell import FuelCell, FuelCellDatasheet
from components.parameters import ParameterError


@pytest.fixture(scope="module")
def stack() -> FuelCell:
    return FuelCell()


@pytest.mark.parametrize(
    "name, expected",
    [
        ("tafel_slope_stack_v", 0.9419),
        ("tafel_slope_cell_v", 0.014491),
        ("r_ohm", 0.024536),
        ("i0_a", 0.9837),
        ("alpha", 0.9455),
        ("u_h2_nom", 0.9898),
        ("u_o2_nom", 0.4289),
        ("e_nernst_nom_v", 1.1491),
        ("k_c", 45.686),
    ],
)
def test_extracted_constants_match_the_reference(stack, name, expected):
    assert getattr(stack.constants, name) == pytest.approx(expected, rel=1e-3)


@pytest.mark.parametrize("current_a, voltage_v", [(0, 52.50), (1, 52.46), (100, 45.69), (250, 41.15), (320, 39.20)])
def test_steady_polarisation_passes_through_the_datasheet_points(stack, current_a, voltage_v):
    assert stack.steady_state_voltage(current_a) == pytest.approx(voltage_v, rel=5e-3)
    settled = stack.initial_state(current_a)
    assert stack.outputs(settled, current_a).v_fc_v == pytest.approx(voltage_v, rel=5e-3)


@pytest.mark.parametrize("current_a, h2_lpm, rel", [(250, 114.9, 5e-3), (161.2, 74.0, 1e-2)])
def test_h2_flow_at_nominal_utilisation(stack, current_a, h2_lpm, rel):
    out = stack.outputs(stack.initial_state(current_a), current_a)
    assert out.h2_flow_lpm == pytest.approx(h2_lpm, rel=rel)


def test_h2_mass_is_the_stoichiometric_flow_over_the_utilisation(stack):
    state = stack.initial_state(200.0)
    stack.step(state, 200.0, 100.0)
    mol_per_s = stack.datasheet.n_cells * 200.0 / (2 * 96485.0) / stack.constants.u_h2_nom
    assert state.h2_used_g == pytest.approx(mol_per_s * 2.01588 * 100.0, rel=1e-3)


def test_efficiency_at_the_nominal_point_is_the_datasheet_efficiency(stack):
    out = stack.outputs(stack.initial_state(250.0), 250.0)
    assert out.efficiency == pytest.approx(0.50, rel=1e-3)
    assert stack.outputs(stack.initial_state(0.0), 0.0).efficiency == 0.0


def test_activation_voltage_settles_95_percent_within_the_response_time(stack):
    state = stack.initial_state(0.0)
    dt = 1e-3
    for _ in range(round(stack.datasheet.response_time_s / dt)):
        stack.step(state, 250.0, dt)
    target = stack.activation_target_v(250.0)
    assert state.v_act_v == pytest.approx(0.95 * target, rel=2e-3)


def test_step_size_does_not_change_the_settled_trajectory(stack):
    coarse, fine = stack.initial_state(50.0), stack.initial_state(50.0)
    stack.step(coarse, 200.0, 0.5)
    for _ in range(500):
        stack.step(fine, 200.0, 1e-3)
    assert coarse.v_act_v == pytest.approx(fine.v_act_v, rel=1e-9)
    assert coarse.h2_used_g == pytest.approx(fine.h2_used_g, rel=1e-9)


def test_negative_current_is_treated_as_zero(stack):
    state = stack.initial_state(0.0)
    stack.step(state, -20.0, 1.0)
    out = stack.outputs(state, -20.0)
    assert out.v_fc_v == pytest.approx(52.5) and out.p_fc_w == 0.0 and state.h2_used_g == 0.0


def test_a_slow_flow_regulator_starves_oxygen_during_a_current_rise():
    stack = FuelCell(FuelCellDatasheet.default(flow_regulator_time_constant_s=2.0))
    state = stack.initial_state(50.0)
    stack.step(state, 250.0, 0.5)
    during = stack.outputs(state, 250.0)
    assert during.u_o2 > stack.constants.u_o2_nom
    assert during.v_fc_v < stack.steady_state_voltage(250.0) - 0.2
    for _ in range(100):
        stack.step(state, 250.0, 0.5)
    assert stack.outputs(state, 250.0).v_fc_v == pytest.approx(41.15, rel=1e-4)


def test_undershoot_gain_gives_the_datasheet_undershoot_at_peak_utilisation(stack):
    c = stack.constants
    assert c.k_c * c.k_u_v * (stack.datasheet.u_o2_peak - c.u_o2_nom) == pytest.approx(2.0)


@pytest.mark.parametrize(
    "override, name",
    [
        ({"n_cells": 0}, "n_cells"),
        ({"n_cells": 64.5}, "n_cells"),
        ({"v_nom_v": 53.0}, "v_nom_v"),
        ({"i_nom_a": 400.0}, "i_nom_a"),
        ({"efficiency_nom": 0.9}, "efficiency_nom"),
        ({"air_flow_nom_lpm": 100.0}, "air_flow_nom_lpm"),
        ({"x_h2": 1.5}, "x_h2"),
        ({"v_at_i_max_v": 20.0}, "v_at_i_max_v"),
        ({"response_time_s": math.nan}, "response_time_s"),
    ],
)
def test_impossible_datasheets_are_rejected_by_name(override, name):
    with pytest.raises(ParameterError) as err:
        FuelCell(FuelCellDatasheet.default(**override))
    assert err.value.name == name and name in str(err.value)
