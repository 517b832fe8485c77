"""The Li-ion pack model against the reference values of the design (SYSTEM.md 3.2)."""

import math

import pytest

from components.battery import Battery, BatteryDatasheet
from components.parameters import ParameterError


@pytest.fixture(scope="module")
def pack() -> Battery:
    return Battery()


@pytest.mark.parametrize(
    "name, expected",
    [
        ("e0_v", 52.546),
        ("k_ohm", 0.010500),
        ("a_v", 3.5431),
        ("b_per_ah", 1.5306),
        ("capacity_factor", 1.039),
        ("q_max_ah", 41.56),
        ("v_cutoff_v", 36.0),
    ],
)
def test_extracted_constants_match_the_reference(pack, name, expected):
    assert getattr(pack.constants, name) == pytest.approx(expected, rel=1e-3)


@pytest.mark.parametrize("it_ah, voltage_v", [(0, 55.70), (1.96, 52.30), (36.17, 48.00), (40, 36.28)])
def test_discharge_curve_at_nominal_current(pack, it_ah, voltage_v):
    assert pack.steady_state_voltage(it_ah, 17.4) == pytest.approx(voltage_v, rel=5e-3)


def test_constant_current_discharge_delivers_the_rated_capacity_before_cut_off(pack):
    state = pack.initial_state(soc=1.0)
    dt, t = 1.0, 0.0
    while pack.outputs(state, 17.4).v_bat_v > pack.constants.v_cutoff_v:
        pack.step(state, 17.4, dt)
        t += dt
    assert 17.4 * t / 3600 == pytest.approx(40.0, rel=1e-2)


def test_soc_follows_the_extracted_charge(pack):
    state = pack.initial_state(soc=0.7)
    pack.step(state, 41.56, 360.0)  # 4.156 Ah = 10 % of Q_max
    assert pack.outputs(state, 41.56).soc == pytest.approx(0.6, abs=1e-9)


def test_filter_settles_95_percent_within_the_response_time(pack):
    state = pack.initial_state()
    for _ in range(1000):
        pack.step(state, 40.0, pack.datasheet.response_time_s / 1000)
    assert state.i_filtered_a == pytest.approx(0.95 * 40.0, rel=2e-3)


def test_voltage_is_continuous_between_charge_and_discharge(pack):
    it = 10.0
    assert pack.voltage(it, -1e-9, 0.0) == pytest.approx(pack.voltage(it, 1e-9, 0.0), abs=1e-6)


def test_charging_raises_the_voltage_above_open_circuit(pack):
    it = 15.0
    rest = pack.voltage(it, 0.0, 0.0)
    assert pack.steady_state_voltage(it, -20.0) > rest > pack.steady_state_voltage(it, 20.0)


def test_current_limits(pack):
    state = pack.initial_state()
    assert pack.within_limits(state, 80.0) and not pack.within_limits(state, -25.0)
    assert not pack.within_limits(state, 130.0)
    for _ in range(31):
        pack.step(state, 100.0, 1.0)
    assert not pack.within_limits(state, 100.0)
    pack.step(state, 50.0, 1.0)
    assert pack.within_limits(state, 50.0)


@pytest.mark.parametrize(
    "override, name",
    [
        ({"soc_init": 1.2}, "soc_init"),
        ({"soc_init": -0.1}, "soc_init"),
        ({"q_rated_ah": 0.0}, "q_rated_ah"),
        ({"q_nom_ah": 45.0}, "q_nom_ah"),
        ({"v_exp_v": 57.0}, "v_exp_v"),
        ({"r_internal_ohm": -0.01}, "r_internal_ohm"),
        ({"v_nom_v": 52.29, "q_nom_ah": 39.99}, "q_rated_ah"),
        ({"i_discharge_peak_a": 50.0}, "i_discharge_peak_a"),
    ],
)
def test_impossible_datasheets_are_rejected_by_name(override, name):
    with pytest.raises(ParameterError) as err:
        Battery(BatteryDatasheet.default(**override))
    assert err.value.name == name


def test_a_string_of_24_modules_is_six_of_the_datasheet_pack_in_series():
    """Table IV-5's 300 V pack: six times the voltages and the resistance, the same charge."""
    from components.battery import Battery, BatteryDatasheet

    four, twenty_four = Battery(), Battery(BatteryDatasheet.default(modules_in_series=24))
    assert twenty_four.constants.q_max_ah == pytest.approx(four.constants.q_max_ah)
    for it_ah in (2.0, 12.0, 30.0):
        assert twenty_four.open_circuit_voltage(it_ah) == pytest.approx(6 * four.open_circuit_voltage(it_ah), rel=1e-9)
        loaded = four.steady_state_voltage(it_ah, 50.0)
        assert twenty_four.steady_state_voltage(it_ah, 50.0) == pytest.approx(6 * loaded, rel=1e-9)
    for bad in (0, 2.5, -4):
        with pytest.raises(ParameterError, match="modules_in_series"):
            Battery(BatteryDatasheet.default(modules_in_series=bad))


