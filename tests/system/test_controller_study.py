"""The controller study end to end in miniature (its shipped result is docs/controller-study.md),
its regulation measures on signals whose answers are known, and the tuned presets as the
vehicle's defaults."""

import json

import numpy as np
import pandas as pd
import pytest

from components.converters import load_preset, load_tuned_preset
from orchestrator.results.regulation import recovery_times, regulation_metrics
from orchestrator.system import vehicle_system
from orchestrator.tuning.controller_study import StudyConfig, ordering_verdict, run_study
from orchestrator.tuning.spaces import SPACES


@pytest.mark.slow
def test_a_small_study_tunes_judges_and_writes_its_outputs(fmu_dir, tmp_path):
    config = StudyConfig(
        seeds=(0, 1),
        cycles=("udds",),
        ems=("flc", "rule"),
        particles=2,
        iterations=1,
        tune_stop_time_s=20.0,
        judge_stop_time_s=20.0,
        workers=0,
        fmu_dir=fmu_dir,
    )
    study = run_study(config, tmp_path)
    for name in ("study.md", "controllers.csv", "ems.csv", "presets.toml", "study.json", "controllers.png"):
        assert (tmp_path / name).is_file(), name
    controllers = pd.read_csv(tmp_path / "controllers.csv")
    assert len(controllers) == 3 * 3  # three controllers x (design + two seeds) on one cycle
    assert controllers["error"].isna().all() and (controllers["ise_v2s"] > 0).all()
    (tmp_path / "data").mkdir()  # the presets file is in the format the package reads
    (tmp_path / "data" / "battery_control_tuned.toml").write_text((tmp_path / "presets.toml").read_text())
    for controller, runs in study["tuned"].items():
        best = min(runs, key=lambda r: r["fitness"])
        assert load_tuned_preset(controller, str(tmp_path / "data")) == pytest.approx(best["parameters"])
        assert len(best["history"]) == 2 and best["evaluations"] == 4
    # the judge ran each controller with its tuned parameters: its ISE is that of a co-simulation
    # with them, recomputed here by a plain sum; the design rows ran the untuned design
    from orchestrator.masters.master import MasterOptions, run_system
    from orchestrator.system import vehicle_system

    for controller, runs in study["tuned"].items():
        for run in runs:
            overrides = {f"converters.{k}": v for k, v in run["parameters"].items()}
            system = vehicle_system("udds", "flc", controller, overrides, tuned=False)
            steps = run_system(system, fmu_dir, MasterOptions(stop_time_s=20.0)).steps
            t, v = steps["time"].tolist(), steps["ultracapacitor.v_bus_v"].tolist()
            ise = sum((v[k] - 300.0) ** 2 * (t[k] - t[k - 1]) for k in range(1, len(t)))
            row = controllers[
                (controllers["controller"] == controller) & (controllers["tuning"] == f"seed {run['seed']}")
            ]
            assert row["ise_v2s"].item() == pytest.approx(ise, rel=1e-9)
        design = controllers[(controllers["controller"] == controller) & (controllers["tuning"] == "design")]
        tuned = controllers[(controllers["controller"] == controller) & (controllers["tuning"] != "design")]
        assert not np.isclose(tuned["ise_v2s"], design["ise_v2s"].item(), rtol=1e-9).all()
    verdict = json.loads((tmp_path / "study.json").read_text())["verdict"]["udds"]
    assert set(verdict["mean_ise_v2s"]) == set(SPACES) and len(verdict["pairs"]) == 2
    assert "RWNN-PI > WNN-PI > PI hold?" in (tmp_path / "study.md").read_text()


def test_the_ordering_verdict_reads_the_seeds():
    rows = []
    for controller, values in (("rwnn_pi", [1.0, 1.1]), ("wnn_pi", [2.0, 2.1]), ("pi", [2.05, 3.0])):
        rows += [
            {"cycle": "udds", "controller": controller, "tuning": f"seed {k}", "ise_v2s": v, "error": None}
            for k, v in enumerate(values)
        ]
    verdict = ordering_verdict(pd.DataFrame(rows), "udds")["udds"]
    assert verdict["ordering_holds"] and not verdict["ordering_holds_for_every_seed"]
    assert verdict["pairs"][0]["holds_for_every_seed"] and not verdict["pairs"][1]["holds_for_every_seed"]


def _steps(v_bus, p_load, step=0.2):
    t = np.arange(len(v_bus)) * step
    return pd.DataFrame(
        {
            "time": t,
            "ultracapacitor.v_bus_v": v_bus,
            "drive_cycle.p_load_w": p_load,
            "battery.soc": np.full(len(t), 0.7),
            "fuel_cell.h2_used_g": np.linspace(0, 1, len(t)),
            "battery.v_oc_v": 51.0,
        }
    )


def test_regulation_measures_on_known_signals(monkeypatch):
    import orchestrator.results.regulation as regulation

    monkeypatch.setattr(
        regulation, "soc_corrected_hydrogen", lambda steps, balances=None, roles=None: {"h2_soc_corrected_g": 1.0}
    )
    v = np.full(501, 300.0)
    v[100:150] = 305.0  # 10 s at +5 V: outside +/- 1 %, inside +/- 2 %
    p = np.zeros(501)
    p[100:] = 5000.0  # the one load step, at sample 100
    m = regulation_metrics(_steps(v, p))
    assert m["ise_v2s"] == pytest.approx(25.0 * 10.0)
    assert m["iae_vs"] == pytest.approx(5.0 * 10.0)
    assert m["max_deviation_v"] == 5.0
    assert m["outside_1pct_s"] == pytest.approx(10.0) and m["outside_2pct_s"] == 0.0
    assert m["recovery_s"] == pytest.approx(10.2)  # back inside +/- 0.5 % at sample 150, 10.2 s after t[99]


def test_recovery_is_zero_when_the_bus_never_leaves_the_band():
    t = np.arange(200) * 0.2
    p = np.where(t > 10, 3000.0, 0.0)
    assert recovery_times(t, np.full(200, 0.5), p) == [0.0]


def test_the_vehicle_runs_each_controller_with_its_tuned_preset(fmu_dir):
    for controller in SPACES:
        tuned = load_tuned_preset(controller)
        assert set(tuned) == set(SPACES[controller].names)
        parameters = next(
            c for c in vehicle_system("udds", "flc", controller).components if c.name == "converters"
        ).parameters
        assert {k: parameters[k] for k in tuned} == tuned
        # the Converters FMU alone reaches the same values through its preset parameter
        assert load_preset("tuned", battery_control=controller) == tuned
    override = vehicle_system("udds", "flc", "pi", {"converters.pi_kp": 5.0})
    assert next(c for c in override.components if c.name == "converters").parameters["pi_kp"] == 5.0
