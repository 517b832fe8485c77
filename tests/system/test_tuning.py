"""Tuning by co-simulation: serial and Dask give the same swarm, the preset loads, bad input."""

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from orchestrator.cluster import ClusterError, connect
from orchestrator.masters.fmu_instance import FmuInstance
from orchestrator.tuning.tune import TuneConfig, run_tuning

REPO = Path(__file__).resolve().parents[2]


def _config(fmu_dir, workers):
    return TuneConfig(
        battery_control="rwnn_pi",
        particles=2,
        iterations=2,
        seed=5,
        stop_time_s=10.0,
        workers=workers,
        compare=False,
        fmu_dir=fmu_dir,
    )


def test_dask_with_two_workers_gives_the_serial_result(fmu_dir, tmp_path):
    serial = run_tuning(_config(fmu_dir, 0), tmp_path / "serial", log=lambda *_: None)
    dask = run_tuning(_config(fmu_dir, 2), tmp_path / "dask", log=lambda *_: None)
    assert np.array_equal(serial.best_position, dask.best_position)
    assert serial.history == dask.history
    history = pd.read_csv(tmp_path / "dask" / "history.csv")
    assert list(history["iteration"]) == [0, 1, 2]
    assert (tmp_path / "dask" / "history.png").is_file()


def test_the_tuned_preset_loads_in_the_converters_fmu(fmu_dir, tmp_path):
    run_tuning(_config(fmu_dir, 0), tmp_path, log=lambda *_: None)
    preset = tmp_path / "preset.toml"
    with FmuInstance(fmu_dir / "Converters.fmu", "converters") as fmu:
        fmu.initialize({"battery_control": "rwnn_pi", "preset": str(preset)}, {"v_bus_v": 299.0})
        fmu.do_step(0.0, 0.02)
        assert fmu.get("i_bat_ref_a") > 0


def test_an_unreachable_scheduler_is_a_clear_error_within_the_timeout():
    started = time.perf_counter()
    with pytest.raises(ClusterError, match="cannot reach the Dask scheduler at tcp://127.0.0.1:9"):
        connect(scheduler="tcp://127.0.0.1:9", timeout_s=2.0)
    assert time.perf_counter() - started < 20.0


def _tune_cli(fmu_dir, out, iterations, *extra, stop_time="5"):
    return subprocess.run(
        [
            sys.executable,
            "-m",
            "orchestrator",
            "tune",
            "--battery-control",
            "pi",
            "--particles",
            "2",
            "--iterations",
            str(iterations),
            "--stop-time",
            stop_time,
            "--workers",
            "0",
            "--no-compare",
            "--fmu-dir",
            str(fmu_dir),
            "--out",
            str(out),
            *extra,
        ],
        cwd=REPO,
        capture_output=True,
        text=True,
        timeout=600,
    )


def test_tune_command_writes_its_outputs_and_resumes(fmu_dir, tmp_path):
    out = tmp_path / "tune"
    proc = _tune_cli(fmu_dir, out, 1)
    assert proc.returncode == 0, proc.stderr
    for name in ("history.csv", "history.png", "preset.toml", "tuned.json", "checkpoint.json"):
        assert (out / name).is_file(), name
    resumed = _tune_cli(fmu_dir, out, 2, "--resume")
    assert resumed.returncode == 0, resumed.stderr
    assert _tune_cli(fmu_dir, tmp_path / "fresh", 2).returncode == 0
    assert pd.read_csv(out / "history.csv").equals(pd.read_csv(tmp_path / "fresh" / "history.csv"))
    assert "iteration 0" not in resumed.stdout and "iteration 2" in resumed.stdout


def test_tune_command_refuses_a_corrupted_checkpoint(fmu_dir, tmp_path):
    from orchestrator.results.output_folder import write_marker

    write_marker(tmp_path, "tune")  # an earlier tune's folder, its checkpoint corrupted
    (tmp_path / "checkpoint.json").write_text("{not json")
    proc = _tune_cli(fmu_dir, tmp_path, 2, "--resume")
    assert proc.returncode == 1 and "corrupted" in proc.stderr


def _ems_power(fmu_dir, parameters, soc):
    with FmuInstance(fmu_dir / "EMS.fmu", "ems") as fmu:
        fmu.initialize(parameters, {"p_load_w": 1500.0, "soc_bat": soc, "v_fc_v": 45.0})
        for k in range(200):
            fmu.do_step(k * 0.1, 0.1)
        return fmu.get("p_fc_ref_w")


@pytest.mark.parametrize("weights", ["", "thesis"])
@pytest.mark.parametrize("soc", [0.62, 0.7, 0.86])
def test_both_shipped_networks_run_in_the_ems_fmu_and_follow_flc(fmu_dir, weights, soc):
    """The small network and the thesis-sized (80, 60, 30) one, trained over SOC 60-90 %
    (docs/tuning.md: their largest differences from flc on the cycles are 60-142 W)."""
    ann = _ems_power(fmu_dir, {"strategy": "ann", "ann_weights_file": weights}, soc)
    assert ann == pytest.approx(_ems_power(fmu_dir, {"strategy": "flc"}, soc), abs=150.0)


def test_the_thesis_sized_network_is_what_its_record_says():
    from components.ems.ann import load_network

    net = load_network(Path(__file__).parents[2] / "src" / "components" / "data" / "ann_ems_thesis.json")
    assert net.sizes == (2, 80, 60, 30, 1) and net.record["weights"] == 6961
    assert net.record["method"].startswith("Levenberg-Marquardt") and net.record["held_out"] == "occ"
    assert net.record["domain"]["soc"][0] < 0.61 and net.record["domain"]["soc"][1] > 0.85


def test_an_interrupted_tuning_keeps_its_checkpoint_and_resumes(fmu_dir, tmp_path):
    """SIGTERM while the swarm is being evaluated: the tuning stops at the end of that swarm with
    exit 143, and the checkpoint of the last whole iteration continues with --resume."""
    import json
    import signal
    import time

    out = tmp_path / "tune"
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "orchestrator",
            "tune",
            "--battery-control",
            "pi",
            "--particles",
            "2",
            "--iterations",
            "50",
            "--stop-time",
            "20",
            "--workers",
            "0",
            "--no-compare",
            "--fmu-dir",
            str(fmu_dir),
            "--out",
            str(out),
        ],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.monotonic() + 120
    while not (out / "checkpoint.json").is_file() and time.monotonic() < deadline:
        time.sleep(0.1)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=300)
    assert proc.returncode == 143, err
    assert "stopped by SIGTERM: tuning interrupted" in err and "--resume" in err
    done = json.loads((out / "checkpoint.json").read_text())["iteration"]
    assert done < 50
    other = _tune_cli(fmu_dir, out, done + 1, "--resume")  # another stop time: another objective
    assert other.returncode == 1 and "made with stop_time_s = 20.0, this run has 5.0" in other.stderr
    resumed = _tune_cli(fmu_dir, out, done + 1, "--resume", stop_time="20")
    assert resumed.returncode == 0, resumed.stderr
