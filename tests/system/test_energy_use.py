"""The energy-use table: each row from the audit or the road-load model, and the rows adding up."""

import pytest

from orchestrator.api import simulate


@pytest.fixture(scope="module")
def run(fmu_dir):
    return simulate("udds", fmu_dir=fmu_dir)


@pytest.fixture(scope="module")
def udds(run):
    return run.summary


def test_the_storages_out_and_in_are_their_net_and_throughput(run):
    use, audit = run.summary["energy_use"], {b["component"]: b for b in run.first_law_audit}
    for name, key in (("battery", "battery"), ("ultracapacitor", "ultracapacitor")):
        row = use[key]
        assert row["out_wh"] - row["in_wh"] == pytest.approx(audit[name]["terminal_j"] / 3600, abs=1e-9)
        assert row["out_wh"] + row["in_wh"] == pytest.approx(audit[name]["throughput_j"] / 3600, abs=1e-9)
        assert row["out_wh"] > 0 and row["in_wh"] > 0
    # the pack cycles far more than its net: the 224 Wh out, 218 Wh in for a net 6.5 Wh
    assert use["battery"]["out_wh"] > 20 * use["battery"]["net_wh"] > 0


def test_the_load_split_adds_up_to_the_load_drawn_and_the_bus_balances(udds):
    use = udds["energy_use"]
    split = use["load_split_wh"]
    assert split["aerodynamic"] > 0 and split["rolling"] > 0 and split["inertia"] > 0 and split["regenerated"] < 0
    parts = split["aerodynamic"] + split["rolling"] + split["inertia"] + split["regenerated"] + split["auxiliaries"]
    assert parts == pytest.approx(use["load_wh"], abs=1e-6)
    assert abs(use["load_split_residual_wh"]) < 1e-6
    assert abs(use["bus_balance_residual_wh"]) < 1e-3 * use["load_wh"]
    stack = use["stack_electric_wh"] + use["stack_heat_wh"] + use["stack_unreacted_h2_wh"]
    assert stack == pytest.approx(use["hydrogen_lhv_wh"], rel=1e-9)


@pytest.mark.parametrize("stop_s, step_s", [(200.0, 0.05), (200.0, 0.1), (333.3, 0.05)])
def test_a_run_shorter_than_the_cycle_splits_only_what_it_drove(fmu_dir, stop_s, step_s):
    """Mid-hill, where the load is kilowatts: the split's window is the records' (each recorded
    load the mean over the step after its time)."""
    use = simulate("udds", stop_time_s=stop_s, step_s=step_s, fmu_dir=fmu_dir).summary["energy_use"]
    assert abs(use["load_split_residual_wh"]) < 1e-6


def test_the_split_counts_the_standing_auxiliaries_after_the_trace_ends(fmu_dir):
    """The run's last step lies after UDDS ends (stop time one step past it), where the car stands
    drawing its auxiliaries: the split counts them, and its parts add up to the audit's load."""
    run = simulate("udds", stop_time_s=1369.05, overrides={"drive_cycle.aux_power_w": 300.0}, fmu_dir=fmu_dir)
    use = run.summary["energy_use"]
    split = use["load_split_wh"]
    assert split["auxiliaries"] > 0 and abs(use["load_split_residual_wh"]) < 1e-6
    parts = split["aerodynamic"] + split["rolling"] + split["inertia"] + split["regenerated"] + split["auxiliaries"]
    assert parts == pytest.approx(use["load_wh"], abs=1e-6)
