"""The step study end to end (a short window of UDDS at two steps) and its tables read back."""

import subprocess
import sys

import pandas as pd


def test_step_study_command_writes_every_figure_and_its_change(fmu_dir, tmp_path):
    out = tmp_path / "steps"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "orchestrator",
            "step-study",
            "--cycles",
            "udds",
            "--steps",
            "0.2",
            "0.1",
            "--stop-time",
            "120",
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
    values = pd.read_csv(out / "values.csv")
    halving = pd.read_csv(out / "halving.csv")
    quantities = set(values["quantity"])
    for controller in ("pi", "wnn_pi", "rwnn_pi"):
        for name in (
            "h2_used_g",
            "h2_soc_corrected_g",
            "final_soc_pct",
            "bus_min_v",
            "bus_max_v",
            "saturated_share",
            "ripple_v",
            "residual: battery",
            "claim: bus voltage <= 325 V [<= 325 V]",
        ):
            assert f"{controller}: {name}" in quantities, (controller, name)
    assert {"unsaturated_share", "order_unsaturated", "order_whole_cycle"} <= quantities
    # each halving row pairs the value at 0.2 s with the one at 0.1 s
    row = halving[halving["quantity"] == "wnn_pi: h2_used_g"].iloc[0]
    at = values.set_index(["step_s", "quantity"])["value"]
    assert float(row["value"]) == float(at[(0.2, "wnn_pi: h2_used_g")])
    assert float(row["half_step_value"]) == float(at[(0.1, "wnn_pi: h2_used_g")])
    assert "coarsest step" in (out / "step_study.md").read_text()
    bad = subprocess.run(
        [sys.executable, "-m", "orchestrator", "step-study", "--steps", "0.2", "--out", str(tmp_path / "bad")],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert bad.returncode == 1 and "at least two steps" in bad.stderr
