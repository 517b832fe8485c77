"""The claims say what keeps them: enforced ones with the time their saturation was active,
emergent ones that the control must earn, and each emergent claim fails when the design that
earns it is broken on purpose (a detuned controller, an EMS without its filter, no SOC
supervision) and holds where it should."""

import numpy as np
import pandas as pd
import pytest

from orchestrator.masters.master import MasterOptions, run_system
from orchestrator.results.claims import (
    EMERGENT,
    ENFORCED,
    FC_SLEW_LIMIT_W_PER_S,
    MONITORED,
    claims_summary,
    evaluate_claims,
    fc_power_slew,
    hydrogen_claim,
)
from orchestrator.results.economy import soc_corrected_hydrogen
from orchestrator.system import vehicle_system

WINDOW_S = 400.0


def _run(fmu_dir, control="wnn_pi", overrides=None, stop_time_s=WINDOW_S, ems="flc"):
    system = vehicle_system("udds", ems, control, overrides or {})
    return run_system(system, fmu_dir, MasterOptions(stop_time_s=stop_time_s, monitor=MONITORED)).steps


@pytest.fixture(scope="module")
def default(fmu_dir):
    return _run(fmu_dir)


def _claim(steps, start):
    return next(c for c in evaluate_claims(steps) if c.name.startswith(start))


def test_every_claim_is_labelled_with_what_keeps_it(default):
    summary = claims_summary(default)
    claims = summary["claims"]
    assert summary["claim_counts"]["thesis_enforced"]["of"] == 9
    assert summary["claim_counts"]["thesis_emergent"]["of"] == 3
    for c in claims:
        if c["kind"] == ENFORCED:
            assert c["enforced_by"] and c["limit_active_s"] >= 0.0, c["name"]
        else:
            assert not c["enforced_by"] and c["source"], c["name"]
    # the battery's charge limit is a real, active saturation on UDDS: the margin is reported
    charge = next(c for c in claims if c["name"] == "battery current >= -20 A")
    assert charge["kind"] == ENFORCED and charge["limit_active_s"] > 10.0
    assert summary["thesis_claims_hold"]


def test_a_detuned_battery_controller_breaks_the_bus_band(fmu_dir, default):
    assert _claim(default, "bus voltage >= 290").holds
    detuned = _run(fmu_dir, "pi", {"converters.pi_kp": 0.3, "converters.pi_ki": 0.02})
    assert not _claim(detuned, "bus voltage >= 290").holds
    assert _claim(detuned, "bus within").value < _claim(default, "bus within").value - 0.2


def test_the_regulation_claim_holds_when_the_fc_follows_the_load(fmu_dir):
    """Without the load filter the stack follows the load and the bus stays within +/- 2 %; the
    same change takes the fast load away from the ultracapacitor and raises the stack's slew."""
    unfiltered = _run(fmu_dir, overrides={"ems.load_filter_time_constant_s": 0.2})
    assert _claim(unfiltered, "bus within").holds
    assert not _claim(unfiltered, "ultracapacitor carries").holds


def test_an_ems_without_its_filter_breaks_the_fast_load_share_and_the_slew(fmu_dir, default):
    assert _claim(default, "ultracapacitor carries").holds
    unfiltered = _run(fmu_dir, overrides={"ems.load_filter_time_constant_s": 0.2})
    share = _claim(unfiltered, "ultracapacitor carries")
    assert not share.holds and share.value < 0.5
    assert _claim(unfiltered, "FC power slew").value > 2 * _claim(default, "FC power slew").value


def test_the_slew_claim_measures_the_stack_power():
    t = np.arange(0.0, 100.0, 0.2)
    ramp = pd.DataFrame({"time": t, "fuel_cell.p_fc_w": np.minimum(t * 300.0, 9000.0)})
    step = pd.DataFrame({"time": t, "fuel_cell.p_fc_w": np.where(t >= 50.0, 3000.0, 0.0)})
    assert fc_power_slew(ramp)[0] == pytest.approx(300.0) and fc_power_slew(ramp)[0] <= FC_SLEW_LIMIT_W_PER_S
    rate, when = fc_power_slew(step)
    assert rate == pytest.approx(3000.0) and 50.0 <= when <= 51.0


