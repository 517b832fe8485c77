"""The three topologies of the thesis (Sec. 4.4.4) as system descriptions: sized, run, compared."""

import json
import subprocess
import sys
import zipfile

import pytest

from orchestrator.masters.master import MasterOptions, run_system
from orchestrator.system import TOPOLOGIES, load_system, vehicle_system
from orchestrator.topologies.comparison import topology_metrics
from orchestrator.topologies.sizing import converter_specific_mass_kg_per_kw, size_topologies


@pytest.mark.parametrize("topology", list(TOPOLOGIES))
def test_each_topology_validates_and_runs_60_s_within_its_bands(fmu_dir, topology):
    system = vehicle_system("udds", topology=topology)
    system.validate()
    assert system.roles.has("bus_voltage", "battery_power", "uc_power", "uc_current", "converter_losses")
    frame = run_system(system, fmu_dir, MasterOptions(stop_time_s=60.0)).frame
    v_bus = frame[system.roles["bus_voltage"]]
    assert 290.0 <= v_bus.min() and v_bus.max() <= 325.0, (v_bus.min(), v_bus.max())
    assert 0.60 <= frame["battery.soc"].min() and frame["battery.soc"].max() <= 0.90
    assert 0.0 < frame["ultracapacitor.soc"].min() and frame["ultracapacitor.soc"].max() < 1.0
    metrics = topology_metrics(frame, system.roles)
    # first law over the bus: what the sources deliver is the load plus the converters' losses
    delivered = metrics["e_fc_kwh"] + metrics["e_bat_kwh"] + metrics["e_uc_kwh"]
    assert delivered == pytest.approx(metrics["e_load_kwh"] + metrics["converter_loss_kwh"], rel=0.02)


def test_the_selected_topology_is_the_vehicle():
    assert vehicle_system(topology="uc_on_bus") == vehicle_system()
    assert load_system(topology="uc_on_bus").topology["figure"] == "II-6"
    assert [load_system(topology=t).topology["figure"] for t in ("battery_on_bus", "fully_active")] == ["II-5", "II-4"]


def test_the_battery_on_the_bus_carries_the_node_current(fmu_dir):
    """Node currents in, the pack current is their balance: the same as that net current given as i_bat_a."""
    from orchestrator.masters.fmu_instance import FmuInstance

    outputs = ["v_bat_v", "soc", "p_bat_w"]
    with FmuInstance(fmu_dir / "Battery.fmu", "node") as node, FmuInstance(fmu_dir / "Battery.fmu", "plain") as plain:
        node.initialize({"modules_in_series": 24}, {"i_load_a": 30.0, "i_fc_bus_a": 8.0, "i_uc_bus_a": 2.0})
        plain.initialize({"modules_in_series": 24}, {"i_bat_a": 20.0})
        for k in range(50):
            node.do_step(k * 0.1, 0.1)
            plain.do_step(k * 0.1, 0.1)
        assert node.get_real(outputs) == pytest.approx(plain.get_real(outputs), rel=1e-12)
        node.set_values({"i_load_a": 60.0})  # the terminal voltage follows within the step (feedthrough)
        assert node.get("v_bat_v") < plain.get("v_bat_v")


def test_tables_iv5_and_iv6_from_the_datasheets():
    sizes = {s.name: s for s in size_topologies()}
    selected, on_bus, active = sizes["uc_on_bus"], sizes["battery_on_bus"], sizes["fully_active"]
    assert (selected.battery_kg, on_bus.battery_kg, selected.uc_kg) == (26.0, 156.0, pytest.approx(31.2))
    assert on_bus.uc_kg == pytest.approx(4.94) and active.uc_f == pytest.approx(63.158, abs=1e-3)
    assert selected.uc_f == pytest.approx(10.0) and on_bus.battery_m3 == pytest.approx(0.112, abs=1e-4)
    assert converter_specific_mass_kg_per_kw() == pytest.approx(55.8 / 12.937)
    assert selected.total_kg == pytest.approx(198.0)  # the thesis's own figure, from which the converters are sized
    assert on_bus.total_kg == pytest.approx(327.9, abs=0.05) and active.total_kg == pytest.approx(219.2, abs=0.05)
    assert [round(s.efficiency_pct, 2) for s in (selected, on_bus, active)] == [93.51, 90.47, 88.0]


