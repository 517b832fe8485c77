"""The vehicle as an SSP file: written, read back, run by our master and by libcosim, and the two
masters compared over the first 200 s of UDDS."""

import json
import os
import re
import subprocess
import sys
import xml.etree.ElementTree as ET
import zipfile
from pathlib import Path

import pandas as pd
import pytest

from orchestrator.exchange.ssp import SSD, SSV, SspError, read_ssp, write_ssp
from orchestrator.masters.compare import compare_masters
from orchestrator.masters.libcosim import LibcosimError, run_ssp_isolated
from orchestrator.masters.master import MasterOptions, run_system
from orchestrator.results.claims import MONITORED
from orchestrator.system import vehicle_system

REPO = Path(__file__).resolve().parents[2]
COMPARE_S = 200.0


@pytest.fixture(scope="module")
def vehicle_ssp(fmu_dir, tmp_path_factory):
    system = vehicle_system("udds", "flc", "wnn_pi")
    return write_ssp(system, fmu_dir, tmp_path_factory.mktemp("ssp") / "vehicle.ssp", 0.02, 1369.0)


def _cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "orchestrator", *args], cwd=REPO, capture_output=True, text=True, timeout=900
    )


def test_the_ssd_is_valid_ssp_1_0(vehicle_ssp):
    from lxml import etree as lxml

    schema_dir = Path(__import__("fmpy").__file__).parent / "ssp" / "schema"
    schema = lxml.XMLSchema(lxml.parse(str(schema_dir / "SystemStructureDescription.xsd")))
    with zipfile.ZipFile(vehicle_ssp) as archive:
        document = lxml.fromstring(archive.read("SystemStructure.ssd"))
        assert sorted(n for n in archive.namelist() if n.startswith("resources/")) == [
            f"resources/{n}.fmu" for n in ("Battery", "Converters", "DriveCycle", "EMS", "FuelCell", "Ultracapacitor")
        ] + ["resources/fchev.ssv"]
        parameters = lxml.fromstring(archive.read("resources/fchev.ssv"))
    assert schema.validate(document), schema.error_log
    ssv_schema = lxml.XMLSchema(lxml.parse(str(schema_dir / "SystemStructureParameterValues.xsd")))
    assert ssv_schema.validate(parameters), ssv_schema.error_log


def test_the_ssp_carries_every_parameter_with_units_and_the_run_selectors(vehicle_ssp):
    with zipfile.ZipFile(vehicle_ssp) as archive:
        root = ET.fromstring(archive.read("SystemStructure.ssd"))
    components = {c.get("name"): c for c in root.iter(f"{{{SSD}}}Component")}
    assert list(components) == ["ems", "converters", "fuel_cell", "battery", "ultracapacitor", "drive_cycle"]

    def value(instance, name):
        for p in components[instance].iter(f"{{{SSV}}}Parameter"):
            if p.get("name") == name:
                return next(iter(p))
        raise AssertionError(f"{instance}.{name} not bound")

    assert value("drive_cycle", "cycle").get("value") == "udds"
    assert value("ems", "strategy").get("value") == "flc"
    assert value("converters", "battery_control").get("value") == "wnn_pi"
    capacity = value("battery", "q_rated_ah")
    assert capacity.tag == f"{{{SSV}}}Real" and capacity.get("unit") == "A.h"
    assert float(capacity.get("value")) == pytest.approx(40.0)
    assert len(list(root.iter(f"{{{SSD}}}Connection"))) == 17
    assert "V" in {u.get("name") for u in root.iter("{http://ssp-standard.org/SSP1/SystemStructureCommon}Unit")}


def test_reading_the_ssp_back_gives_the_same_system(vehicle_ssp):
    original = vehicle_system("udds", "flc", "wnn_pi")
    system, experiment = read_ssp(vehicle_ssp)
    assert experiment.step_s == 0.02 and experiment.stop_time_s == 1369.0
    assert [c.name for c in system.components] == [c.name for c in original.components]

    def multiples(s):
        return {c.name: c.multiple_at(experiment.step_s) for c in s.components}

    assert multiples(system) == multiples(original)
    # a step hint is the instance's own period: any base step keeps the EMS at 0.1 s
    for step in (0.01, 0.02, 0.05, 0.1):
        assert system.component("ems").multiple_at(step) * step == pytest.approx(0.1)
    assert system.component("ems").multiple_at(0.2) == 1
    with pytest.raises(ValueError, match="not a whole number of 0.03 s steps"):
        system.component("ems").multiple_at(0.03)
    assert system.connections == original.connections
    assert system.algebraic_loop == original.algebraic_loop
    for c in original.components:
        read = system.component(c.name).parameters
        assert {k: read[k] for k in c.parameters} == c.parameters


