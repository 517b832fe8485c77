"""The converter pair against a fine-step integration of the full averaged model.

The reference below is written independently of ``components.converters``: explicit Euler at
1 us on the averaged power stage, with the outer voltage PI (conditional integration), the inner
current PI with the measured-voltage feed-forward, and the duty cycle clamped to [0, d_max] with
the inner integrator held while clamped.
"""

import math

import numpy as np
import pytest

from components.control.wavelet import WaveletNetwork
from components.converters import (
    MODE_BOOST,
    MODE_BUCK,
    MODE_IDLE,
    ConverterInputs,
    ConverterPair,
    ConverterState,
    default_gains,
)
from components.parameters import ParameterError

FINE_DT = 1e-6


def reference_run(pair: ConverterPair, schedule, stop_s: float, sample_s: float):
    """Fine-step averaged model. ``schedule(t)`` gives the held ConverterInputs (constant within
    each communication step of length ``sample_s``). Returns samples at multiples of sample_s."""
    ds, g = pair.datasheet, pair.gains
    bat_kp, bat_ki = pair.bat_outer.pi.kp, pair.bat_outer.pi.ki
    wnn = pair.bat_outer.wnn if pair.battery_control == "wnn_pi" else None
    fc = dict(i=0.0, z=0.0, zv=0.0)
    bat = dict(i=0.0, z=0.0, zv=0.0)
    samples = []
    n_per_sample = round(sample_s / FINE_DT)
    for k in range(round(stop_s / sample_s)):
        inp = schedule(k * sample_s)
        e = ds.v_bus_ref_v - inp.v_bus_v
        offset = wnn(e) - wnn(0.0) if wnn else 0.0
        for _ in range(n_per_sample):
            d_fc = _loop(
                fc,
                e + ds.fc_v_ref_offset_v,
                0.0,
                inp.i_fc_max_a,
                g["fc_kpv"],
                g["fc_kiv"],
                0.0,
                g["fc_kpc"],
                g["fc_kic"],
                ds.fc_inductance_h,
                inp.v_fc_v,
                inp.v_bus_v,
                ds.duty_max,
                "fc",
            )
            d_bat = _loop(
                bat,
                e,
                max(ds.bat_ref_min_a, -inp.i_bat_chg_max_a),
                min(ds.bat_ref_max_a, inp.i_bat_max_a),
                bat_kp,
                bat_ki,
                offset,
                g["bat_kpc"],
                g["bat_kic"],
                ds.bat_inductance_h,
                inp.v_bat_v,
                inp.v_bus_v,
                ds.duty_max,
                "bat",
            )
        samples.append(((k + 1) * sample_s, fc["i"], d_fc, bat["i"], d_bat))
    return np.array(samples)


def _loop(s, e, low, high, kpv, kiv, offset, kpc, kic, inductance, v_in, v_bus, d_max, kind):
    raw = kpv * e + kiv * s["zv"] + offset
    r = min(max(raw, low), high)
    if not ((raw >= high and e >= 0) or (raw <= low and e <= 0)):
        s["zv"] += e * FINE_DT
    idle = 0.0 if kind == "fc" else 0.05
    if abs(r) <= idle and abs(s["i"]) <= idle and (kind == "bat" or r <= 0):
        s["i"] = s["z"] = 0.0  # idle: switches off, no current
        return 0.0
    u = kpc * (r - s["i"]) + kic * s["z"]
    buck = kind == "bat" and r < 0
    d = (v_in - u) / v_bus if buck else 1 - (v_in - u) / v_bus
    if 0 <= d <= d_max:
        s["z"] += (r - s["i"]) * FINE_DT
    d = min(max(d, 0.0), d_max)
    v_l = v_in - d * v_bus if buck else v_in - (1 - d) * v_bus
    s["i"] += v_l / inductance * FINE_DT
    if kind == "fc" and s["i"] < 0:
        s["i"] = 0.0
    return d


