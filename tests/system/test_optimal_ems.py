"""The EMS strategies against the DP optimum, the ECMS's charge-sustaining factor, the backward
model against the co-simulation, the SOC supervision over long runs, and the commands' bad input."""

import subprocess
import sys

import pandas as pd
import pytest

from orchestrator.api import simulate


@pytest.fixture(scope="module")
def study(fmu_dir, tmp_path_factory):
    from orchestrator.optimal.study import optimal_ems
    from orchestrator.results.economy import Prices

    out = tmp_path_factory.mktemp("optimal")
    result = optimal_ems(
        out,
        fmu_dir,
        cycles=("udds",),
        strategies=("rule", "ecms"),
        refinements=(),
        workers=0,
        front_weights=(0.0, Prices.default().h2_g_per_usd),
    )
    return out, result


@pytest.mark.slow
def test_the_optimum_is_below_every_strategy_at_equal_soc(study):
    _, result = study
    table = result["strategies"]
    assert set(table["strategy"]) == {"rule", "ecms"}
    for row in table.itertuples():
        assert row.dp_h2_g < row.h2_soc_corrected_g, row.strategy
        assert 0 < row.above_optimum_pct < 30, row.strategy
        # without a correction: the optimum to the run's own final SOC uses less than the run
        assert row.dp_at_own_soc_g < row.h2_used_g and row.above_optimum_at_own_soc_pct > 0, row.strategy
        assert row.dp_at_own_soc_final >= row.soc_final - 1e-6
        assert row.claims == 17 and row.claims_held >= 13


@pytest.mark.slow
def test_the_backward_model_reproduces_each_runs_hydrogen_and_final_soc(study):
    _, result = study
    for row in result["strategies"].itertuples():
        assert abs(row.model_h2_error_pct) < 2.0, row.strategy
        assert abs(row.model_soc_error_pct) < 2.0, row.strategy


@pytest.mark.slow
def test_the_shipped_ecms_factor_sustains_the_charge_on_udds(study):
    _, result = study
    ecms = result["strategies"].set_index("strategy").loc["ecms"]
    assert abs(ecms["soc_final"] - 0.70) < 5e-4
    assert abs(ecms["correction_g"]) < 0.05


@pytest.mark.slow
def test_the_dp_prices_charge_below_the_correction_and_writes_its_files(study):
    out, result = study
    prices = result["prices"].set_index("cycle").loc["udds"]
    # the optimum adds charge at the FC's best operating points; the correction at the run's mean
    assert 0.5 < prices["dp_price_g_per_soc_point"] < prices["correction_price_g_per_soc_point"] < 3.0
    for name in ("optimal_ems.md", "strategies.csv", "refinement.csv", "traces.csv", "traces.png"):
        assert (out / name).stat().st_size > 0, name
    traces = pd.read_csv(out / "traces.csv")
    assert set(traces["run"]) == {"DP optimum", "rule", "ecms"}
    assert (traces.groupby("run").size() == 1370).all()


def test_recharging_from_62_percent_keeps_the_soc_in_the_band_where_60_percent_does_not(fmu_dir):
    """Close to the band's floor on UDDS with flc: the thesis's rule (recharge below 60 %) lets the
    SOC fall under 60 % before the FC's extra power takes hold; the shipped 62 % does not."""
    lows = {}
    for start, on in ((0.6005, 0.60), (0.6205, 0.62)):
        run = simulate(
            "udds",
            ems="flc",
            overrides={"battery.soc_init": start, "ems.soc_recharge_on": on},
            stop_time_s=200,
            fmu_dir=fmu_dir,
        )
        soc = run.steps["battery.soc"]
        assert soc.min() < on and soc.iloc[-1] > soc.min() + 0.005  # recharging entered and lifted it
        lows[on] = soc.min()
    assert lows[0.60] < 0.60 <= lows[0.62]


def test_charge_sustaining_reports_each_strategys_day(fmu_dir, tmp_path):
    from orchestrator.optimal.day import charge_sustaining

    table = charge_sustaining(tmp_path, fmu_dir, ("ecms",), hours=0.5, workers=0, log=lambda _: None)
    row = table.iloc[0]
    assert row["cycles"] == 1 and row["hours"] == 0.5
    assert 0.6 < row["soc_min"] <= 0.70 <= row["soc_max"] < 0.9
    assert row["time_below_band_s"] == 0 and row["time_above_band_s"] == 0
    soc = pd.read_csv(tmp_path / "soc.csv")
    assert len(soc) == 181 and soc["time_s"].iloc[-1] == 1800.0
    assert "Every strategy holds the SOC within 60-90 %" in (tmp_path / "charge_sustaining.md").read_text()