def test_our_master_runs_the_ssp_as_it_runs_the_system(fmu_dir, vehicle_ssp):
    options = MasterOptions(step_s=0.02, stop_time_s=20.0, monitor=MONITORED)
    direct = run_system(vehicle_system("udds", "flc", "wnn_pi"), fmu_dir, options).steps
    system, _ = read_ssp(vehicle_ssp)
    from_ssp = run_system(system, fmu_dir, options).steps
    pd.testing.assert_frame_equal(direct, from_ssp)


def test_export_and_run_commands(fmu_dir, tmp_path):
    ssp = tmp_path / "rule.ssp"
    proc = _cli(
        "export-ssp",
        "--ems",
        "rule",
        "--battery-control",
        "pi",
        "--stop-time",
        "30",
        "--set",
        "battery.soc_init=0.75",
        "--fmu-dir",
        str(fmu_dir),
        "--out",
        str(ssp),
    )
    assert proc.returncode == 0, proc.stderr
    system, experiment = read_ssp(ssp)
    assert system.component("ems").parameters["strategy"] == "rule"
    assert system.component("battery").parameters["soc_init"] == 0.75
    assert experiment.stop_time_s == 30.0
    out = tmp_path / "run"
    proc = _cli("run", "--ssp", str(ssp), "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["config"]["ems"] == "rule" and summary["config"]["battery_control"] == "pi"
    assert summary["simulated_time_s"] == pytest.approx(30.0)
    steps = pd.read_parquet(out / "steps.parquet")
    assert steps["battery.soc"].iloc[0] == pytest.approx(0.75, abs=1e-4)


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda ssd: ssd.replace('startConnector="v_bus_v"', 'startConnector="v_bus"', 1), "v_bus"),
        (lambda ssd: ssd.replace('source="resources/EMS.fmu"', 'source="resources/Nothing.fmu"'), "Nothing.fmu"),
        (lambda ssd: ssd.replace('<osp:StepSizeHint value="0.1"', '<osp:StepSizeHint value="0.03"'), "not a multiple"),
    ],
)
def test_a_broken_ssp_is_a_named_error(vehicle_ssp, tmp_path, change, message):
    broken = tmp_path / "broken.ssp"
    with zipfile.ZipFile(vehicle_ssp) as source, zipfile.ZipFile(broken, "w") as target:
        for item in source.infolist():
            data = source.read(item)
            if item.filename == "SystemStructure.ssd":
                data = change(data.decode()).encode()
            target.writestr(item, data)
    with pytest.raises(SspError, match=message):
        read_ssp(broken)


def test_not_an_ssp_is_a_named_error(tmp_path):
    path = tmp_path / "x.ssp"
    path.write_text("not a zip")
    with pytest.raises(SspError, match="not an SSP archive"):
        read_ssp(path)
    with pytest.raises(SspError, match="not found"):
        read_ssp(tmp_path / "missing.ssp")


@pytest.fixture(scope="module")
def comparisons(vehicle_ssp, tmp_path_factory):
    out = tmp_path_factory.mktemp("compare")
    return {
        "libcosim_scheme": compare_masters(vehicle_ssp, out / "jacobi", COMPARE_S, "jacobi", 0),
        "default": compare_masters(vehicle_ssp, out / "gauss_seidel", COMPARE_S, others=("libcosim",)),
    }


