"""The first-law audit closes for every component on a run, and fails when any of its terms is
wrong: the hydrogen misreported, a voltage scaled, a loss dropped."""

import pytest

from orchestrator.masters.master import MasterOptions, run_system
from orchestrator.results.claims import MONITORED
from orchestrator.results.energy_audit import BATTERY_TOLERANCE, first_law_audit
from orchestrator.system import vehicle_system


@pytest.fixture(scope="module")
def steps(fmu_dir):
    system = vehicle_system("udds", "flc", "wnn_pi")
    return run_system(system, fmu_dir, MasterOptions(stop_time_s=400.0, monitor=MONITORED)).steps


def _by_component(steps):
    return {b["component"]: b for b in first_law_audit(steps)}


def test_every_component_balances_on_a_run(steps):
    audit = _by_component(steps)
    assert set(audit) == {"fuel cell", "battery", "ultracapacitor", "FC converter", "BAT converter", "bus"}
    assert [name for name, b in audit.items() if not b["closes"]] == []
    fc = audit["fuel cell"]
    assert fc["electric_j"] > 0 and fc["heat_j"] > 0 and fc["unreacted_j"] > 0
    # stack efficiency on LHV near its ~50 % at nominal: electric over the hydrogen's LHV
    assert 0.4 < fc["electric_j"] / fc["source_j"] < 0.7


def test_the_battery_closes_with_its_polarisation_loss_booked(steps):
    battery = _by_component(steps)["battery"]
    assert set(battery["phases"]) == {"discharging", "charging"}
    # the polarisation term dissipates about as much as the resistance (3.7 against 3.8 Wh on UDDS)
    assert 0.3 < battery["polarisation_j"] / battery["ohmic_j"] < 3.0
    assert battery["worst_fraction"] < BATTERY_TOLERANCE / 10
    without = steps.copy()
    without["battery.p_polarisation_w"] = 0.0
    broken = _by_component(without)["battery"]
    assert not broken["closes"] and abs(broken["residual_j"] - battery["polarisation_j"]) < 1e-6 * battery["ohmic_j"]


def test_a_balance_with_no_throughput_fails_when_its_residual_is_large(steps):
    """A run that moved nothing through the battery cannot close its balance vacuously."""
    idle = steps.copy()
    idle["converters.i_bat_a"] = 0.0
    idle["battery.p_ohmic_w"] = 0.0
    idle["battery.p_polarisation_w"] = 0.0
    assert _by_component(idle)["battery"]["closes"]  # nothing flowed, nothing is missing
    idle["battery.p_ohmic_w"] = 5e3  # a loss from nowhere: 5 kW with no current
    battery = _by_component(idle)["battery"]
    assert battery["throughput_j"] == 0.0 and not battery["closes"]


@pytest.mark.parametrize(
    "column, factor, broken",
    [
        ("fuel_cell.h2_used_g", 2.0, {"fuel cell"}),
        ("fuel_cell.v_fc_v", 1.5, {"fuel cell", "FC converter"}),
        ("fuel_cell.v_act_v", 0.0, {"fuel cell"}),
        ("fuel_cell.u_h2", 0.5, {"fuel cell"}),
        ("battery.v_bat_v", 1.5, {"battery", "BAT converter"}),
        ("battery.p_ohmic_w", 0.0, {"battery"}),
        ("battery.p_polarisation_w", 0.0, {"battery"}),
        ("battery.p_polarisation_w", 1.1, {"battery"}),
        ("ultracapacitor.e_loss_j", 0.0, {"ultracapacitor"}),
        ("ultracapacitor.e_stored_j", 1.1, {"ultracapacitor"}),
        ("ultracapacitor.v_bus_v", 1.5, {"FC converter", "BAT converter"}),
        ("converters.p_fc_loss_w", 0.0, {"FC converter"}),
        ("converters.p_bat_loss_w", 0.0, {"BAT converter"}),
        ("drive_cycle.i_load_a", 1.02, {"bus"}),
    ],
)
def test_a_wrong_term_breaks_its_balance(steps, column, factor, broken):
    tampered = steps.copy()
    tampered[column] = tampered[column] * factor
    failing = {name for name, b in _by_component(tampered).items() if not b["closes"]}
    assert broken <= failing, f"{column} x {factor}: failing {failing}"