def test_tables_iv5_and_iv6_in_the_docs_are_the_ones_the_code_writes():
    """docs/topologies/topologies.md holds the sizing tables as sizing_markdown writes them, line
    for line (the docs are regenerated when the sizing changes)."""
    from pathlib import Path

    from orchestrator.topologies.sizing import sizing_markdown

    lines = sizing_markdown(size_topologies(), converter_specific_mass_kg_per_kw())
    doc = (Path(__file__).parents[2] / "docs" / "topologies" / "topologies.md").read_text().splitlines()
    assert len(lines) > 20
    start = doc.index(lines[0])
    assert doc[start : start + len(lines)] == lines


def test_compare_topologies_command_end_to_end(fmu_dir, tmp_path):
    out = tmp_path / "topologies"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "orchestrator",
            "compare-topologies",
            "--cycles",
            "udds",
            "--stop-time",
            "60",
            "--workers",
            "0",
            "--fmu-dir",
            str(fmu_dir),
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stderr
    for name in ("topologies.csv", "topologies.md", "topologies.png", "bus_udds.png", "topologies.json"):
        assert (out / name).is_file(), name
    verdict = json.loads((out / "topologies.json").read_text())["verdict"]["udds"]
    assert verdict["rating_order"] == ["uc_on_bus", "battery_on_bus", "fully_active"]
    # the order is the measured table's, read back independently
    import pandas as pd

    table = pd.read_csv(out / "topologies.csv")
    by_efficiency = list(table.sort_values("efficiency_sources_to_load_pct", ascending=False)["topology"])
    assert verdict["measured_order"] == by_efficiency
    assert verdict["ranking_survives"] == (by_efficiency == verdict["rating_order"])
    row = table.set_index("topology").loc["uc_on_bus"]
    assert row["converter_loss_pct_of_throughput"] == pytest.approx(
        100 * row["converter_loss_kwh"] / row["converter_throughput_kwh"]
    )
    text = (out / "topologies.md").read_text()
    assert "Table IV-5" in text and "Does the thesis's ranking survive" in text