@pytest.mark.slow
def test_libcosim_and_our_master_with_its_scheme_agree_to_rounding(comparisons):
    """Same FMUs, same SSP, same scheme (Jacobi, loop closed with a one-step delay, multi-rate
    outputs handed on at the end of the longer step): the two masters must give the same numbers."""
    result = comparisons["libcosim_scheme"]
    libcosim = result["against"]["libcosim"]
    assert libcosim["steps_compared"] == round(COMPARE_S / 0.02)
    signals = libcosim["signals"]
    assert signals["ultracapacitor.v_bus_v"]["max_abs"] < 1e-6
    assert signals["battery.soc"]["max_abs"] < 1e-9
    assert signals["fuel_cell.h2_used_g"]["max_abs"] < 1e-6
    assert abs(libcosim["h2_used_g"]["relative"]) < 1e-9
    assert result["ours"]["claims_hold"] and libcosim["claims_hold"]


@pytest.mark.slow
def test_ecos_joins_the_comparison_and_differs_by_its_scheme_only(comparisons):
    """At 20 ms the EMS steps every 0.1 s in the SSP; ecos ignores the step-size hint and steps it
    at 20 ms, and it records feedthrough outputs after transferring the next inputs. So its
    states differ from ours by the EMS's rate only (a small amount of SOC and hydrogen) and the
    bus voltage by one transfer; every claim holds."""
    ecos = comparisons["libcosim_scheme"]["against"]["ecos"]
    assert ecos["steps_compared"] == round(COMPARE_S / 0.02)
    assert ecos["signals"]["battery.soc"]["max_abs"] < 1e-4
    assert abs(ecos["h2_used_g"]["relative"]) < 1e-2
    assert ecos["signals"]["ultracapacitor.v_bus_v"]["rms"] < 0.5
    assert ecos["claims_hold"]


def test_ecos_and_libcosim_agree_to_rounding_on_states_without_multi_rate(fmu_dir, tmp_path):
    """With a base step of 0.1 s the EMS steps every step in all masters: ecos's and libcosim's
    schemes are then the same, and their states agree to rounding; only the feedthrough outputs
    differ by the moment ecos reads them."""
    from orchestrator.masters.ecos import run_ssp_isolated as run_ecos

    ssp = write_ssp(vehicle_system(), fmu_dir, tmp_path / "coarse.ssp", 0.1, 60.0)
    ecos, libcosim = run_ecos(ssp, 60.0, MONITORED), run_ssp_isolated(ssp, 60.0, MONITORED)
    for column in (
        "battery.soc",
        "ultracapacitor.soc",
        "fuel_cell.h2_used_g",
        "converters.i_bat_a",
        "converters.i_fc_a",
    ):
        difference = (ecos.steps[column] - libcosim.steps[column]).abs().max()
        assert difference < 1e-8, f"{column}: {difference}"


def test_ecos_applies_every_components_parameters(fmu_dir, tmp_path):
    from orchestrator.masters.ecos import run_ssp_isolated as run_ecos

    system = vehicle_system(ems="rule", overrides={"battery.soc_init": 0.55, "ultracapacitor.v_init_v": 290.0})
    ssp = write_ssp(system, fmu_dir, tmp_path / "set.ssp", 0.1, 1.0)
    steps = run_ecos(ssp, 1.0, ["battery.soc", "ultracapacitor.v_oc_v", "ems.p_fc_ref_w"]).steps
    assert steps["battery.soc"].iloc[0] == pytest.approx(0.55, abs=1e-3)
    assert steps["ultracapacitor.v_oc_v"].iloc[0] == pytest.approx(290.0, abs=1.0)
    assert steps["ems.p_fc_ref_w"].iloc[-1] > 1000.0  # rule's thermostat is on below its SOC threshold


def test_fmpy_applies_the_parameters_from_the_system_parameter_file(fmu_dir, tmp_path):
    """fmpy 0.3's simulate_ssp ignores inline bindings and takes one parameter set with full
    names; it cannot set String variables ("Unsupported type: String"), so the selectors are left
    to the FMUs' defaults there and every other parameter is applied."""
    from fmpy.ssp.simulation import simulate_ssp
    from fmpy.ssp.ssd import read_ssv

    system = vehicle_system(overrides={"battery.soc_init": 0.55})
    ssp = write_ssp(system, fmu_dir, tmp_path / "fmpy.ssp", 0.1, 2.0)
    parameters = read_ssv(str(ssp), "resources/fchev.ssv")
    assert len(parameters.parameters) > 150  # every parameter of the six FMUs
    parameters.parameters = [p for p in parameters.parameters if p.type != "String"]
    result = simulate_ssp(str(ssp), stop_time=2.0, step_size=0.1, parameter_set=parameters)
    assert result["battery.soc"][-1] == pytest.approx(0.55, abs=1e-3)


