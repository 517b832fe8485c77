"""DriveCycle.fmu alone: energy independent of the step, feedthrough, bad input."""

import numpy as np
import pytest
from fmpy import simulate_fmu

from components.drive_cycle import load_cycle
from components.vehicle import LoadProfile, load_vehicle
from orchestrator.masters.fmu_instance import FmuError, FmuInstance


def _load_energy_j(fmu_dir, step_s, stop_s=1369.0, params=None):
    """Energy the FMU's load power delivers when held over each communication step."""
    with FmuInstance(fmu_dir / "DriveCycle.fmu", "drive_cycle") as fmu:
        fmu.initialize(params or {})
        vr = [fmu.vr("p_load_w")]
        energy, t = 0.0, 0.0
        for k in range(round(stop_s / step_s)):
            t = k * step_s
            energy += fmu.slave.getReal(vr)[0] * step_s
            fmu.do_step(t, step_s)
    return energy


def test_load_energy_does_not_depend_on_the_communication_step(fmu_dir):
    fine, coarse = _load_energy_j(fmu_dir, 0.01), _load_energy_j(fmu_dir, 0.1)
    expected = LoadProfile(load_cycle("udds"), load_vehicle("thesis")).energy_j(1369.0)
    assert coarse == pytest.approx(fine, rel=1e-3)
    assert fine == pytest.approx(expected, rel=1e-6)


def test_drive_cycle_alone_under_fmpy(fmu_dir):
    result = simulate_fmu(
        str(fmu_dir / "DriveCycle.fmu"),
        stop_time=300.0,
        step_size=0.1,
        output_interval=0.1,
        output=["p_load_w", "i_load_a", "speed_mps"],
    )
    k = np.argmax(result["p_load_w"])
    assert result["p_load_w"][k] == pytest.approx(10943.0, rel=1e-3)
    assert 194.0 <= result["time"][k] <= 195.0
    assert np.allclose(result["i_load_a"], result["p_load_w"] / 300.0)
    udds = load_cycle("udds")
    assert np.allclose(result["speed_mps"], np.interp(result["time"], udds.time_s, udds.speed_mps))


def test_load_current_follows_the_bus_voltage_without_a_step(fmu_dir):
    with FmuInstance(fmu_dir / "DriveCycle.fmu", "drive_cycle") as fmu:
        fmu.initialize()
        for k in range(1960):
            fmu.do_step(k * 0.1, 0.1)
        p = fmu.get("p_load_w")
        fmu.set_values({"v_bus_v": 250.0})
        assert fmu.get("i_load_a") == pytest.approx(p / 250.0)


def test_ftp_and_a_cycle_file_by_parameter(fmu_dir, shared_dir):
    ftp = _load_energy_j(fmu_dir, 1.0, 2477.0, {"cycle": "ftp"})
    expected = LoadProfile(load_cycle("ftp"), load_vehicle("thesis")).energy_j(2477.0)
    assert ftp == pytest.approx(expected, rel=1e-9)
    occ_path = str(shared_dir / "cycles" / "CYC_OCC.mat")
    occ = _load_energy_j(fmu_dir, 1.0, 1909.0, {"cycle": occ_path})
    assert occ == pytest.approx(LoadProfile(load_cycle(occ_path), load_vehicle("thesis")).energy_j(1909.0), rel=1e-9)


def test_after_the_end_the_vehicle_stands(fmu_dir):
    with FmuInstance(fmu_dir / "DriveCycle.fmu", "drive_cycle") as fmu:
        fmu.initialize({"cycle": "udds"})
        for k in range(1400):
            fmu.do_step(float(k), 1.0)
        assert fmu.get("cycle_finished") and fmu.get("speed_mps") == 0.0
        assert fmu.get("p_load_w") == 0.0


@pytest.mark.parametrize(
    "params, message",
    [
        ({"cycle": "nedc"}, "known cycles are udds, ftp, occ"),
        ({"cycle": "/no/such/cycle.csv"}, "does not exist"),
        ({"after_end": "loop"}, "parameter 'after_end'"),
        ({"mass_kg": -5.0}, "parameter 'mass_kg'"),
    ],
)
def test_bad_parameters_fail_initialisation_clearly(fmu_dir, params, message):
    with FmuInstance(fmu_dir / "DriveCycle.fmu", "drive_cycle") as fmu:
        with pytest.raises(FmuError, match=message):
            fmu.initialize(params)


def test_a_non_finite_bus_voltage_is_an_error(fmu_dir):
    with FmuInstance(fmu_dir / "DriveCycle.fmu", "drive_cycle") as fmu:
        fmu.initialize()
        fmu.set_values({"v_bus_v": float("nan")})
        with pytest.raises(FmuError, match="v_bus_v"):
            fmu.do_step(0.0, 0.1)


@pytest.mark.parametrize("v_bus", [0.0, -10.0])
def test_a_bus_that_is_not_up_draws_no_load_current_with_one_warning(fmu_dir, v_bus):
    """fmpy's simulate_ssp and a Simulink Unit Delay start inputs at 0: not fatal."""
    with FmuInstance(fmu_dir / "DriveCycle.fmu", "drive_cycle") as fmu:
        fmu.initialize({"cycle": "udds"}, {"v_bus_v": v_bus})
        for k in range(300):  # into the first acceleration
            fmu.do_step(0.1 * k, 0.1)
        p, i = fmu.get_real(["p_load_w", "i_load_a"])
        assert p > 0 and i == 0.0
        fmu.set_values({"v_bus_v": 300.0})
        assert fmu.get_real(["i_load_a"])[0] == pytest.approx(p / 300.0)
    warnings = [m for m in fmu.log if m.status == "WARNING"]
    assert len(warnings) == 1 and "the bus is not up" in warnings[0].message
