"""The cross-check references against values computed here by hand, independently of the physics
code: charge and resistive loss from the currents, the stack's datasheet point and Faraday's law,
the UC's ESR loss and energy balance, the EMS's first-order load filter in closed form, the
converters' loss and power balance, the road-load equation on the shipped UDDS. Datasheet values
are read from the TOML files themselves."""

import csv
import math
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from orchestrator.exchange.cross_check import write_cross_check

DATA = Path(__file__).resolve().parents[2] / "src" / "components" / "data"
FARADAY_C_PER_MOL = 96485.33212
M_H2_G_PER_MOL = 2.01588


def _values(filename: str) -> dict:
    raw = tomllib.loads((DATA / filename).read_text())
    return {name: entry["value"] for name, entry in raw["parameters"].items()}


@pytest.fixture(scope="module")
def references(fmu_dir, tmp_path_factory):
    folders = write_cross_check(fmu_dir, tmp_path_factory.mktemp("cross_check"), "0.1.0")
    return {f.name: pd.read_csv(f / f"{f.name}_ref.csv").set_index("time") for f in folders}


def test_battery_charge_and_resistive_loss(references):
    """40 A for 600 s, then -20 A for 300 s: the extracted charge moves by the currents' integral."""
    b, ds = references["Battery"], _values("battery_valence_u1_12xp.toml")
    assert b.loc[600.0, "it_ah"] - b.loc[0.0, "it_ah"] == pytest.approx(40 * 600 / 3600, rel=1e-9)
    assert b.loc[900.0, "it_ah"] - b.loc[600.0, "it_ah"] == pytest.approx(-20 * 300 / 3600, rel=1e-9)
    assert b.loc[600.0, "p_ohmic_w"] == pytest.approx(ds["r_internal_ohm"] * 40**2, rel=1e-9)
    assert b.loc[900.0, "p_ohmic_w"] == pytest.approx(ds["r_internal_ohm"] * 20**2, rel=1e-9)
    assert b.loc[0.0, "soc"] == pytest.approx(ds["soc_init"])
    # SOC = 1 - it / Q_max: the same Q_max at every time
    q_max = b["it_ah"] / (1 - b["soc"])
    assert q_max.max() - q_max.min() < 1e-9 * q_max.mean()


def test_stack_at_its_datasheet_point_and_faradays_law(references):
    """At 250 A the stack is at its nominal point (41.15 V, 50 %); the hydrogen consumed is
    n_cells * charge / 2F, the charge of a 0 -> 250 A ramp over 20 s and 10 s held."""
    f, ds = references["FuelCell"], _values("fuel_cell_hypm_hd12.toml")
    end = f.iloc[-1]
    assert end["v_fc_v"] == pytest.approx(ds["v_nom_v"], abs=1e-3)
    assert end["p_fc_w"] == pytest.approx(ds["i_nom_a"] * ds["v_nom_v"], rel=1e-4)
    assert end["efficiency"] == pytest.approx(ds["efficiency_nom"], abs=1e-3)
    assert f.iloc[0]["e_oc_v"] == pytest.approx(ds["v_0a_v"])
    charge_c = 0.5 * 20 * 250 + 10 * 250
    h2_g = ds["n_cells"] * charge_c / (2 * FARADAY_C_PER_MOL) * M_H2_G_PER_MOL
    assert end["h2_consumed_g"] == pytest.approx(h2_g, rel=2e-3)  # the ramp sampled every 10 ms
    stoich_lpm = ds["n_cells"] * 250 / (2 * FARADAY_C_PER_MOL) * 60 * 22.414  # standard litres (0 °C, 1 atm)
    assert end["h2_stoich_lpm"] == pytest.approx(stoich_lpm, rel=1e-4)


def test_ultracapacitor_esr_and_energy_balance(references):
    """40 A for 10 s: terminal voltage is v_oc - ESR*i, the loss ESR*i^2*t, and what left the
    store is what reached the terminals plus the loss."""
    u, ds = references["Ultracapacitor"], _values("ultracapacitor_bcap1200.toml")
    assert u.loc[0.0, "v_oc_v"] == pytest.approx(ds["v_init_v"])
    for t in (0.0, 5.0, 10.0):
        assert u.loc[t, "v_bus_v"] == pytest.approx(u.loc[t, "v_oc_v"] - ds["esr_ohm"] * 40, rel=1e-12)
    assert u.loc[10.0, "e_loss_j"] == pytest.approx(ds["esr_ohm"] * 40**2 * 10, rel=1e-9)
    released = u.loc[0.0, "e_stored_j"] - u.loc[10.0, "e_stored_j"]
    assert released == pytest.approx(u.loc[10.0, "e_terminal_j"] + u.loc[10.0, "e_loss_j"], rel=1e-6)
    # 400 C out of about 10 F: some 40 V (the Stern model's capacitance varies with the voltage)
    assert 35.0 < u.loc[0.0, "v_oc_v"] - u.loc[10.0, "v_oc_v"] < 45.0