def fmu_model_run(pair, schedule, stop_s, step_s):
    state = pair.initial_state()
    rows = []
    for k in range(round(stop_s / step_s)):
        out = pair.step(state, schedule(k * step_s), step_s)
        d_bat = out.d_bat_boost if out.bat_mode == MODE_BOOST else out.d_bat_buck
        rows.append(((k + 1) * step_s, out.i_fc_a, out.d_fc, out.i_bat_a, d_bat))
    return np.array(rows)


def _inputs(v_bus=300.0, i_fc_max=60.0, v_fc=45.0, v_bat=50.0, i_bat_max=80.0, i_chg=20.0):
    return ConverterInputs(v_bus, v_fc, v_bat, i_fc_max, i_bat_max, i_chg)


SCENARIOS = {
    "bus sag (load step)": lambda t: _inputs(v_bus=300.0 if t < 0.02 else 299.5),
    "bus rise (braking)": lambda t: _inputs(v_bus=300.0 if t < 0.02 else 300.4, i_fc_max=10.0),
    "FC limit step (reference)": lambda t: _inputs(v_bus=299.9, i_fc_max=20.0 if t < 0.05 else 35.0),
}


@pytest.mark.parametrize("control", ["pi", "wnn_pi"])
@pytest.mark.parametrize("scenario", list(SCENARIOS))
@pytest.mark.parametrize("step_s", [0.001, 0.01, 0.05])
def test_model_matches_the_fine_step_averaged_model(scenario, step_s, control):
    pair = ConverterPair(battery_control=control)
    schedule = SCENARIOS[scenario]
    stop = 0.2
    fine = reference_run(ConverterPair(battery_control=control), schedule, stop, step_s)
    ours = fmu_model_run(pair, schedule, stop, step_s)
    settled = ours[:, 0] > 0.0  # every communication point is past the sub-ms inner transient
    for col, name in ((1, "i_fc"), (3, "i_bat")):
        scale = np.maximum(np.abs(fine[settled, col]), 1.0)
        assert np.max(np.abs(ours[settled, col] - fine[settled, col]) / scale) < 0.02, name
    for col in (2, 4):
        assert np.max(np.abs(ours[settled, col] - fine[settled, col])) < 0.01


def test_duty_cycles_approach_the_steady_state_relations():
    pair = ConverterPair(battery_control="pi")
    state = ConverterState()
    # FC at its limit, BAT discharging at its limit: both in boost
    for _ in range(200):
        out = pair.step(state, _inputs(v_bus=298.0, i_fc_max=40.0), 0.01)
    assert out.d_fc == pytest.approx(1 - 45.0 / 298.0, abs=1e-3)
    assert out.bat_mode == MODE_BOOST
    assert out.d_bat_boost == pytest.approx(1 - 50.0 / 298.0, abs=1e-3)
    assert out.i_bat_bus_a == pytest.approx(0.88 * 50.0 / 298.0 * out.i_bat_a, rel=1e-3)
    # bus above both references (300 V BAT, 305 V FC): FC off, BAT charging in buck at its limit
    state = ConverterState()
    for _ in range(200):
        out = pair.step(state, _inputs(v_bus=307.0, i_fc_max=40.0), 0.01)
    assert out.i_fc_a == 0.0 and out.d_fc == 0.0
    assert out.bat_mode == MODE_BUCK and out.i_bat_a == pytest.approx(-20.0, rel=1e-3)
    assert out.d_bat_buck == pytest.approx(50.0 / 307.0, abs=1e-3)
    assert out.i_bat_bus_a == pytest.approx(50.0 / 307.0 * -20.0 / 0.88, rel=1e-3)


def test_fc_delivers_the_ems_limit_below_its_raised_reference():
    pair = ConverterPair(battery_control="pi")
    state = ConverterState()
    for _ in range(100):
        out = pair.step(state, _inputs(v_bus=302.0, i_fc_max=40.0), 0.01)
    assert out.i_fc_a == pytest.approx(40.0, rel=1e-3)
    assert out.bat_mode == MODE_BUCK  # the surplus charges the battery


