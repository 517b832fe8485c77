"""The MPC strategy: its plan against an exhaustive search of every sequence on a small problem,
its slew limit, its predictors against their definitions, its plan schedule, and its parameters
refused by name."""

import itertools
import math

import pytest

from components.ems.ecms import EquivalentConsumption
from components.ems.mpc import HorizonPlanner, predicted_loads
from components.ems.strategies import EmsParameters, EmsState, EnergyManager
from components.parameters import ParameterError


def planner(**overrides) -> HorizonPlanner:
    return EnergyManager(EmsParameters.default(**overrides), strategy="mpc").decide.planner


def exhaustive_first_move(plan: HorizonPlanner, loads, soc, p_previous):
    """Every sequence of powers within the slew limit, each costed by its stages and moves."""
    s = plan.s0 + plan.k_p * (plan.soc_target - soc)
    grid = plan.candidates_w
    spacing = grid[1] - grid[0]
    stages = [plan.stage_costs(load, s) for load in loads]
    best, best_cost = None, math.inf
    for sequence in itertools.product(range(len(grid)), repeat=len(loads)):
        before, cost = p_previous, 0.0
        for k, i in enumerate(sequence):
            if abs(grid[i] - before) > plan.slew_w + 0.5 * spacing:
                cost = math.inf
                break
            cost += stages[k][i] + plan._move_j(before, grid[i])
            before = grid[i]
        if cost < best_cost:
            best, best_cost = sequence, cost
    move = grid[best[0]]
    return min(max(move, p_previous - plan.slew_w), p_previous + plan.slew_w)


@pytest.mark.parametrize(
    "overrides",
    [
        {},
        {"mpc_slew_w_per_s": 0.0},
        {"mpc_wear_weight_g_per_usd": 27.78},
        {"mpc_wear_weight_g_per_usd": 500.0, "mpc_slew_w_per_s": 2000.0},
    ],
)
def test_the_plan_is_the_best_of_every_sequence(overrides):
    plan = planner(mpc_points=5, mpc_horizon_s=4.0, mpc_step_s=1.0, **overrides)
    cases = [
        ([3000.0, 5000.0, 8000.0, 2000.0], 0.7, 2000.0),
        ([-2000.0, -500.0, 4000.0, 9000.0], 0.62, 0.0),
        ([12000.0, 12000.0, 0.0, 0.0], 0.85, 6750.0),
        ([500.0, 500.0, 500.0, 500.0], 0.75, 4500.0),
    ]
    for loads, soc, previous in cases:
        assert plan.first_move(loads, soc, previous) == exhaustive_first_move(plan, loads, soc, previous)


def test_without_slew_limit_and_wear_the_first_move_is_the_ecms_decision_on_the_first_stage():
    params = EmsParameters.default(mpc_slew_w_per_s=0.0, mpc_points=46)
    plan = EnergyManager(params, strategy="mpc").decide.planner
    ecms = EquivalentConsumption(
        params.p_fc_max_w,
        params.converter_efficiency,
        params.ecms_equivalence_factor,
        params.ecms_soc_gain,
        params.ecms_soc_target,
        params.mpc_points,
        params.ecms_v_bat_nominal_v,
        params.i_bat_discharge_max_a,
        params.i_bat_charge_max_a,
    )
    for first in (0.0, 1500.0, 4000.0, 7000.0):
        for soc in (0.62, 0.7, 0.8):
            loads = [first] + [9000.0] * (plan.stages - 1)  # what follows cannot move the first stage
            assert plan.first_move(loads, soc, 3000.0) == ecms(soc, first)


def test_the_slew_limit_holds_and_a_ramp_starts_before_the_load_does():
    plan = planner(mpc_slew_w_per_s=360.0)
    move = plan.first_move([1000.0] * 5 + [8000.0] * 15, 0.7, 1000.0)
    assert move - 1000.0 <= 360.0 + 1e-9
    assert move > plan.first_move([1000.0] * 20, 0.7, 1000.0)  # it sees the hill coming
    assert abs(plan.first_move([0.0] * 20, 0.7, 6000.0) - 6000.0) <= 360.0 + 1e-9


def test_the_stack_wear_weight_keeps_the_stack_on_through_a_short_stop():
    loads = [3000.0] * 3 + [-800.0] * 4 + [3000.0] * 13
    assert planner(mpc_slew_w_per_s=0.0).first_move(loads, 0.7, 3000.0) == pytest.approx(3000.0, abs=500.0)
    cheap = planner(mpc_slew_w_per_s=0.0, mpc_points=19)
    dear = planner(mpc_slew_w_per_s=0.0, mpc_points=19, mpc_wear_weight_g_per_usd=5000.0)
    # stepping to the stop: without wear the plan drops the stack at once, with its price it does not
    stop = [-800.0] * 4 + [3000.0] * 16
    assert cheap.first_move(stop, 0.7, 3000.0) < dear.first_move(stop, 0.7, 3000.0)
    assert dear.first_move(stop, 0.7, 3000.0) > 0.0