@pytest.mark.slow
def test_libcosim_and_our_default_master_agree_within_the_scheme_error(comparisons):
    """Our default Gauss-Seidel step with one bus exchange against libcosim's Jacobi step: the
    difference is the coupling scheme's, the size of our master's own error against the exact bus
    (about 1.3 V at the sharpest load steps, 0.05 V RMS)."""
    result = comparisons["default"]
    libcosim = result["against"]["libcosim"]
    signals = libcosim["signals"]
    assert signals["ultracapacitor.v_bus_v"]["max_abs"] < 2.0
    assert signals["ultracapacitor.v_bus_v"]["rms"] < 0.1
    assert signals["battery.soc"]["max_abs"] < 1e-4
    assert abs(libcosim["h2_used_g"]["relative"]) < 1e-3
    assert libcosim["h2_used_g"]["theirs"] > 2.0  # the fuel cell did work in these 200 s (2.7 g)
    assert result["ours"]["claims_hold"] and libcosim["claims_hold"]


def test_an_fmu_failing_under_libcosim_is_reported_with_the_steps_done(fmu_dir, tmp_path):
    cycle = tmp_path / "short.csv"
    cycle.write_text("time_s,speed_mps\n0,0\n5,3\n10,0\n")
    system = vehicle_system(str(cycle), overrides={"drive_cycle.after_end": "error"})
    ssp = write_ssp(system, fmu_dir, tmp_path / "short.ssp", 0.02, 20.0)
    with pytest.raises(LibcosimError) as err:
        run_ssp_isolated(ssp, 20.0, MONITORED)
    assert "ended at 10 s" in str(err.value)
    assert 9.9 < err.value.steps["time"].iloc[-1] <= 10.0


def test_a_bad_selector_under_libcosim_names_the_parameter(fmu_dir, tmp_path):
    ssp = write_ssp(vehicle_system(overrides={"ems.strategy": "bogus"}), fmu_dir, tmp_path / "bad.ssp", 0.02, 5.0)
    out = tmp_path / "libcosim"
    proc = _cli("libcosim", "--ssp", str(ssp), "--out", str(out))
    assert proc.returncode == 1
    assert "unknown strategy 'bogus'" in proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"] is False and "strategy" in summary["error"]


def test_parameters_may_come_from_an_ssv_file(vehicle_ssp, tmp_path):
    """SSP allows a binding to name a parameter file instead of holding the values inline."""
    moved = tmp_path / "ssv.ssp"
    with zipfile.ZipFile(vehicle_ssp) as source, zipfile.ZipFile(moved, "w") as target:
        root = ET.fromstring(source.read("SystemStructure.ssd"))
        ems = next(c for c in root.iter(f"{{{SSD}}}Component") if c.get("name") == "ems")
        binding = ems.find(f"{{{SSD}}}ParameterBindings/{{{SSD}}}ParameterBinding")
        values = binding.find(f"{{{SSD}}}ParameterValues")
        parameter_set = values.find(f"{{{SSV}}}ParameterSet")
        parameter_set.find(f".//{{{SSV}}}Parameter[@name='strategy']/{{{SSV}}}String").set("value", "rule")
        binding.remove(values)
        binding.set("source", "resources/ems.ssv")
        target.writestr("resources/ems.ssv", ET.tostring(parameter_set, xml_declaration=True, encoding="UTF-8"))
        target.writestr("SystemStructure.ssd", ET.tostring(root, xml_declaration=True, encoding="UTF-8"))
        for item in source.infolist():
            if item.filename != "SystemStructure.ssd":
                target.writestr(item, source.read(item))
    system, _ = read_ssp(moved)
    assert system.component("ems").parameters["strategy"] == "rule"
    assert system.component("ems").parameters["soc_min"] == pytest.approx(0.6)