def test_converter_power_balance_has_the_efficiency():
    pair = ConverterPair(battery_control="pi")
    state = ConverterState()
    for _ in range(300):
        out = pair.step(state, _inputs(v_bus=299.0, i_fc_max=50.0), 0.01)
    assert out.i_fc_bus_a * 299.0 == pytest.approx(0.88 * 45.0 * out.i_fc_a, rel=1e-3)


def test_zero_limits_idle_the_converters():
    pair = ConverterPair(battery_control="pi")
    state = ConverterState()
    for _ in range(100):
        out = pair.step(state, _inputs(v_bus=295.0, i_fc_max=0.0, i_bat_max=0.0), 0.01)
    assert out.i_fc_a == 0.0 and out.i_bat_a == 0.0 and out.bat_mode == MODE_IDLE
    assert out.d_fc == out.d_bat_boost == out.d_bat_buck == 0.0


def test_duty_never_exceeds_its_maximum_even_for_a_large_reference_jump():
    pair = ConverterPair(battery_control="pi")
    state = ConverterState()
    out = pair.step(state, _inputs(v_bus=290.0, i_fc_max=200.0, v_fc=40.0), 0.01)
    assert out.i_fc_ref_a > 100.0  # a jump the inner loop can only follow with its duty at 0.9
    for _ in range(50):
        out = pair.step(state, _inputs(v_bus=290.0, i_fc_max=200.0, v_fc=40.0), 0.01)
        assert 0.0 <= out.d_fc <= 0.9 and 0.0 <= out.d_bat_boost <= 0.9
    assert out.i_fc_a == pytest.approx(out.i_fc_ref_a, rel=1e-3)


def test_wnn_adds_the_network_output_to_the_pi():
    pair = ConverterPair(battery_control="wnn_pi", gains={"wnn_kp": 1.0, "wnn_ki": 0.0})
    state = ConverterState()
    e = 0.8
    out = pair.step(state, _inputs(v_bus=300.0 - e, i_fc_max=0.0), 0.01)
    net = WaveletNetwork(
        tuple(pair.gains[f"wnn_a_{k}"] for k in range(1, 9)),
        tuple(pair.gains[f"wnn_b_{k}"] for k in range(1, 9)),
        tuple(pair.gains[f"wnn_w_{k}"] for k in range(1, 9)),
    )
    assert out.i_bat_ref_a == pytest.approx(1.0 * e + net(e) - net(0.0))


def test_rwnn_runs_at_its_own_sample_time_whatever_the_step():
    results = []
    for step in (0.001, 0.005, 0.01):
        pair = ConverterPair(battery_control="rwnn_pi")
        state = pair.initial_state()
        for _ in range(round(0.5 / step)):
            out = pair.step(state, _inputs(v_bus=299.0), step)
        results.append((state.rwnn_y, out.i_bat_ref_a))
    assert results[0][0] == pytest.approx(results[1][0]) == pytest.approx(results[2][0])


def test_pole_placement_defaults():
    ds = ConverterPair().datasheet
    gains = default_gains(ds)
    w = 2 * math.pi * 1000.0
    assert gains["fc_kpc"] == pytest.approx(2 * w * 100e-6)
    assert gains["bat_kic"] == pytest.approx(w**2 * 10e-6)
    g_bat = 0.88 * 48.0 / 300.0 / 10.0016
    w_bat = 2 * math.pi * ds.bat_voltage_loop_bandwidth_hz
    assert gains["pi_kp"] == pytest.approx(2 * ds.voltage_loop_damping * w_bat / g_bat)
    assert gains["pi_ki"] == pytest.approx(w_bat**2 / g_bat)