def test_no_soc_supervision_breaks_the_soc_floor(fmu_dir, default):
    assert _claim(default, "battery SOC >= 60").holds
    unsupervised = _run(fmu_dir, overrides={"battery.soc_init": 0.605, "ems.charging_power_w": 0.0})
    floor = _claim(unsupervised, "battery SOC >= 60")
    assert floor.kind == EMERGENT and not floor.holds


def test_the_hydrogen_comparison_can_go_either_way(fmu_dir):
    """flc against rule at equal final SOC on the whole UDDS: a thermostat too weak for the cycle
    (800 W) leaves the battery to pay, and putting that charge back costs more hydrogen than flc
    used; the default rule (1.6 kW) is measured, not assumed (docs/claims.md)."""
    flc = soc_corrected_hydrogen(_run(fmu_dir, stop_time_s=None))
    wasteful = soc_corrected_hydrogen(_run(fmu_dir, ems="rule", overrides={"ems.rule_p_on_w": 800.0}, stop_time_s=None))
    claim = hydrogen_claim(flc, wasteful, "udds")
    assert claim.holds and claim.value < 1.0
    for run in (flc, wasteful):
        assert 0.3 < run["chain_efficiency"] < 0.6
        assert run["h2_soc_corrected_g"] == pytest.approx(run["h2_used_g"] + run["correction_g"])
    reversed_claim = hydrogen_claim(wasteful, flc, "udds")
    assert not reversed_claim.holds


BOUNDS = [  # (claim, column, a value beyond the bound, a value just inside it, scale of the column)
    ("bus voltage >= 290", "ultracapacitor.v_bus_v", 289.0, 290.1, 1.0),
    ("bus voltage <= 325", "ultracapacitor.v_bus_v", 326.0, 324.9, 1.0),
    ("battery SOC >= 60", "battery.soc", 0.59, 0.601, 0.01),
    ("battery SOC <= 90", "battery.soc", 0.91, 0.899, 0.01),
    ("FC current >= 0", "converters.i_fc_a", -0.5, 0.0, 1.0),
    ("FC current <= 250", "converters.i_fc_a", 251.0, 249.9, 1.0),
    ("battery current >= -20", "converters.i_bat_a", -20.5, -19.99, 1.0),
    ("battery current <= 80", "converters.i_bat_a", 80.5, 79.99, 1.0),
    ("d_fc <= 0.9", "converters.d_fc", 0.91, 0.8999, 1.0),
    ("d_bat_boost <= 0.9", "converters.d_bat_boost", 0.91, 0.8999, 1.0),
    ("d_bat_buck <= 0.9", "converters.d_bat_buck", 0.91, 0.8999, 1.0),
    ("FC voltage (ohmic region) >= 39.2", "fuel_cell.v_fc_v", 39.0, 39.19, 1.0),
]


@pytest.mark.parametrize("claim, column, beyond, inside, _scale", BOUNDS, ids=[b[0] for b in BOUNDS])
def test_each_bound_fails_beyond_it_and_holds_inside_it(default, claim, column, beyond, inside, _scale):
    """Both sides of every bound, enforced and emergent: one sample beyond the bound fails the claim
    (with that sample's value and time), one just inside it (within the 0.1 % slack) holds."""
    assert _claim(default, claim).holds
    k = len(default) // 2
    for value, holds in ((beyond, False), (inside, True)):
        tampered = default.copy()
        tampered.loc[k, column] = value
        verdict = _claim(tampered, claim)
        assert verdict.holds is holds, (claim, value, verdict)
        if not holds:
            assert verdict.time_s == pytest.approx(tampered["time"].iloc[k])