def test_ems_load_filter_in_closed_form(references):
    """A 2.5 kW step at 10 s through the first-order filter: 2500 (1 - exp(-(t - 10) / tau))."""
    e, ds = references["EMS"], _values("ems.toml")
    tau = ds["load_filter_time_constant_s"]
    for t in (35.0, 60.0, 100.0):
        assert e.loc[t, "p_load_filtered_w"] == pytest.approx(2500 * -math.expm1(-(t - 10) / tau), rel=1e-6)
    assert e.loc[5.0, "p_load_filtered_w"] == 0.0


def test_converters_at_their_limits_and_their_power_balance(references):
    """The bus sags below both references: each loop sits at its current limit (FC 40 A, battery
    80 A) and the bus side gets the input power less the (1 - efficiency) loss."""
    c, ds = references["Converters"], _values("converters.toml")
    end = c.iloc[-1]
    eta = ds["efficiency"]
    assert end["i_fc_a"] == pytest.approx(40.0, rel=1e-6) and end["i_bat_a"] == pytest.approx(80.0, rel=1e-6)
    assert end["p_fc_loss_w"] == pytest.approx((1 - eta) * 45.0 * 40.0, rel=1e-6)
    assert end["p_bat_loss_w"] == pytest.approx((1 - eta) * 50.0 * 80.0, rel=1e-6)
    assert end["i_fc_bus_a"] == pytest.approx(eta * 45.0 * 40.0 / 296.0, rel=1e-6)
    assert end["i_bat_bus_a"] == pytest.approx(eta * 50.0 * 80.0 / 296.0, rel=1e-6)


def test_drive_cycle_road_load_on_udds(references):
    """The load power from the road-load equation on the shipped UDDS (1 Hz), with the thesis car."""
    d, car = references["DriveCycle"], _values("vehicle_thesis.toml")
    with (Path(__file__).resolve().parents[2] / "cycles" / "udds.csv").open() as handle:
        rows = [r for r in csv.DictReader(line for line in handle if not line.startswith("#"))]
    t = np.array([float(r["time_s"]) for r in rows])
    speed_column = next(k for k in rows[0] if k.startswith("speed"))
    scale = {"speed_mps": 1.0, "speed_kmh": 1 / 3.6, "speed_mph": 0.44704}[speed_column]
    v = np.array([float(r[speed_column]) for r in rows]) * scale
    checked = 0
    for k in range(59):
        mean_v, accel = 0.5 * (v[k] + v[k + 1]), (v[k + 1] - v[k]) / (t[k + 1] - t[k])
        force = (
            car["rotating_mass_factor"] * car["mass_kg"] * accel
            + car["mass_kg"] * car["gravity_mps2"] * car["rolling_resistance"]
            + 0.5 * car["air_density_kg_per_m3"] * car["drag_coefficient"] * car["frontal_area_m2"] * mean_v**2
        )
        wheel = force * mean_v
        bus = (
            wheel / car["drivetrain_efficiency"]
            if wheel > 0
            else wheel * car["drivetrain_efficiency"] * car["regen_fraction"]
        )
        expected = car["power_scale"] * (bus + car["aux_power_w"])
        sample = t[k] + 0.5  # the record at mid-interval: its coming 0.1 s step lies inside the interval
        assert d.loc[sample, "p_load_w"] == pytest.approx(expected, rel=1e-9, abs=1e-9), sample
        assert d.loc[sample, "i_load_a"] == pytest.approx(expected / 300.0, rel=1e-9, abs=1e-9)
        checked += expected != 0
    assert checked > 20
    assert d.loc[30.0, "speed_mps"] == pytest.approx(v[30])


def test_storage_converter_pi_current_from_the_voltage_error(references):
    """Bus-voltage mode, the storage 2.5 V below its 47.5 V reference: the bus reference is 1.25 V
    below the bus, so the charge current is kp e + ki e t = 20 x -1.25 + 200 x -1.25 x t; back at
    the reference after 1 s, only the integral of that second stays (200 x -1.25 x 1 = -250 A).
    Charging, the bus gives the storage's power and the converter's loss (to 0.1 %)."""
    s = references["StorageConverter"]
    for t in (0.5, 0.9, 1.0):
        assert s.loc[t, "i_store_a"] == pytest.approx(20 * -1.25 + 200 * -1.25 * t, rel=1e-9)
    assert s.loc[1.5, "i_store_a"] == pytest.approx(-250.0, rel=1e-9)
    for t in (0.5, 1.5):
        v_store = 45.0 if t < 1.0 else 47.5
        into_storage_w, from_bus_w = -s.loc[t, "i_store_a"] * v_store, -s.loc[t, "i_bus_a"] * 300.0
        assert from_bus_w - into_storage_w == pytest.approx(s.loc[t, "p_loss_w"], rel=1e-3)
