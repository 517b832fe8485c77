"""Road load of the vehicle presets on the drive cycles."""

from importlib import resources

import numpy as np
import pytest

from components.drive_cycle import DriveCycle, load_cycle
from components.parameters import ParameterError
from components.vehicle import LoadProfile, Vehicle, interval_power_w, load_vehicle


@pytest.fixture(scope="module")
def udds_load():
    return LoadProfile(load_cycle("udds"), load_vehicle("thesis"))


def test_thesis_preset_peaks_at_10_94_kw_at_195_s(udds_load):
    summary = udds_load.summary()
    assert round(summary.peak_power_w / 1e3, 2) == 10.94
    assert summary.peak_time_s == 195.0


def test_thesis_preset_average_is_about_1_kw_not_7(udds_load):
    summary = udds_load.summary()
    assert 1.0e3 < summary.mean_power_w < 1.4e3
    assert summary.mean_positive_power_w > summary.mean_power_w


def test_advisor_car_is_the_thesis_car_unscaled():
    cycle = load_cycle("udds")
    thesis = interval_power_w(cycle, load_vehicle("thesis"))
    advisor = np.asarray(interval_power_w(cycle, load_vehicle("advisor_fc_car")))
    assert np.allclose(thesis, 0.322 * advisor)


def test_road_load_by_hand():
    vehicle = Vehicle(
        mass_kg=1000,
        drag_coefficient=0.3,
        frontal_area_m2=2.0,
        rolling_resistance=0.01,
        rotating_mass_factor=1.0,
        drivetrain_efficiency=0.9,
        regen_fraction=0.5,
        aux_power_w=100.0,
        power_scale=1.0,
        air_density_kg_per_m3=1.2,
        gravity_mps2=9.81,
    )
    cycle = DriveCycle("hand", np.array([0.0, 1.0, 2.0]), np.array([10.0, 12.0, 10.0]))
    p = interval_power_w(cycle, vehicle)
    wheel_up = (1000 * 2.0 + 1000 * 9.81 * 0.01) * 11.0 + 0.5 * 1.2 * 0.3 * 2.0 * 11.0**3
    wheel_down = (1000 * -2.0 + 1000 * 9.81 * 0.01) * 11.0 + 0.5 * 1.2 * 0.3 * 2.0 * 11.0**3
    assert p[0] == pytest.approx(wheel_up / 0.9 + 100.0)
    assert p[1] == pytest.approx(wheel_down * 0.9 * 0.5 + 100.0)


def test_mean_power_is_exact_for_any_window(udds_load):
    total = udds_load.energy_j(1369.0)
    for h in (0.01, 0.3, 0.7, 1.0, 3.3):
        t = np.arange(0.0, 1369.0, h)
        energy = sum(udds_load.mean_power_w(a, min(a + h, 1369.0)) * (min(a + h, 1369.0) - a) for a in t)
        assert energy == pytest.approx(total, rel=1e-9)


def test_after_the_end_the_car_stands_or_repeats():
    cycle, vehicle = load_cycle("udds"), load_vehicle("thesis")
    stop = LoadProfile(cycle, vehicle, "stop")
    assert stop.speed_mps(1500.0) == 0.0 and stop.power_at_w(1500.0) == 0.0 and stop.finished(1369.0)
    repeat = LoadProfile(cycle, vehicle, "repeat")
    assert repeat.power_at_w(1369.0 + 194.5) == pytest.approx(repeat.power_at_w(194.5))
    assert repeat.energy_j(2 * 1369.0) == pytest.approx(2 * repeat.energy_j(1369.0))


def test_user_vehicle_file(tmp_path):
    preset = resources.files("components.data").joinpath("vehicle_thesis.toml").read_text()
    path = tmp_path / "car.toml"
    path.write_text(preset.replace("value = 1318.0", "value = 900.0"))
    assert load_vehicle(path).mass_kg == 900.0
    (tmp_path / "broken.toml").write_text("mass = ")
    with pytest.raises(ParameterError, match="not a vehicle file"):
        load_vehicle(tmp_path / "broken.toml")


def test_unknown_vehicle_is_rejected():
    with pytest.raises(ParameterError, match="neither a preset"):
        load_vehicle("no_such_car")


def test_impossible_vehicle_is_rejected():
    with pytest.raises(ParameterError, match="drivetrain_efficiency"):
        Vehicle(
            mass_kg=1000,
            drag_coefficient=0.3,
            frontal_area_m2=2.0,
            rolling_resistance=0.01,
            rotating_mass_factor=1.0,
            drivetrain_efficiency=1.5,
            regen_fraction=0.5,
            aux_power_w=0.0,
            power_scale=1.0,
            air_density_kg_per_m3=1.2,
            gravity_mps2=9.81,
        )
    with pytest.raises(ParameterError, match="after_end"):
        LoadProfile(load_cycle("udds"), load_vehicle("thesis"), "loop")
