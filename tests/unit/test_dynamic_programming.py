"""The DP over the quasi-static vehicle: against exhaustive search on a problem small enough to
enumerate, its own trajectory replayed, and against fixed policies on a real cycle."""

import itertools

import numpy as np
import pytest

from components.quasi_static import QuasiStaticVehicle
from orchestrator.optimal.dynamic_programming import TERMINAL_G_PER_SOC, Grid, replay, solve


@pytest.fixture(scope="module")
def model():
    return QuasiStaticVehicle()


def terminal_penalty(model, soc, q, target):
    return TERMINAL_G_PER_SOC * (
        max(target - soc, 0.0) + max(model.q_uc_ref_c - q, 0.0) / (model.q_uc_max_c - model.q_uc_min_c)
    )


def exhaustive(model, demand, dt, soc0, decisions, target):
    best = None
    for sequence in itertools.product(decisions, repeat=len(demand)):
        soc, q, h2, ok = soc0, model.q_uc_ref_c, 0.0, True
        for p, i_fc in zip(demand, sequence, strict=True):
            r = model.step(soc, q, i_fc, p, dt)
            ok &= bool(r.feasible) and model.ems.soc_min <= float(r.soc_next) <= model.ems.soc_max
            soc, q, h2 = float(r.soc_next), float(r.q_uc_next_c), h2 + float(r.h2_g)
        if ok:
            cost = h2 + terminal_penalty(model, soc, q, target)
            best = cost if best is None else min(best, cost)
    return best


@pytest.mark.parametrize("target", [0.70, 0.705])
def test_the_dp_finds_what_exhaustive_search_finds(model, target):
    demand, dt = [3000.0, 6000.0, -2000.0, 1500.0], 60.0
    grid = Grid(soc_step=0.0002, uc_nodes_below_ref=8, fc_points=5)
    optimum = solve(np.array(demand), dt, 0.70, model, grid, soc_target=target)
    decisions = model.fc_current_grid_a(grid.fc_points)
    best = exhaustive(model, demand, dt, 0.70, decisions, target)
    found = optimum.h2_g + terminal_penalty(model, optimum.soc_final, optimum.q_uc_final_c, target)
    assert found == pytest.approx(best, rel=1e-6)
    assert optimum.infeasible_steps == 0
    assert optimum.soc_final >= target - 1e-6


def test_the_optimum_replayed_is_the_optimum(model):
    demand = 2500.0 + 2000.0 * np.sin(np.arange(300) / 20.0)
    optimum = solve(demand, 1.0, 0.7, model)
    again = replay(demand, optimum.p_fc_bus_w, 1.0, 0.7, model)
    assert again["h2_g"] == pytest.approx(optimum.h2_g, rel=1e-9)
    assert again["soc_final"] == pytest.approx(optimum.soc_final, abs=1e-9)
    assert again["limit_steps"] == 0
    assert optimum.h2_cumulative_g[-1] == pytest.approx(optimum.h2_g)
    assert len(optimum.soc) == len(demand) + 1 == len(optimum.time_s)
    # the backward pass's own figure for the optimum is the trajectory's cost
    assert optimum.cost_to_go_start_g == pytest.approx(optimum.h2_g, rel=0.01)


def test_no_constant_fc_power_that_sustains_the_charge_beats_the_optimum(model):
    """On an excerpt of a real cycle, every constant FC bus power that ends at the starting SOC or
    above uses more hydrogen than the optimum."""
    from components.drive_cycle import load_cycle
    from components.vehicle import interval_power_w, load_vehicle

    demand = interval_power_w(load_cycle("udds"), load_vehicle())[:400]
    optimum = solve(demand, 1.0, 0.7, model)
    assert optimum.soc_final >= 0.7 - 1e-6 and optimum.infeasible_steps == 0
    sustaining = []
    for p in np.linspace(0.0, 9000.0, 181):
        run = replay(demand, np.full(len(demand), p), 1.0, 0.7, model)
        if run["soc_final"] >= optimum.soc_final and run["limit_steps"] == 0:
            sustaining.append(run["h2_g"])
    assert sustaining, "no constant power sustains the charge: the test says nothing"
    assert optimum.h2_g < min(sustaining)


def test_grid_refinement_names_its_dimension():
    g = Grid()
    assert g.refined("soc").soc_step == g.soc_step / 2
    assert g.refined("uc").uc_nodes_below_ref == 2 * g.uc_nodes_below_ref
    assert g.refined("fc").fc_points == 2 * g.fc_points - 1
    with pytest.raises(ValueError, match="unknown grid dimension 'x'"):
        g.refined("x")
