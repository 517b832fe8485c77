"""The load's demand against the sources: the check before a run and the unmet demand after it."""

import numpy as np
import pandas as pd
import pytest

from components.drive_cycle import DriveCycle, load_cycle
from orchestrator.results.demand import BUS_VOLTAGE_MIN_V, demand_check, unmet_demand, unmet_demand_mask
from orchestrator.sources import sources_of
from orchestrator.system import vehicle_system

SUSTAINED_W = 250.0 * 41.15 + 80.0 * 48.0
"""The stack at its rated point (250 A, 41.15 V) and the pack at its continuous 80 A at 48 V."""


def _sources(parameters: dict[str, dict]):
    """The vehicle's sources with ``instance -> {parameter: value}`` set."""
    overrides = {
        f"{instance}.{name}": value for instance, values in parameters.items() for name, value in values.items()
    }
    return sources_of(vehicle_system(overrides=overrides))


def test_the_thesis_cycles_stay_within_the_sources_sustained_ratings():
    for name in ("udds", "ftp", "occ"):
        check = demand_check(load_cycle(name), _sources({}))
        assert check.sustained_rating_w == pytest.approx(SUSTAINED_W)
        assert check.peak_demand_w < SUSTAINED_W and check.time_above_rating_s == 0.0
        assert check.largest_excess_energy_j == 0.0 and not check.leans_on_uc and not check.beyond_uc
        assert check.message(name) is None


def test_us06_leans_on_the_ultracapacitor_and_is_named():
    check = demand_check(load_cycle("us06"), _sources({}))
    assert check.peak_demand_w == pytest.approx(28.0e3, rel=0.01)
    assert check.time_above_rating_s == pytest.approx(28.0)
    assert 0 < check.largest_excess_energy_j < check.uc_buffer_j  # the UC can cover its hardest stretch
    assert check.uc_buffer_j == pytest.approx(0.5 * 10.0 * (300.0**2 - BUS_VOLTAGE_MIN_V**2))
    assert "us06" in check.message("us06") and "above the sources' sustained 14.1 kW for 28 s" in check.message("us06")


def test_the_check_reads_the_runs_parameters():
    """A heavier car demands more; a smaller stack gives less; a stretch beyond the UC is named so."""
    cycle = load_cycle("udds")
    heavy = demand_check(cycle, _sources({"drive_cycle": {"mass_kg": 3000.0}}))
    assert heavy.peak_demand_w > demand_check(cycle, _sources({})).peak_demand_w * 1.5
    small = demand_check(cycle, _sources({"fuel_cell": {"i_nom_a": 100.0}}))
    assert small.sustained_rating_w == pytest.approx(100.0 * 41.15 + 80.0 * 48.0)
    assert small.time_above_rating_s > 0 and not small.beyond_uc
    tiny = demand_check(cycle, _sources({"fuel_cell": {"i_nom_a": 20.0}, "battery": {"modules_in_series": 2}}))
    assert tiny.sustained_rating_w == pytest.approx(20.0 * 41.15 + 80.0 * 24.0)
    assert tiny.beyond_uc
    assert tiny.message("udds") == (
        f"cycle 'udds' demands up to 10.9 kW (at 195 s), above the sources' sustained 2.7 kW for "
        f"{tiny.time_above_rating_s:g} s; its hardest stretch takes {tiny.largest_excess_energy_j / 1e3:.1f} kJ from "
        "the ultracapacitor, more than the 29.5 kJ it holds above 290 V: the bus will sag below its limit"
    )
    assert tiny.largest_excess_energy_j > 2 * tiny.uc_buffer_j


