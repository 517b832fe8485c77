"""The MPC strategy in the co-simulation: charge sustained and less hydrogen than flc on UDDS, its
plans timed in the summary and within the EMS period, the preview given the case's own cycle, and
the Python API's summary like the command's."""

import pytest

from orchestrator.api import simulate
from orchestrator.case import Case, prepare


@pytest.fixture(scope="module")
def udds(fmu_dir):
    return {ems: simulate("udds", ems=ems, fmu_dir=fmu_dir).summary for ems in ("mpc", "flc")}


def test_mpc_sustains_the_charge_and_beats_flc_on_udds(udds):
    mpc, flc = udds["mpc"]["economy"], udds["flc"]["economy"]
    assert abs(mpc["delta_soc_pp"]) < 1.0
    assert mpc["h2_soc_corrected_g"] < flc["h2_soc_corrected_g"]


@pytest.mark.slow
def test_mpc_beats_flc_on_wltc_through_its_integral_term(fmu_dir):
    """WLTC class 3b asks more of the pack than UDDS, on which the value of charge is tuned: with
    its integral term the MPC uses less SOC-corrected hydrogen than flc and keeps more charge;
    without it (k_i = 0) it loses to flc."""
    runs = {
        name: simulate("wltc3b", ems=ems, fmu_dir=fmu_dir, overrides=overrides).summary["economy"]
        for name, ems, overrides in (
            ("flc", "flc", {}),
            ("mpc", "mpc", {}),
            ("mpc p", "mpc", {"ems.mpc_soc_integral_gain_per_s": 0.0}),
        )
    }
    assert runs["mpc"]["h2_soc_corrected_g"] < runs["flc"]["h2_soc_corrected_g"] < runs["mpc p"]["h2_soc_corrected_g"]
    assert runs["mpc"]["delta_soc_pp"] > runs["mpc p"]["delta_soc_pp"] + 1.5


def test_every_plan_is_timed_and_fits_the_ems_period(udds):
    timing = udds["mpc"]["decision_time"]
    assert timing["decisions"] == timing["recorded"] == 1370  # one a second, 0 to 1369 s
    assert 0 < timing["median_s"] <= timing["p99_s"] <= timing["max_s"]
    assert timing["ems_period_s"] == 0.1 and timing["fits_ems_period"] == (timing["p99_s"] < 0.1)
    assert udds["flc"]["decision_time"] is None  # a strategy that does not plan


def test_the_preview_is_the_cycle_the_case_drives(fmu_dir):
    prepared = prepare(Case("ftp", "mpc", overrides={"ems.mpc_predictor": "preview"}), fmu_dir)
    ems = prepared.system.component_of("EMS")
    assert ems.parameters["preview_cycle"] == prepared.system.component_of("DriveCycle").parameters["cycle"]
    given = prepare(
        Case("ftp", "mpc", overrides={"ems.mpc_predictor": "preview", "ems.preview_cycle": "udds"}), fmu_dir
    )
    assert given.system.component_of("EMS").parameters["preview_cycle"] == "udds"
    online = prepare(Case("ftp", "mpc"), fmu_dir)
    assert "preview_cycle" not in online.system.component_of("EMS").parameters


def test_the_perfect_preview_runs_on_the_cycle_it_is_given(fmu_dir):
    summary = simulate(
        "udds", ems="mpc", overrides={"ems.mpc_predictor": "preview"}, stop_time_s=120.0, fmu_dir=fmu_dir
    ).summary
    assert summary["completed"] and summary["decision_time"]["decisions"] == 121  # at 0, 1, ..., 120 s