def test_voltage_loops_respect_the_sampled_esr_bound():
    """A converter-current change moves the bus at once through the UC's ESR; with the bus sampled
    once per step the loop gain must stay below 1 (designed: below 0.5)."""
    ds = ConverterPair().datasheet
    gains = default_gains(ds)
    esr = 0.0696
    k_fc = ds.efficiency * ds.v_fc_design_v / ds.v_bus_ref_v
    k_bat = ds.efficiency * ds.v_bat_design_v / ds.v_bus_ref_v
    assert esr * (k_fc * gains["fc_kpv"] + k_bat * gains["pi_kp"]) < 0.5


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"battery_control": "fuzzy"}, "battery_control"),
        ({"mother_wavelet": "haar"}, "mother_wavelet"),
        ({"gains": {"pi_kp": -1.0}, "battery_control": "pi"}, "pi_kp"),
        ({"gains": {"wnn_a_3": 0.0}}, "wnn_a_3"),
    ],
)
def test_bad_controller_configuration_is_named(kwargs, name):
    with pytest.raises(ParameterError) as err:
        ConverterPair(**kwargs)
    assert err.value.name == name
    if name == "battery_control":
        assert "pi, wnn_pi, rwnn_pi" in str(err.value)
    if name == "mother_wavelet":
        assert "mexican_hat, mexican_hat_derivative, morlet" in str(err.value)


def test_saturation_limits_that_contradict_each_other_are_rejected():
    from components.converters import ConverterDatasheet

    with pytest.raises(ParameterError, match="bat_ref_max_a"):
        ConverterPair(ConverterDatasheet.default(bat_ref_max_a=-30.0))
    with pytest.raises(ParameterError, match="bat_ref_min_a"):
        ConverterPair(ConverterDatasheet.default(bat_ref_min_a=10.0))


@pytest.mark.parametrize(
    "field, value", [("i_bat_chg_max_a", -5.0), ("i_fc_max_a", -1.0), ("v_bus_v", math.inf), ("v_bat_v", math.nan)]
)
def test_bad_inputs_are_named(field, value):
    values = dict(v_bus_v=300.0, v_fc_v=45.0, v_bat_v=50.0, i_fc_max_a=10.0, i_bat_max_a=80.0, i_bat_chg_max_a=20.0)
    values[field] = value
    with pytest.raises(ValueError, match=field):
        ConverterInputs(**values).validate()


@pytest.mark.parametrize("down", ["v_bus_v", "v_fc_v", "v_bat_v"])
def test_a_voltage_that_is_not_up_idles_its_converter(down):
    """A master that starts its inputs at 0: no current is drawn where a voltage is not up yet,
    and the controllers do not wind up meanwhile."""
    pair = ConverterPair()
    state = pair.initial_state()
    values = dict(v_bus_v=295.0, v_fc_v=45.0, v_bat_v=50.0, i_fc_max_a=40.0, i_bat_max_a=80.0, i_bat_chg_max_a=20.0)
    values[down] = 0.0
    for _ in range(50):
        out = pair.step(state, ConverterInputs(**values), 0.02)
    if down in ("v_bus_v", "v_fc_v"):
        assert out.i_fc_a == 0.0 and out.d_fc == 0.0
    if down in ("v_bus_v", "v_bat_v"):
        assert out.i_bat_a == 0.0 and out.d_bat_boost == out.d_bat_buck == 0.0
    if down != "v_bus_v":  # the other converter works on
        assert (out.i_fc_a if down == "v_bat_v" else out.i_bat_a) > 0.0
    else:
        assert state.bat_zv == 0.0 and state.fc_zv == 0.0  # held, not wound up


@pytest.mark.parametrize("control", ["wnn_pi", "rwnn_pi"])
def test_networks_add_nothing_at_rest(control):
    pair = ConverterPair(battery_control=control)
    state = pair.initial_state()
    for _ in range(100):
        out = pair.step(state, _inputs(v_bus=300.0, i_fc_max=0.0), 0.01)
    assert out.i_bat_ref_a == pytest.approx(0.0, abs=1e-9) and out.bat_mode == MODE_IDLE