def test_export_ssp_writes_each_topology(fmu_dir, tmp_path):
    for topology in ("battery_on_bus", "fully_active"):
        path = tmp_path / f"{topology}.ssp"
        proc = subprocess.run(
            [
                sys.executable,
                "-m",
                "orchestrator",
                "export-ssp",
                "--topology",
                topology,
                "--fmu-dir",
                str(fmu_dir),
                "--out",
                str(path),
            ],
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert proc.returncode == 0, proc.stderr
        with zipfile.ZipFile(path) as z:
            names = z.namelist()
            ssd = z.read("SystemStructure.ssd").decode()
        assert "resources/StorageConverter.fmu" in names and 'name="uc_converter"' in ssd
    # run finds the SSP's topology from its instances and reports with that topology's roles
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "orchestrator",
            "run",
            "--ssp",
            str(tmp_path / "fully_active.ssp"),
            "--stop-time",
            "60",
            "--fmu-dir",
            str(fmu_dir),
            "--out",
            str(tmp_path / "run"),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["config"]["topology"] == "fully_active" and summary["energy_audit"]["closes"]
    assert "topology fully_active" in (tmp_path / "run" / "report.md").read_text()


def test_libcosim_runs_another_topology_without_the_vehicles_claims(fmu_dir, tmp_path):
    """The battery-on-bus SSP in libcosim: the StorageConverter and the battery on the bus run in
    another master, and are judged by the claims and audits of their topology (read by role)."""
    ssp = tmp_path / "battery_on_bus.ssp"
    command = [sys.executable, "-m", "orchestrator"]
    assert (
        subprocess.run(
            command
            + [
                "export-ssp",
                "--topology",
                "battery_on_bus",
                "--stop-time",
                "30",
                "--fmu-dir",
                str(fmu_dir),
                "--out",
                str(ssp),
            ],
            capture_output=True,
            timeout=300,
        ).returncode
        == 0
    )
    proc = subprocess.run(
        command + ["libcosim", "--ssp", str(ssp), "--out", str(tmp_path / "lc")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr
    assert "thesis claims 9/9 hold" in proc.stdout, proc.stdout
    summary = json.loads((tmp_path / "lc" / "summary.json").read_text())
    assert summary["config"]["topology"] == "battery_on_bus"
    assert not [c for c in summary["claims"] if c["name"].startswith("battery current")]
    import pandas as pd

    steps = pd.read_parquet(tmp_path / "lc" / "steps.parquet")
    assert 305.0 < steps["battery.v_bat_v"].min() and steps["battery.v_bat_v"].max() < 325.0


@pytest.mark.parametrize("topology", ["battery_on_bus", "fully_active"])
def test_the_rewired_topologies_are_stable_at_fine_communication_steps(fmu_dir, topology):
    """At 20 ms the bus moves smoothly from step to step (with the pair's loops on the DC link
    itself the fully active bus swung 55 V RMS between steps), and 60 s agree with 100 ms steps."""
    import numpy as np

    system = vehicle_system("udds", topology=topology)
    bus = system.roles["bus_voltage"]
    monitor = (bus, "fuel_cell.h2_used_g", "battery.soc")
    runs = {
        step: run_system(system, fmu_dir, MasterOptions(step_s=step, stop_time_s=60.0, monitor=monitor)).steps
        for step in (0.02, 0.1)
    }
    fine = runs[0.02]
    assert np.sqrt(np.mean(np.diff(fine[bus].to_numpy()) ** 2)) < 2.0
    coarse = runs[0.1]
    assert fine["fuel_cell.h2_used_g"].iloc[-1] == pytest.approx(coarse["fuel_cell.h2_used_g"].iloc[-1], rel=0.01)
    assert fine["battery.soc"].iloc[-1] == pytest.approx(coarse["battery.soc"].iloc[-1], abs=2e-4)


@pytest.mark.parametrize("topology", ["battery_on_bus", "fully_active"])
def test_run_reports_another_topology_with_the_claims_and_audits_that_apply(fmu_dir, tmp_path, topology):
    """run --topology: the full report, its claims and balances those the topology's roles allow
    (the battery on the bus has no converter current of its own: no battery-current claim, no BAT
    converter balance, the battery's balance from its terminal power, the bus audited at the
    sources' terminals; the ultracapacitor's own converter balanced), each audit closing."""
    out = tmp_path / topology
    command = ["run", "--topology", topology, "--stop-time", "120", "--fmu-dir", str(fmu_dir), "--out", str(out)]
    proc = subprocess.run([sys.executable, "-m", "orchestrator", *command], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["config"]["topology"] == topology and summary["completed"]
    battery_claims = [c["name"] for c in summary["claims"] if c["name"].startswith("battery current")]
    components = [b["component"] for b in summary["first_law_audit"]]
    assert {"fuel cell", "battery", "ultracapacitor", "FC converter", "storage converter"} <= set(components)
    if topology == "battery_on_bus":
        assert battery_claims == [] and "BAT converter" not in components and "bus" not in components
    else:
        assert len(battery_claims) == 2 and "BAT converter" in components
    assert summary["energy_audit"]["form"] == "terminals and reported losses" and summary["energy_audit"]["closes"]
    assert all(b["closes"] for b in summary["first_law_audit"]), summary["first_law_audit"]
    report = (out / "report.md").read_text()
    assert f"topology {topology}" in report and "## First-law audit" in report
    assert {"bus_voltage.png", "soc.png", "power_split.png"} <= {p.name for p in out.glob("*.png")}
    assert summary["thesis_table"] is None  # the thesis's tables are of the vehicle


def test_a_wrong_term_breaks_its_balance_in_the_battery_on_bus_topology(fmu_dir):
    """The balances that only the rewired topologies have fail when their terms are wrong: the
    storage converter's loss scaled, the battery's terminal power (its current on the bus) scaled."""
    from orchestrator.results.claims import monitored
    from orchestrator.results.energy_audit import first_law_audit

    system = vehicle_system("udds", topology="battery_on_bus")
    roles = system.roles
    options = MasterOptions(stop_time_s=120.0, monitor=monitored(roles))
    steps = run_system(system, fmu_dir, options).steps

    def failing(frame):
        return {b["component"] for b in first_law_audit(frame, roles=roles) if not b["closes"]}

    assert failing(steps) == set()
    for column, factor, broken in [
        ("uc_converter.p_loss_w", 1.5, {"storage converter"}),
        ("uc_converter.i_store_a", 1.05, {"storage converter"}),
        ("battery.p_bat_w", 1.02, {"battery"}),
        ("battery.p_ohmic_w", 0.0, {"battery"}),
    ]:
        wrong = steps.copy()
        wrong[column] = wrong[column] * factor
        assert failing(wrong) == broken, column


def test_the_command_line_default_step_is_the_comparisons():
    from orchestrator.cli import build_parser
    from orchestrator.topologies.comparison import TOPOLOGY_STEP_S

    args = build_parser().parse_args(["compare-topologies", "--out", "x"])
    assert args.step == TOPOLOGY_STEP_S


def test_compare_topologies_sets_a_parameter_in_every_topology_or_names_the_one_that_lacks_it(fmu_dir, tmp_path):
    command = [
        sys.executable,
        "-m",
        "orchestrator",
        "compare-topologies",
        "--cycles",
        "udds",
        "--stop-time",
        "20",
        "--workers",
        "0",
        "--fmu-dir",
        str(fmu_dir),
    ]
    bad = subprocess.run(
        command + ["--set", "uc_converter.mode=bus_voltage", "--out", str(tmp_path / "bad")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert bad.returncode == 1 and "topology uc_on_bus" in bad.stderr and "no instance 'uc_converter'" in bad.stderr
    good = subprocess.run(
        command + ["--set", "ems.load_filter_time_constant_s=5", "--out", str(tmp_path / "good")],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert good.returncode == 0, good.stderr


def test_a_failing_topology_run_is_named_and_keeps_what_it_recorded(fmu_dir, tmp_path):
    """A UC converter limited to 5 A cannot hold the fully active bus: the command exits 1 naming the
    FMU, the time and why; the table keeps the run's measures up to there."""
    import pandas as pd

    out = tmp_path / "fail"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "orchestrator",
            "compare-topologies",
            "--topologies",
            "fully_active",
            "--cycles",
            "udds",
            "--stop-time",
            "60",
            "--workers",
            "0",
            "--set",
            "uc_converter.i_ref_max_a=5",
            "--fmu-dir",
            str(fmu_dir),
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 1
    assert "fully_active on udds" in proc.stderr and "'uc_converter'" in proc.stderr
    assert "cannot hold it" in proc.stderr
    row = pd.read_csv(out / "topologies.csv").iloc[0]
    assert 0 < row["simulated_s"] < 60 and row["h2_used_g"] > 0


def test_the_verdict_follows_the_measured_table():
    """A table whose measured efficiencies are reversed reverses the measured order and the verdict."""
    import pandas as pd

    from orchestrator.topologies.comparison import ranking_verdict

    rows = [("uc_on_bus", 93.5, 77.0, 44.9), ("battery_on_bus", 90.5, 81.0, 45.4), ("fully_active", 88.0, 72.0, 42.7)]
    table = pd.DataFrame(
        [
            {
                "topology": t,
                "cycle": "udds",
                "rating_efficiency_pct": r,
                "efficiency_sources_to_load_pct": e,
                "efficiency_h2_to_wheel_pct": h,
                "error": None,
            }
            for t, r, e, h in rows
        ]
    )
    verdict = ranking_verdict(table)["udds"]
    assert verdict["measured_order"] == ["battery_on_bus", "uc_on_bus", "fully_active"]
    assert not verdict["ranking_survives"]
    table["efficiency_sources_to_load_pct"] = [95.0, 90.0, 85.0]  # now as the ratings
    verdict = ranking_verdict(table)["udds"]
    assert verdict["measured_order"] == verdict["rating_order"] and verdict["ranking_survives"]