@pytest.mark.parametrize(
    "it_ah, i_filtered_a, i_a", [(2.0, 30.0, 45.0), (10.0, -15.0, -20.0), (0.5, 5.0, -10.0), (20.0, 60.0, 80.0)]
)
def test_the_open_circuit_energy_is_terminal_plus_ohmic_plus_polarisation(it_ah, i_filtered_a, i_a):
    """The model's balance at an instant: v_oc*i = v_bat*i + R*i^2 + polarisation drop * i, on
    either branch of the polarisation term (discharging and charging filtered current)."""
    from components.battery import BatteryState

    battery = Battery()
    state = BatteryState(it_ah=it_ah, i_filtered_a=i_filtered_a)
    out = battery.outputs(state, i_a)
    q = battery.constants.q_max_ah
    k = battery.constants.k_ohm
    drop = k * q / (q - it_ah) * i_filtered_a if i_filtered_a >= 0 else k * q / (it_ah + 0.1 * q) * i_filtered_a
    assert out.p_polarisation_w == pytest.approx(drop * i_a, rel=1e-12)
    assert out.v_oc_v * i_a == pytest.approx(out.v_bat_v * i_a + out.p_ohmic_w + out.p_polarisation_w, rel=1e-12)


# -- what the mutation run (tools/mutation.py) found untested -------------------------------------
@pytest.mark.parametrize(
    "override, name",
    [
        ({"cutoff_fraction": 0.0}, "cutoff_fraction"),
        ({"cutoff_fraction": 1.0}, "cutoff_fraction"),
        ({"v_full_v": 52.3}, "v_exp_v"),  # the full-charge voltage not above the exponential zone's
    ],
)
def test_more_impossible_datasheets_are_rejected_by_name(override, name):
    with pytest.raises(ParameterError) as err:
        Battery(BatteryDatasheet.default(**override))
    assert err.value.name == name


def test_the_voltage_stays_finite_and_clamped_beyond_an_empty_pack():
    """The extracted charge is clamped short of Q_max: twice Q_max gives the clamped voltage."""
    battery = Battery(BatteryDatasheet.default())
    q_max = battery.constants.q_max_ah
    clamped = battery.voltage(0.9999 * q_max, 10.0, 10.0)
    assert math.isfinite(clamped)
    assert battery.voltage(2 * q_max, 10.0, 10.0) == clamped


def test_a_full_pack_is_at_its_limit_only_while_charged():
    """Full (no charge extracted): a small discharge is taken, a small charge is not stored."""
    from components.battery import BatteryState

    battery = Battery(BatteryDatasheet.default())
    full = BatteryState(it_ah=0.0, i_filtered_a=0.0)
    assert not battery.outputs(full, 0.5).limit_active
    assert battery.outputs(full, -0.5).limit_active


@pytest.mark.parametrize(
    "override, name",
    [
        ({"q_nom_ah": 40.0}, "q_nom_ah"),  # q_nom equal to q_rated
        ({"q_exp_ah": 36.17}, "q_nom_ah"),  # q_exp equal to q_nom
        ({"v_exp_v": 48.0}, "v_exp_v"),  # v_exp equal to v_nom
        ({"v_full_v": 52.3}, "v_exp_v"),  # v_full equal to v_exp
    ],
)
def test_datasheet_points_that_coincide_are_rejected(override, name):
    with pytest.raises(ParameterError) as err:
        Battery(BatteryDatasheet.default(**override))
    assert err.value.name == name


@pytest.mark.parametrize("modules", [1, 2, 3, 5])
def test_a_string_of_any_count_scales_the_datasheet_pack(modules):
    pack = BatteryDatasheet.default(modules_in_series=modules).pack()
    assert pack.v_nom_v == pytest.approx(48.0 * modules / 4)
    assert pack.r_internal_ohm == pytest.approx(0.012 * modules / 4)
    assert pack.q_rated_ah == 40.0


def test_the_polarisation_branches_and_the_clamp_of_the_extracted_charge():
    """Discharging (i* >= 0) K*Q/(Q-it)*i*, charging K*Q/(it+0.1Q)*i*; it clamped to [0, 0.9999 Q]."""
    battery = Battery(BatteryDatasheet.default())
    c = battery.constants
    q, k = c.q_max_ah, c.k_ohm
    assert battery.polarisation_drop(10.0, 0.5) == pytest.approx(k * q / (q - 10.0) * 0.5, rel=1e-12)
    assert battery.polarisation_drop(10.0, -0.5) == pytest.approx(k * q / (10.0 + 0.1 * q) * -0.5, rel=1e-12)
    assert battery.polarisation_drop(-5.0, -0.5) == battery.polarisation_drop(0.0, -0.5)
    assert battery.polarisation_drop(2 * q, 0.5) == battery.polarisation_drop(0.9999 * q, 0.5)
    assert battery.voltage(-5.0, 0.0, 0.0) == battery.voltage(0.0, 0.0, 0.0)