def test_the_hardest_stretch_is_the_energy_of_consecutive_intervals_above():
    """Half-second intervals; stretches above the rating of 1 interval at +3 kW, then (after one
    interval below) 3 at +2 kW, then 2 at +0.5 W: the second is the hardest, 3 kJ."""
    t = np.arange(0.0, 6.0, 0.5)
    excess = np.array([0, 3e3, 0, 2e3, 2e3, 2e3, 0, 0.5, 0.5, 0, 0, 0])
    cycle = DriveCycle("steps", t, np.zeros_like(t), load_w=excess + SUSTAINED_W)
    check = demand_check(cycle, _sources({}))
    assert check.time_above_rating_s == 3.0
    assert check.largest_excess_energy_j == pytest.approx(3e3, abs=1e-9)
    assert check.peak_demand_w == SUSTAINED_W + 3e3 and check.peak_time_s == 1.0  # the interval's end
    assert check.leans_on_uc and not check.beyond_uc
    assert check.message("steps") == (
        "cycle 'steps' demands up to 17.1 kW (at 1 s), above the sources' sustained 14.1 kW for 3 s; its hardest "
        "stretch takes 3.0 kJ from the ultracapacitor (it holds 29.5 kJ above 290 V)"
    )


def test_a_single_half_second_above_the_rating_leans_on_the_uc():
    t = np.array([0.0, 0.5, 1.0])
    check = demand_check(DriveCycle("blip", t, np.zeros(3), load_w=np.array([SUSTAINED_W + 1.0, 0, 0])), _sources({}))
    assert check.time_above_rating_s == 0.5 and check.leans_on_uc


def test_a_uc_starting_below_the_bus_limit_holds_nothing_for_it():
    check = demand_check(load_cycle("udds"), _sources({"ultracapacitor": {"v_init_v": 280.0}}))
    assert check.uc_buffer_j == 0.0


def test_the_check_is_a_frozen_record():
    check = demand_check(load_cycle("udds"), _sources({}))
    with pytest.raises(AttributeError):
        check.peak_demand_w = 0.0
    assert check.as_dict()["leans_on_uc"] is False and check.as_dict()["beyond_uc"] is False


def _frame(**columns) -> pd.DataFrame:
    n = 10
    base = {
        "time": np.arange(n) * 0.1,
        "drive_cycle.p_load_w": np.full(n, 3000.0),
        "ultracapacitor.v_bus_v": np.full(n, 300.0),
        "ultracapacitor.p_uc_w": np.full(n, 100.0),
        "ultracapacitor.limit_active": np.zeros(n),
        "battery.p_bat_w": np.full(n, 500.0),
        "battery.limit_active": np.zeros(n),
    }
    base["drive_cycle.i_load_a"] = base["drive_cycle.p_load_w"] / base["ultracapacitor.v_bus_v"]
    for name, values in columns.items():
        base[name.replace("__", ".")] = values
    return pd.DataFrame(base)


STORAGES = ["battery.p_bat_w", "ultracapacitor.p_uc_w"]


def test_a_run_whose_sources_met_the_demand_has_none_unmet():
    unmet = unmet_demand(_frame(), "ultracapacitor.v_bus_v", STORAGES)
    assert unmet["duration_s"] == 0.0 and unmet["first_time_s"] is None and unmet["energy_not_drawn_j"] == 0.0


@pytest.mark.parametrize(
    "cause",
    [
        "load not supplied",
        "bus below 290 V under load",
        "ultracapacitor.limit_active while discharging",
        "battery.limit_active while discharging",
    ],
)
def test_each_cause_of_unmet_demand_is_measured(cause):
    hit = np.zeros(10, dtype=bool)
    hit[3:6] = True  # 0.3 s from t = 0.3 s
    if cause == "load not supplied":  # the bus was down: the load drew nothing
        frame = _frame(drive_cycle__i_load_a=np.where(hit, 0.0, 10.0))
    elif cause.startswith("bus below"):
        v = np.where(hit, 280.0, 300.0)
        frame = _frame(ultracapacitor__v_bus_v=v, drive_cycle__i_load_a=3000.0 / v)
    else:
        frame = _frame(**{cause.split()[0].replace(".", "__"): hit.astype(float)})
    unmet = unmet_demand(frame, "ultracapacitor.v_bus_v", STORAGES)
    assert unmet["duration_s"] == pytest.approx(0.3)
    assert unmet["first_time_s"] == pytest.approx(0.3)
    assert unmet["by_cause_s"][cause] == pytest.approx(0.3)
    assert sum(unmet["by_cause_s"].values()) == pytest.approx(0.3)
    assert unmet["intervals"] == [pytest.approx([0.3, 0.6])]
    assert unmet["energy_not_drawn_j"] == pytest.approx(3000.0 * 0.3 if cause == "load not supplied" else 0.0)
    assert list(unmet_demand_mask(frame, "ultracapacitor.v_bus_v", STORAGES)) == list(hit)