def test_compare_masters_command(vehicle_ssp, tmp_path):
    proc = _cli(
        "compare-masters",
        "--ssp",
        str(vehicle_ssp),
        "--stop-time",
        "4",
        "--algorithm",
        "jacobi",
        "--algebraic-iterations",
        "0",
        "--out",
        str(tmp_path),
    )
    assert proc.returncode == 0, proc.stderr
    assert "| ultracapacitor.v_bus_v |" in proc.stdout
    result = json.loads((tmp_path / "comparison.json").read_text())
    assert set(result["against"]) == {"libcosim", "ecos"}
    assert all(r["steps_compared"] == 200 and r["wall_time_ratio"] > 0 for r in result["against"].values())


@pytest.mark.parametrize(
    "command", [["run", "--out"], ["libcosim", "--out"], ["ecos", "--out"], ["compare-masters", "--out"]]
)
def test_a_missing_ssp_is_named_by_every_command(tmp_path, command):
    missing = tmp_path / "missing.ssp"
    proc = _cli(command[0], "--ssp", str(missing), command[1], str(tmp_path / "out"))
    assert proc.returncode == 1
    assert proc.stderr.strip().splitlines()[-1].rsplit("\r", 1)[-1] == f"error: SSP file {missing} not found"


def test_export_names_an_unknown_parameter(fmu_dir, tmp_path):
    proc = _cli("export-ssp", "--set", "ems.bogus=1", "--fmu-dir", str(fmu_dir), "--out", str(tmp_path / "x.ssp"))
    assert proc.returncode == 1
    assert "'ems.bogus' is not a parameter of EMS.fmu" in proc.stderr
    assert not (tmp_path / "x.ssp").exists()


def test_a_zip_without_an_ssd_and_an_ssp_without_a_stop_time(fmu_dir, tmp_path):
    empty = tmp_path / "empty.ssp"
    with zipfile.ZipFile(empty, "w") as archive:
        archive.writestr("readme.txt", "no system here")
    with pytest.raises(SspError, match="holds no SystemStructure.ssd"):
        read_ssp(empty)
    open_ended = write_ssp(vehicle_system(), fmu_dir, tmp_path / "open.ssp", 0.02)
    proc = _cli("libcosim", "--ssp", str(open_ended), "--out", str(tmp_path / "out"))
    assert proc.returncode == 1 and "states no stop time; give --stop-time" in proc.stderr


def test_fmpy_simulate_ssp_runs_the_exported_ssp_to_the_end(fmu_dir, tmp_path):
    """fmpy starts every connected input at 0.0 (bus, stack and battery voltages included): the
    FMUs treat a voltage that is not up as idle, with a warning, instead of failing."""
    from fmpy.ssp.simulation import simulate_ssp

    ssp = write_ssp(vehicle_system(), fmu_dir, tmp_path / "vehicle.ssp", 0.02, 30.0)
    result = simulate_ssp(str(ssp), stop_time=30.0, step_size=0.02)
    assert result["time"][-1] == pytest.approx(30.0)
    v_bus = result["ultracapacitor.v_bus_v"]
    assert 290.0 < v_bus[-1] < 325.0
    assert result["drive_cycle.p_load_w"].max() > 1000.0  # it drove: the first hill of UDDS