@pytest.mark.parametrize(
    "arguments, message",
    [
        (["tune-ecms", "--bracket", "3", "2"], "--bracket 3 2: two positive factors, the smaller first"),
        (["charge-sustaining", "--hours", "0", "--out", "{tmp}"], "--hours 0: more than 0 and at most 48"),
        (["optimal-ems", "--workers", "-1", "--out", "{tmp}"], "--workers -1: 0 (serially) or more"),
    ],
)
def test_the_commands_refuse_bad_options_in_one_line(tmp_path, arguments, message):
    arguments = [a.replace("{tmp}", str(tmp_path / "out")) for a in arguments]
    done = subprocess.run([sys.executable, "-m", "orchestrator", *arguments], capture_output=True, text=True)
    assert done.returncode == 1, done.stderr
    assert f"error: {message}" in done.stderr and len(done.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize(
    "strategy, overrides, side",
    [
        ("flc", {"battery.soc_init": 0.601, "ems.charging_power_w": 0.0}, "below"),
        ("flc_calibrated", {"battery.soc_init": 0.895, "ems.soc_max": 0.95}, "above"),
    ],
)
def test_charge_sustaining_names_a_strategy_that_leaves_the_band(fmu_dir, tmp_path, strategy, overrides, side):
    from orchestrator.optimal.day import charge_sustaining

    table = charge_sustaining(tmp_path, fmu_dir, (strategy,), hours=0.1, workers=0, overrides=overrides, log=print)
    row = table.iloc[0]
    assert row[f"time_{side}_band_s"] > 0
    assert row["time_below_band_s" if side == "above" else "time_above_band_s"] == 0
    assert (
        f"Not every strategy holds the SOC within 60-90 %: outside it, {strategy}."
        in (tmp_path / "charge_sustaining.md").read_text()
    )


def test_the_day_judges_the_band_as_the_soc_claims_do():
    import numpy as np

    from orchestrator.optimal.day import band_with_slack
    from orchestrator.results.claims import bound_claim

    low, high = band_with_slack()
    assert (low, high) == pytest.approx((0.5994, 0.9009))
    # the report's SOC claims on a record that touches each edge of the slack
    for soc, bound, side, holds in (
        (0.900024, 90.0, "<=", True),
        (0.9010, 90.0, "<=", False),
        (0.5995, 60.0, ">=", True),
    ):
        steps = pd.DataFrame({"time": [0.0, 1.0], "battery.soc": [0.7, soc]})
        claim = bound_claim(steps, "battery SOC", "battery.soc", bound, side, "%", 100.0)
        assert claim.holds == holds and (low <= soc <= high) == holds
    assert np.isclose(high, 0.9 * 1.001) and np.isclose(low, 0.6 * 0.999)
    # the day's count: 0.0024 points past the stop is inside, 0.1 point past is outside
    from orchestrator.optimal.day import time_outside_band

    t = np.arange(6) * 0.5
    assert time_outside_band(t, np.array([0.7, 0.900024, 0.900024, 0.5995, 0.7, 0.7])) == (0.0, 0.0)
    assert time_outside_band(t, np.array([0.7, 0.901, 0.901, 0.599, 0.7, 0.7])) == (0.5, 1.0)


@pytest.mark.slow
def test_the_total_cost_optimum_costs_less_than_every_strategy_and_the_front_is_written(study):
    out, result = study
    front, points = result["front"]["front"], result["front"]["strategies"]
    hydrogen_only, total_cost = front.sort_values("weight_g_per_usd").to_dict("records")
    assert hydrogen_only["h2_soc_corrected_g"] < total_cost["h2_soc_corrected_g"]
    assert hydrogen_only["wear_usd"] > total_cost["wear_usd"]
    assert total_cost["stack_starts"] < hydrogen_only["stack_starts"]
    # the hydrogen-only end is the hydrogen DP's optimum
    base = result["strategies"]["dp_h2_g"].iloc[0]
    assert hydrogen_only["h2_soc_corrected_g"] == pytest.approx(base, rel=1e-6)
    assert set(points["strategy"]) == {"rule", "ecms"}
    assert (points["above_total_cost_optimum_pct"] > 0).all()
    for name in ("front.csv", "front_strategies.csv", "front.png", "front.md"):
        assert (out / name).is_file(), name
