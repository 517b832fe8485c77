"""Bad input: an FMI error status with a message that names the culprit; the host survives."""

import math

import pytest

from orchestrator.masters.fmu_instance import FmuError, FmuInstance

# pythonfmu 0.7 reports an exception raised in the model as fmi2Fatal; both mean "failed".
FAILED = {"ERROR", "FATAL"}


@pytest.mark.parametrize(
    "name, params, culprit",
    [
        ("FuelCell", {"n_cells": 0}, "n_cells"),
        ("FuelCell", {"v_nom_v": 60.0}, "v_nom_v"),
        ("FuelCell", {"v_at_i_max_v": 20.0}, "v_at_i_max_v"),
        ("Battery", {"soc_init": 1.5}, "soc_init"),
        ("Battery", {"q_nom_ah": 39.99, "v_nom_v": 52.29}, "q_rated_ah"),
        ("Ultracapacitor", {"c_rated_f": -10.0}, "c_rated_f"),
        ("Ultracapacitor", {"n_series": 0}, "n_series"),
    ],
)
def test_impossible_parameter_fails_initialisation_naming_it(fmu_dir, name, params, culprit):
    with FmuInstance(fmu_dir / f"{name}.fmu", "bad") as fmu:
        with pytest.raises(FmuError) as err:
            fmu.initialize(params)
    assert err.value.status in FAILED
    assert err.value.call == "fmi2ExitInitializationMode"
    assert f"parameter '{culprit}'" in str(err.value)


@pytest.mark.parametrize(
    "name, input_name",
    [("FuelCell", "i_fc_a"), ("Battery", "i_bat_a"), ("Ultracapacitor", "i_load_a"), ("Ultracapacitor", "i_bat_bus_a")],
)
@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_input_fails_the_step_naming_it(fmu_dir, name, input_name, value):
    with FmuInstance(fmu_dir / f"{name}.fmu", "bad_input") as fmu:
        fmu.initialize()
        fmu.do_step(0.0, 0.1)
        fmu.set_values({input_name: value})
        with pytest.raises(FmuError) as err:
            fmu.do_step(0.1, 0.1)
    assert err.value.status in FAILED and err.value.time_s == pytest.approx(0.1)
    assert f"input '{input_name}'" in str(err.value)


def test_negative_fuel_cell_current_is_clamped_and_logged(fmu_dir):
    with FmuInstance(fmu_dir / "FuelCell.fmu", "fuel_cell") as fmu:
        fmu.initialize()
        fmu.set_values({"i_fc_a": -12.0})
        fmu.do_step(0.0, 0.1)
        fmu.do_step(0.1, 0.1)
        v, p, h2 = fmu.get_real(["v_fc_v", "p_fc_w", "h2_used_g"])
        warnings = [m for m in fmu.log if m.status == "WARNING"]
    assert v == pytest.approx(52.5) and p == 0.0 and h2 == 0.0
    assert len(warnings) == 1 and "clamped to 0" in warnings[0].message


def test_host_keeps_working_after_failures(fmu_dir):
    with FmuInstance(fmu_dir / "Battery.fmu", "bad") as fmu, pytest.raises(FmuError):
        fmu.initialize({"soc_init": -1.0})
    with FmuInstance(fmu_dir / "Battery.fmu", "good") as fmu:
        fmu.initialize({"soc_init": 0.5})
        fmu.do_step(0.0, 1.0)
        assert fmu.get("soc") == pytest.approx(0.5)


def test_unknown_variable_is_named(fmu_dir):
    with FmuInstance(fmu_dir / "Battery.fmu", "battery") as fmu:
        with pytest.raises(KeyError, match="no variable 'capacity'"):
            fmu.set_values({"capacity": 3.0})


def test_a_full_battery_fmu_signals_its_limit_with_one_warning(fmu_dir):
    with FmuInstance(fmu_dir / "Battery.fmu", "battery") as fmu:
        fmu.initialize({"soc_init": 1.0}, {"i_bat_a": -15.0})
        for k in range(30):
            fmu.do_step(float(k), 1.0)
        assert fmu.get("limit_active") and fmu.get("soc") == pytest.approx(1.0)
        warnings = [m for m in fmu.log if m.status == "WARNING" and "full" in m.message]
    assert len(warnings) == 1 and "not stored" in warnings[0].message


@pytest.mark.parametrize(
    "name, inputs, culprit",
    [
        ("Battery", {"i_bat_a": -1e6}, "i_bat_a"),
        ("Battery", {"i_bat_a": 2500.0}, "i_bat_a"),
        ("Ultracapacitor", {"i_load_a": 1e6}, "i_load_a"),
        ("Ultracapacitor", {"i_fc_bus_a": -2e4}, "i_fc_bus_a"),
        # a state of charge in percent, or below empty: the EMS decides on a fraction
        ("EMS", {"soc_bat": 52.36}, "soc_bat"),
        ("EMS", {"soc_bat": -3.0}, "soc_bat"),
        ("EMS", {"soc_uc": 85.0}, "soc_uc"),
        # finite, but their sum overflows: the finiteness test by the sum must not call them infinite
        ("Ultracapacitor", {"i_load_a": 1e308, "i_fc_bus_a": 1e308}, "i_load_a"),
    ],
)
def test_an_input_the_model_cannot_take_fails_the_step_instead_of_leaving_physics(fmu_dir, name, inputs, culprit):
    """Finite but absurd: a battery at -1e6 A would show 39 kV, a UC at 1e6 A -70 kV in one step;
    the step fails naming the input, and no output has left its physical range."""
    with FmuInstance(fmu_dir / f"{name}.fmu", "extreme") as fmu:
        fmu.initialize()
        fmu.do_step(0.0, 0.1)
        fmu.set_values(inputs)
        with pytest.raises(FmuError) as err:
            fmu.do_step(0.1, 0.1)
    assert err.value.status in FAILED and f"input '{culprit}'" in str(err.value)
    assert "beyond what the model can take" in str(err.value)


def test_an_output_that_is_not_finite_is_an_error_naming_it(fmu_dir):
    """An ESR of 1e308 Ohm at 1 kA puts the terminal voltage at -inf: the FMU refuses to hand it
    on, naming the output, where a master would otherwise read -inf."""
    with FmuInstance(fmu_dir / "Ultracapacitor.fmu", "overflow") as fmu:
        with pytest.raises(FmuError) as err:
            fmu.initialize({"esr_ohm": 1e308}, {"i_load_a": 1000.0})
    assert "output 'v_bus_v' is -inf: the model left the range of finite numbers" in str(err.value)