def test_the_ecos_command_line_applies_every_components_parameters(fmu_dir, tmp_path):
    """ecospy's native ``ecos`` program (shipped without its execute bit: run from a copy) with
    ``--parameterSet fchev``: every component's parameters, as through the Python API."""
    import os
    import shutil

    import ecospy

    binaries = Path(ecospy.__file__).parent / "binaries"
    for name in ("ecos", "proxyfmu"):
        shutil.copy2(binaries / name, tmp_path / name)
        os.chmod(tmp_path / name, 0o755)
    system = vehicle_system(ems="rule", overrides={"battery.soc_init": 0.55})
    ssp = write_ssp(system, fmu_dir, tmp_path / "cli.ssp", 0.1, 1.0)
    proc = subprocess.run(
        [
            str(tmp_path / "ecos"),
            "simulate",
            "--path",
            str(ssp),
            "--stopTime",
            "1",
            "--stepSize",
            "0.1",
            "--parameterSet",
            "fchev",
        ],
        cwd=tmp_path,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    csv = pd.read_csv(tmp_path / "cli.csv", skipinitialspace=True)
    assert csv["battery::soc[REAL]"].iloc[0] == pytest.approx(0.55, abs=1e-3)
    assert csv["ems::p_fc_ref_w[REAL]"].iloc[-1] > 1000.0  # rule's thermostat on below its SOC threshold


@pytest.mark.parametrize("master", ["libcosim", "ecos"])
def test_libcosim_and_ecos_runs_write_the_report_and_figures_of_run(vehicle_ssp, tmp_path, master):
    """The vehicle in another master is judged as ``run`` judges it: the same claims, audits,
    economy, demand, report and figures, from that master's own records (Booleans included)."""
    out = tmp_path / master
    proc = _cli(master, "--ssp", str(vehicle_ssp), "--stop-time", "60", "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    assert "thesis claims 13/13 hold" in proc.stdout and f"report: {out / 'report.md'}" in proc.stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["config"]["master"] == master and summary["simulated_time_s"] == pytest.approx(60.0)
    assert summary["economy"]["distance_km"] == pytest.approx(0.3186, rel=1e-3)  # UDDS to 60 s, trapezoidal
    assert summary["unmet_demand"]["duration_s"] == 0.0
    steps = pd.read_parquet(out / "steps.parquet")
    assert set(steps["battery.limit_active"].unique()) <= {0.0, 1.0}  # a Boolean, read as one
    assert summary["energy_audit"]["closes"]
    report = (out / "report.md").read_text()
    assert f"({master})" in report and "## Demand" in report and "## First-law audit" in report
    for name in ("power_split.png", "bus_voltage.png", "soc.png", "speed.png"):
        assert (out / name).stat().st_size > 10_000, name


def test_the_ecms_strategy_runs_from_the_ssp_in_every_master(fmu_dir, tmp_path):
    """The fourth EMS strategy is an FMU parameter like the others: exported in the SSP, it runs
    in libcosim and ecos, and with libcosim's scheme our master gives libcosim's numbers."""
    ssp = write_ssp(vehicle_system("udds", "ecms", "wnn_pi"), fmu_dir, tmp_path / "ecms.ssp", 0.1, 100.0)
    system, _ = read_ssp(ssp)
    ems = next(c for c in system.components if c.name == "ems")
    assert ems.parameters["strategy"] == "ecms"
    result = compare_masters(ssp, tmp_path / "compare", 100.0, "jacobi", 0)
    libcosim, ecos = result["against"]["libcosim"], result["against"]["ecos"]
    assert libcosim["signals"]["battery.soc"]["max_abs"] < 1e-9
    assert abs(libcosim["h2_used_g"]["relative"]) < 1e-9
    assert ecos["signals"]["battery.soc"]["max_abs"] < 1e-8
    assert result["ours"]["claims_hold"] and libcosim["claims_hold"] and ecos["claims_hold"]


@pytest.mark.parametrize("kind", ["a user's file", "a link to one", "an archive that is not ours"])
def test_an_export_never_replaces_a_file_it_did_not_write(fmu_dir, tmp_path, kind):
    mine = tmp_path / "thesis.tex"
    mine.write_text("\\chapter{Results}\n")
    out = tmp_path / "vehicle.ssp"
    if kind == "a user's file":
        out = mine
    elif kind == "a link to one":
        out.symlink_to(mine)
    else:
        with zipfile.ZipFile(out, "w") as archive:
            archive.writestr("SystemStructure.ssd", "<SystemStructureDescription/>")
    before = {p.name: p.read_bytes() for p in tmp_path.iterdir() if not p.is_symlink()}
    with pytest.raises(SspError, match="link|is not an SSP this tool wrote"):
        write_ssp(vehicle_system("udds"), fmu_dir, out, 0.05, 10.0)
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir() if not p.is_symlink()} == before


def test_an_export_replaces_its_own_ssp_whole_and_leaves_no_partial(fmu_dir, tmp_path):
    out = tmp_path / "vehicle.ssp"
    write_ssp(vehicle_system("udds"), fmu_dir, out, 0.05, 10.0)
    write_ssp(vehicle_system("ftp"), fmu_dir, out, 0.05, 20.0)
    assert [p.name for p in tmp_path.iterdir()] == ["vehicle.ssp"]
    system, experiment = read_ssp(out)
    assert experiment.stop_time_s == 20.0


def test_the_export_command_refuses_a_users_file_in_one_line(fmu_dir, tmp_path):
    notes = tmp_path / "notes.txt"
    notes.write_text("my notes\n")
    proc = _cli("export-ssp", "--out", str(notes), "--fmu-dir", str(fmu_dir))
    assert proc.returncode != 0
    assert "is not an SSP this tool wrote" in proc.stderr and "Traceback" not in proc.stderr
    assert notes.read_text() == "my notes\n" and [p.name for p in tmp_path.iterdir()] == ["notes.txt"]


@pytest.mark.slow
@pytest.mark.parametrize("master", ["libcosim", "ecos"])
def test_a_run_in_another_master_leaves_nothing_in_the_temporary_folder(vehicle_ssp, tmp_path, master):
    """ecos extracts the SSP's FMUs into $TMPDIR (ecos_ssp_*, 29 MB with the interpreters they
    carry) and leaves them: the child the master runs in gets a temporary folder of its own, removed
    when it ends."""
    scratch = tmp_path / "tmp"
    scratch.mkdir()
    out = tmp_path / master
    proc = subprocess.run(
        [sys.executable, "-m", "orchestrator", master, "--ssp", str(vehicle_ssp), "--stop-time", "1"]
        + ["--out", str(out)],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=900,
        env={**os.environ, "TMPDIR": str(scratch)},
    )
    assert proc.returncode == 0, proc.stderr
    assert list(scratch.iterdir()) == []


def test_an_ssp_that_unpacks_beyond_its_limit_is_refused_before_anything_is_written(tmp_path, monkeypatch):
    """A small archive of highly compressible entries (here 3 MiB of zeros against a lowered limit
    of 2 MiB; the shipped limit is 1 GiB and 10,000 entries): refused naming the largest entry,
    and no extraction folder made."""
    import tempfile

    import orchestrator.exchange.ssp as ssp

    monkeypatch.setattr(ssp, "MAX_SSP_UNPACKED_BYTES", 2 * 2**20)
    bomb = tmp_path / "bomb.ssp"
    with zipfile.ZipFile(bomb, "w", zipfile.ZIP_DEFLATED) as archive:
        archive.writestr("SystemStructure.ssd", "<ssd/>")
        archive.writestr("resources/padding.bin", bytes(3 * 2**20))
    assert bomb.stat().st_size < 100_000
    made = []
    monkeypatch.setattr(tempfile, "mkdtemp", lambda **kw: made.append(kw) or str(tmp_path / "x"))
    with pytest.raises(SspError, match="largest, resources/padding.bin, 3 MiB"):
        ssp.unpack_ssp(bomb)
    assert made == []


@pytest.mark.slow
def test_an_fmu_failing_under_ecos_fails_the_run(fmu_dir, tmp_path):
    """ecos runs on past an FMU's fmi2Error without a word (here a load scaled 40 times: at 22.3 s
    the battery's and the ultracapacitor's currents leave what their models take in the same step,
    and which of the two ecos steps first is its own affair): the run is reported as failed, naming
    the FMU and its message, as this project's master reports it, from the errors the FMUs' runtime
    writes to $FCHEV_FMU_FAILURE_LOG."""
    system = vehicle_system(overrides={"drive_cycle.power_scale": 40.0})
    ssp = write_ssp(system, fmu_dir, tmp_path / "overloaded.ssp", 0.05, 60.0)
    out = tmp_path / "ecos"
    proc = _cli("ecos", "--ssp", str(ssp), "--stop-time", "60", "--out", str(out))
    assert proc.returncode == 1, proc.stdout + proc.stderr
    assert "ecos ran on, but an FMU failed during the run" in proc.stderr
    assert re.search(
        r"(Battery|Ultracapacitor)\.fmu: fmi2DoStep failed: .*input '(i_bat_a|i_load_a)' = .* at t = 22\.3 s",
        proc.stderr,
    )
    summary = json.loads((out / "summary.json").read_text())
    assert summary["completed"] is False and "fmi2DoStep failed" in summary["error"]