def test_the_terminal_voltage_never_falls_below_zero():
    battery = Battery(BatteryDatasheet.default())
    assert battery.voltage(10.0, 0.0, 1e5) == 0.0


@pytest.mark.parametrize(
    "current_a, within", [(-20.0, True), (-20.5, False), (10.0, True), (80.0, True), (120.0, True), (120.5, False)]
)
def test_the_datasheet_current_limits_at_their_edges(current_a, within):
    from components.battery import BatteryState

    battery = Battery(BatteryDatasheet.default())
    assert battery.outputs(BatteryState(it_ah=10.0), current_a).within_limits is within


def test_the_peak_episode_accrues_only_above_the_continuous_limit_and_ends_after_its_duration():
    battery = Battery(BatteryDatasheet.default())
    state = battery.initial_state()
    battery.step(state, 80.0, 1.0)  # at the continuous limit: no peak time
    assert state.peak_time_s == 0.0
    for _ in range(30):
        battery.step(state, 100.0, 1.0)
    assert state.peak_time_s == 30.0 and battery.outputs(state, 100.0).within_limits  # 30 s of peak allowed
    battery.step(state, 100.0, 1.0)
    assert not battery.outputs(state, 100.0).within_limits
    battery.step(state, 50.0, 1.0)
    assert state.peak_time_s == 0.0


def test_the_limit_is_active_only_at_a_bound_and_towards_it():
    from components.battery import BatteryState

    battery = Battery(BatteryDatasheet.default())
    empty = 0.9999 * battery.constants.q_max_ah
    cases = [
        (BatteryState(it_ah=0.0), 0.0, False),
        (BatteryState(it_ah=0.0), -0.5, True),
        (BatteryState(it_ah=0.5), -0.5, False),
        (BatteryState(it_ah=20.0), -0.5, False),
        (BatteryState(it_ah=20.0), 0.5, False),
        (BatteryState(it_ah=empty), 0.5, True),
        (BatteryState(it_ah=empty), -0.5, False),
        (BatteryState(it_ah=empty), 0.0, False),
    ]
    for state, current_a, active in cases:
        assert battery.outputs(state, current_a).limit_active is active, (state, current_a)


def test_the_terminal_power_is_voltage_times_current():
    from components.battery import BatteryState

    out = Battery(BatteryDatasheet.default()).outputs(BatteryState(it_ah=10.0, i_filtered_a=30.0), 40.0)
    assert out.p_bat_w == pytest.approx(out.v_bat_v * 40.0, rel=1e-12)


@pytest.mark.parametrize(
    "override, name",
    [
        ({"q_exp_ah": 37.0}, "q_nom_ah"),  # the exponential zone beyond the nominal point
        ({"v_full_v": 52.0}, "v_exp_v"),  # full charge below the exponential zone
        ({"v_exp_v": 47.0}, "v_exp_v"),  # the exponential zone below the nominal voltage
    ],
)
def test_datasheet_points_out_of_order_are_rejected(override, name):
    with pytest.raises(ParameterError) as err:
        Battery(BatteryDatasheet.default(**override))
    assert err.value.name == name


def test_a_peak_current_equal_to_the_continuous_limit_is_a_valid_datasheet():
    Battery(BatteryDatasheet.default(i_discharge_peak_a=80.0))


@pytest.mark.parametrize("soc", [-0.1, 1.5])
def test_an_initial_state_outside_zero_to_one_is_refused(soc):
    with pytest.raises(ParameterError):
        Battery(BatteryDatasheet.default()).initial_state(soc)


def test_the_printed_equations_swap_the_branches_and_drop_the_resistance():
    """battery.printed_equations = 1: the thesis's A.12/A.13 as printed, computed here from the
    constants: discharging K*Q/(it+0.1Q)*i*, charging K*Q/(Q-it)*i*, no -R*i, no ohmic loss."""
    import math

    from components.battery import Battery, BatteryDatasheet

    block = Battery()
    printed = Battery(BatteryDatasheet.default(printed_equations=1))
    c, q = printed.constants, printed.constants.q_max_ah
    for it, i_star, i in ((5.0, 30.0, 40.0), (20.0, -15.0, -18.0)):
        common = c.e0_v - c.k_ohm * q / (q - it) * it + c.a_v * math.exp(-c.b_per_ah * it)
        branch = q / (it + 0.1 * q) if i_star >= 0 else q / (q - it)
        assert printed.voltage(it, i_star, i) == pytest.approx(common - c.k_ohm * branch * i_star, rel=1e-12)
        block_branch = q / (q - it) if i_star >= 0 else q / (it + 0.1 * q)
        expected = common - c.k_ohm * block_branch * i_star - block.datasheet.r_internal_ohm * i
        assert block.voltage(it, i_star, i) == pytest.approx(expected, rel=1e-12)
    state = printed.initial_state()
    assert printed.outputs(state, 40.0).p_ohmic_w == 0.0 and block.outputs(block.initial_state(), 40.0).p_ohmic_w > 0
    with pytest.raises(ParameterError, match="printed_equations"):
        Battery(BatteryDatasheet.default(printed_equations=2))