def test_a_lower_soc_never_lowers_the_plan():
    plan = planner(mpc_slew_w_per_s=0.0)
    for loads in ([2000.0] * 20, [500.0] * 10 + [6000.0] * 10):
        moves = [plan.first_move(loads, soc, 2000.0) for soc in (0.85, 0.8, 0.75, 0.7, 0.65, 0.6)]
        assert moves == sorted(moves) and moves[0] < moves[-1]


def test_the_predictors_are_their_definitions():
    params = EmsParameters.default(mpc_horizon_s=5.0, mpc_step_s=1.0, mpc_predictor_time_constant_s=2.0)
    state = EmsState(p_load_filtered_w=4000.0, p_load_mean_w=1000.0, p_load_rate_w_per_s=100.0, time_s=30.0)
    assert predicted_loads(params, state, "constant") == [4000.0] * 5
    exponential = predicted_loads(params, state, "exponential")
    assert exponential == pytest.approx([1000.0 + 3000.0 * math.exp(-(k + 0.5) / 2.0) for k in range(5)])
    assert predicted_loads(params, state, "trend") == pytest.approx([4000.0 + 100.0 * (k + 0.5) for k in range(5)])
    seen = []
    preview = predicted_loads(params, state, "preview", lambda t0, t1: seen.append((t0, t1)) or t0)
    assert seen == [(30.0 + k, 31.0 + k) for k in range(5)] and preview == [30.0 + k for k in range(5)]


def test_the_ems_state_carries_the_predictors_filters():
    ems = EnergyManager(strategy="mpc")
    state = ems.initial_state(2000.0, 0.7)
    assert state.p_load_mean_w == 2000.0 and state.p_load_rate_w_per_s == 0.0
    for _ in range(100):
        ems.step(state, 6000.0, 0.7, 0.1)
    assert state.time_s == pytest.approx(10.0)
    tau = ems.params.mpc_mean_time_constant_s
    assert state.p_load_mean_w == pytest.approx(6000.0 - 4000.0 * math.exp(-10.0 / tau))
    assert state.p_load_rate_w_per_s > 0  # the filtered load rises


def test_a_plan_is_made_once_per_stage_and_held_between():
    ems = EnergyManager(strategy="mpc")
    state = ems.initial_state(3000.0, 0.7)
    references = []
    for _ in range(25):  # 2.5 s at the EMS period
        references.append(ems.outputs(state, 0.7, 45.0).p_fc_ref_w)
        state.p_fc_previous_w = references[-1]
        ems.step(state, 3000.0, 0.7, 0.1)
    assert state.decisions == 3  # at 0, 1 and 2 s
    assert len(set(references[:10])) == 1 and len(set(references[10:20])) == 1
    assert ems.decide.last_wall_time_s > 0


def test_the_value_of_charge_integrates_the_soc_error_between_plans():
    """A battery held 2 points below the target: each plan adds the error over its stage to the
    integral, which raises the value of charge by k_i times it, within half of s_0 (no windup)."""
    ems = EnergyManager(EmsParameters.default(mpc_soc_integral_gain_per_s=0.1), strategy="mpc")
    plan = ems.decide.planner
    state = ems.initial_state(3000.0, 0.68)
    for _ in range(101):  # 10.1 s at the EMS period: plans at 0, 1, ..., 10 s
        ems.outputs(state, 0.68, 45.0)
        ems.step(state, 3000.0, 0.68, 0.1)
    assert state.decisions == 11
    assert state.soc_error_integral_s == pytest.approx(10 * 0.02 * 1.0)  # ten stages after the first plan
    proportional = plan.s0 + plan.k_p * 0.02
    assert plan.value_of_charge(0.68, state.soc_error_integral_s) == pytest.approx(proportional + 0.1 * 0.2)
    assert plan.value_of_charge(0.68, 1e6) == pytest.approx(proportional + 0.5 * plan.s0)
    assert plan.value_of_charge(0.68, -1e6) == pytest.approx(proportional - 0.5 * plan.s0)


@pytest.mark.parametrize(
    "override, name",
    [
        ({"mpc_horizon_s": 0.0}, "mpc_horizon_s"),
        ({"mpc_horizon_s": -5.0}, "mpc_horizon_s"),
        ({"mpc_step_s": 30.0}, "mpc_step_s"),
        ({"mpc_points": 1}, "mpc_points"),
        ({"mpc_slew_w_per_s": -1.0}, "mpc_slew_w_per_s"),
        ({"mpc_wear_weight_g_per_usd": -1.0}, "mpc_wear_weight_g_per_usd"),
        ({"mpc_mean_time_constant_s": 0.0}, "mpc_mean_time_constant_s"),
        ({"mpc_soc_integral_gain_per_s": -0.1}, "mpc_soc_integral_gain_per_s"),
    ],
)
def test_bad_parameters_are_refused_by_name(override, name):
    with pytest.raises(ParameterError, match=name):
        EnergyManager(EmsParameters.default(**override), strategy="mpc")


def test_an_unknown_predictor_or_a_preview_without_a_cycle_is_refused():
    with pytest.raises(ParameterError, match="mpc_predictor.*'oracle'"):
        EnergyManager(strategy="mpc", predictor="oracle")
    with pytest.raises(ParameterError, match="preview_cycle"):
        EnergyManager(strategy="mpc", predictor="preview")
