"""Long processes stay healthy (slow tier): many FMU lives in one process, many processes that run
the vehicle and exit normally; faulthandler on in every child."""

import os
import subprocess
import sys

import pytest

CYCLES_SCRIPT = """
import faulthandler, sys
faulthandler.enable()
from pathlib import Path
from orchestrator.masters.fmu_instance import FmuInstance
NAMES = ("FuelCell", "Battery", "Ultracapacitor", "DriveCycle", "Converters", "EMS")
fmu_dir, cycles = Path(sys.argv[1]), int(sys.argv[2])
for k in range(cycles):
    for name in NAMES:
        fmu = FmuInstance(fmu_dir / f"{name}.fmu", f"{name.lower()}_{k}")
        fmu.initialize()
        fmu.do_step(0.0, 0.2)
        fmu.do_step(0.2, 0.2)
        fmu.free()
print("done", cycles)
"""


@pytest.mark.slow
def test_thousands_of_fmu_lives_in_one_process(fmu_dir):
    """2,000 instantiate/initialise/step/free cycles of each of the six FMUs in one process, which
    then exits normally: no crash, no heap error."""
    proc = subprocess.run(
        [sys.executable, "-X", "faulthandler", "-c", CYCLES_SCRIPT, str(fmu_dir), "2000"],
        capture_output=True,
        text=True,
        timeout=1200,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "done 2000" in proc.stdout
    assert "corrupted" not in proc.stderr and "Fatal Python error" not in proc.stderr


@pytest.mark.slow
def test_twenty_processes_each_run_the_vehicle_and_exit_normally(fmu_dir, tmp_path):
    env = {**os.environ, "PYTHONFAULTHANDLER": "1"}
    for k in range(20):
        proc = subprocess.run(
            [
                sys.executable,
                "-m",
                "orchestrator",
                "run",
                "--stop-time",
                "60",
                "--fmu-dir",
                str(fmu_dir),
                "--out",
                str(tmp_path / f"run{k}"),
            ],
            capture_output=True,
            text=True,
            timeout=300,
            env=env,
        )
        assert proc.returncode == 0, f"run {k}: {proc.stderr[-3000:]}"
        assert "corrupted" not in proc.stderr and "Fatal Python error" not in proc.stderr
        assert (tmp_path / f"run{k}" / "report.md").is_file()