def test_a_storage_at_its_limit_while_charging_or_a_low_bus_without_load_is_not_unmet_demand():
    hit = np.zeros(10)
    hit[2:4] = 1.0
    charging = _frame(ultracapacitor__limit_active=hit, ultracapacitor__p_uc_w=np.full(10, -200.0))
    assert unmet_demand(charging, "ultracapacitor.v_bus_v", STORAGES)["duration_s"] == 0.0
    braking = _frame(
        ultracapacitor__v_bus_v=np.full(10, 280.0),
        drive_cycle__p_load_w=np.full(10, -500.0),
        drive_cycle__i_load_a=np.full(10, -500.0 / 280.0),
    )
    assert unmet_demand(braking, "ultracapacitor.v_bus_v", STORAGES)["duration_s"] == 0.0


def test_the_load_short_of_its_demand_counts_beyond_the_coupling_margin():
    """A master exchanging the bus voltage a step late draws up to 0.3 % off: not unmet. 2 % short
    is (and its energy is counted); on a small demand the margin scales with it."""
    coupling = _frame(drive_cycle__i_load_a=np.full(10, 0.995 * 3000.0 / 300.0))
    assert unmet_demand(coupling, "ultracapacitor.v_bus_v", STORAGES)["duration_s"] == 0.0
    short = _frame(drive_cycle__i_load_a=np.full(10, 0.98 * 3000.0 / 300.0))
    unmet = unmet_demand(short, "ultracapacitor.v_bus_v", STORAGES)
    assert unmet["duration_s"] == pytest.approx(0.9)  # the last record closes the run: it lasts 0 s
    assert unmet["energy_not_drawn_j"] == pytest.approx(0.02 * 3000.0 * 0.9)
    small = _frame(drive_cycle__p_load_w=np.full(10, 20.0), drive_cycle__i_load_a=np.full(10, 19.5 / 300.0))
    assert unmet_demand(small, "ultracapacitor.v_bus_v", STORAGES)["duration_s"] == pytest.approx(0.9)
    met_small = _frame(drive_cycle__p_load_w=np.full(10, 50.0), drive_cycle__i_load_a=np.full(10, 50.0 / 300.0))
    assert unmet_demand(met_small, "ultracapacitor.v_bus_v", STORAGES)["duration_s"] == 0.0


def test_braking_is_never_unmet_demand_whatever_the_load_draws():
    braking = _frame(drive_cycle__p_load_w=np.full(10, -500.0), drive_cycle__i_load_a=np.full(10, -1000.0 / 300.0))
    unmet = unmet_demand(braking, "ultracapacitor.v_bus_v", STORAGES)
    assert unmet["duration_s"] == 0.0 and unmet["energy_not_drawn_j"] == 0.0


def test_the_bounds_of_each_cause():
    """The bus at exactly 290 V is at its limit, not below; no demand is no load; a storage at its
    limit with no current is not discharging; a small demand or discharge still counts."""
    at_limit = _frame(ultracapacitor__v_bus_v=np.full(10, 290.0), drive_cycle__i_load_a=np.full(10, 3000.0 / 290.0))
    assert unmet_demand(at_limit, "ultracapacitor.v_bus_v", STORAGES)["duration_s"] == 0.0
    idle = _frame(
        ultracapacitor__v_bus_v=np.full(10, 280.0),
        drive_cycle__p_load_w=np.zeros(10),
        drive_cycle__i_load_a=np.zeros(10),
    )
    assert unmet_demand(idle, "ultracapacitor.v_bus_v", STORAGES)["duration_s"] == 0.0
    trickle = _frame(
        ultracapacitor__v_bus_v=np.full(10, 280.0),
        drive_cycle__p_load_w=np.full(10, 0.5),
        drive_cycle__i_load_a=np.full(10, 0.5 / 280.0),
    )
    assert unmet_demand(trickle, "ultracapacitor.v_bus_v", STORAGES)["duration_s"] == pytest.approx(0.9)
    for power, expected in ((0.0, 0.0), (0.5, 0.9)):
        frame = _frame(battery__limit_active=np.ones(10), battery__p_bat_w=np.full(10, power))
        assert unmet_demand(frame, "ultracapacitor.v_bus_v", STORAGES)["duration_s"] == pytest.approx(expected)


def test_a_storage_without_its_columns_is_left_out():
    frame = _frame().drop(columns=["battery.p_bat_w"])
    unmet = unmet_demand(frame, "ultracapacitor.v_bus_v", STORAGES)
    assert "battery.limit_active while discharging" not in unmet["by_cause_s"]


def test_every_stretch_is_listed_up_to_fifty():
    n = 300
    v_bus = np.where(np.arange(n) % 4 == 1, 280.0, 300.0)
    frame = pd.DataFrame(
        {
            "time": np.arange(n) * 0.1,
            "drive_cycle.p_load_w": np.full(n, 3000.0),
            "ultracapacitor.v_bus_v": v_bus,
            "drive_cycle.i_load_a": 3000.0 / v_bus,
        }
    )
    unmet = unmet_demand(frame, "ultracapacitor.v_bus_v", STORAGES)
    assert len(unmet["intervals"]) == 50
    assert unmet["intervals"][:2] == [pytest.approx([0.1, 0.2]), pytest.approx([0.5, 0.6])]
    assert unmet["duration_s"] == pytest.approx(75 * 0.1)


def test_a_stretch_that_lasts_to_the_end_of_the_run():
    hit = np.zeros(10, dtype=bool)
    hit[7:] = True
    frame = _frame(battery__limit_active=hit.astype(float))
    unmet = unmet_demand(frame, "ultracapacitor.v_bus_v", STORAGES)
    assert unmet["intervals"] == [pytest.approx([0.7, 0.9])] and unmet["duration_s"] == pytest.approx(0.2)


def test_a_tiny_demand_on_a_bus_that_is_down_is_unmet_and_a_tiny_braking_never_is():
    down = _frame(drive_cycle__p_load_w=np.full(10, 0.5), drive_cycle__i_load_a=np.zeros(10))
    assert unmet_demand(down, "ultracapacitor.v_bus_v", STORAGES)["by_cause_s"]["load not supplied"] == pytest.approx(
        0.9
    )
    braking = _frame(drive_cycle__p_load_w=np.full(10, -0.5), drive_cycle__i_load_a=np.full(10, -1.0 / 300.0))
    assert unmet_demand(braking, "ultracapacitor.v_bus_v", STORAGES)["duration_s"] == 0.0


def test_the_runs_own_pack_and_stack_reach_the_soc_correction_and_the_cost():
    """A run's battery capacity and stack size (not the shipped datasheets') are what the SOC
    correction's charge and the replacement cost's ratings read."""
    from orchestrator.results.economy import charge_deficit_j

    shipped, bigger = _sources({}), _sources({"battery": {"q_rated_ah": 80.0}, "fuel_cell": {"i_max_a": 400.0}})
    assert bigger.pack_q_max_ah > 1.5 * shipped.pack_q_max_ah
    assert bigger.ratings["pack_kwh"] > 1.5 * shipped.ratings["pack_kwh"]
    assert bigger.ratings["stack_kw"] > shipped.ratings["stack_kw"]
    deficit = charge_deficit_j(0.70, 0.69, 50.0, bigger.pack_q_max_ah)
    assert deficit == pytest.approx(0.01 * bigger.pack_q_max_ah * 3600.0 * 50.0)
    assert deficit > charge_deficit_j(0.70, 0.69, 50.0)  # the shipped pack's


def test_the_cost_hands_the_runs_pack_capacity_to_the_soc_correction(monkeypatch):
    """``economy_and_cost`` corrects the hydrogen with the capacity of the run's pack."""
    from orchestrator.results import economy

    seen = {}

    def fuel_economy(steps, interval, balances, roles, q_max_ah=None):
        seen["q_max_ah"] = q_max_ah
        raise StopIteration

    monkeypatch.setattr(economy, "fuel_economy", fuel_economy)
    bigger = _sources({"battery": {"q_rated_ah": 80.0}})
    with pytest.raises(StopIteration):
        economy.economy_and_cost(None, None, [], None, bigger)
    assert seen["q_max_ah"] == bigger.pack_q_max_ah
