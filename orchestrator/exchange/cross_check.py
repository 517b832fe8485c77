"""The FMUs in the layout of the Modelica Association's FMI cross-check repository.

``python -m orchestrator cross-check --out DIR`` writes, per FMU and FMI version,
``DIR/fmus/2.0/cs/linux64/fchev-cosim/<version>/<Model>/`` (and
``DIR/fmus/3.0/cs/x86_64-linux/...`` for the FMI 3.0 builds, FMI 3.0's platform tuple) with

- ``<Model>.fmu``;
- ``<Model>_in.csv``: the inputs over time (``"time"`` first, one column per input; the FMU's
  default parameters apply, since the format has no parameter file);
- ``<Model>_ref.csv``: the reference result, the outputs at every ``StepSize`` as fmpy's
  co-simulation master computes them here with the inputs interpolated linearly;
- ``<Model>_ref.opt``: ``StartTime``, ``StopTime``, ``StepSize`` and ``RelTol``;
- ``README.md``: what the experiment is and what the FMU needs of its host.

A tool vendor or user runs each FMU in their own tool with those inputs and options and compares
with the reference (:func:`replay` does that with fmpy, and the tests use it).
"""

from __future__ import annotations

import csv
import shutil
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from fmpy import read_model_description, simulate_fmu

from orchestrator.exchange.experiment import Experiment

TOOL = "fchev-cosim"
PLATFORMS = {2: "linux64", 3: "x86_64-linux"}
"""The platform folder of each FMI version's layout."""
REL_TOL = 1e-4

EXPERIMENTS = [
    Experiment(
        "FuelCell",
        "current ramp 0 -> 250 A in 20 s, then held",
        30.0,
        0.01,
        {"i_fc_a": ([0.0, 20.0, 30.0], [0.0, 250.0, 250.0])},
        [],
        {},
    ),
    Experiment(
        "Battery",
        "40 A discharge for 10 min, 20 A charge for 5 min, from the default 70 % SOC",
        900.0,
        1.0,
        {"i_bat_a": ([0.0, 600.0, 600.0, 900.0], [40.0, 40.0, -20.0, -20.0])},
        [],
        {},
    ),
    Experiment(
        "Ultracapacitor",
        "40 A discharge for 10 s from 300 V, then rest",
        20.0,
        0.01,
        {
            "i_load_a": ([0.0, 10.0, 10.0, 20.0], [40.0, 40.0, 0.0, 0.0]),
            "i_fc_bus_a": ([0.0, 20.0], [0.0, 0.0]),
            "i_bat_bus_a": ([0.0, 20.0], [0.0, 0.0]),
        },
        [],
        {},
    ),
    Experiment(
        "DriveCycle",
        "the first 60 s of UDDS on a 300 V bus",
        60.0,
        0.1,
        {"v_bus_v": ([0.0, 60.0], [300.0, 300.0])},
        [],
        {},
    ),
    Experiment(
        "Converters",
        "the bus sags from 300 V to 296 V over 1 s, FC limit 40 A",
        5.0,
        0.01,
        {
            "v_bus_v": ([0.0, 1.0, 2.0, 5.0], [300.0, 300.0, 296.0, 296.0]),
            "v_fc_v": ([0.0, 5.0], [45.0, 45.0]),
            "v_bat_v": ([0.0, 5.0], [50.0, 50.0]),
            "i_fc_max_a": ([0.0, 5.0], [40.0, 40.0]),
            "i_bat_max_a": ([0.0, 5.0], [80.0, 80.0]),
            "i_bat_chg_max_a": ([0.0, 5.0], [20.0, 20.0]),
        },
        [],
        {},
    ),
    Experiment(
        "EMS",
        "a 2.5 kW load step at 10 s, battery at 65 % SOC",
        100.0,
        0.1,
        {
            "p_load_w": ([0.0, 10.0, 10.0, 100.0], [0.0, 0.0, 2500.0, 2500.0]),
            "soc_bat": ([0.0, 100.0], [0.65, 0.65]),
            "soc_uc": ([0.0, 100.0], [0.85, 0.85]),
            "v_fc_v": ([0.0, 100.0], [45.0, 45.0]),
            "v_bus_v": ([0.0, 100.0], [300.0, 300.0]),
        },
        [],
        {},
    ),
    Experiment(
        "StorageConverter",
        "bus-voltage mode: the storage 2.5 V below its 47.5 V reference for 1 s, then back",
        3.0,
        0.01,
        {
            "v_bus_v": ([0.0, 3.0], [300.0, 300.0]),
            "v_store_v": ([0.0, 1.0, 1.0, 3.0], [45.0, 45.0, 47.5, 47.5]),
        },
        [],
        {},
    ),
]


@dataclass(frozen=True)
class Options:
    start_time_s: float
    stop_time_s: float
    step_s: float
    rel_tol: float

    def write(self, path: Path) -> None:
        path.write_text(
            f"StartTime, {self.start_time_s!r}\nStopTime, {self.stop_time_s!r}\n"
            f"StepSize, {self.step_s!r}\nRelTol, {self.rel_tol!r}\n"
        )

    @classmethod
    def read(cls, path: Path) -> Options:
        values = {}
        for line in path.read_text().splitlines():
            if "," in line:
                key, value = (part.strip() for part in line.split(",", 1))
                values[key] = float(value)
        return cls(values["StartTime"], values["StopTime"], values["StepSize"], values["RelTol"])


def _write_csv(frame: pd.DataFrame, path: Path) -> None:
    """Comma-separated, names in double quotes, as the cross-check rules ask."""
    with open(path, "w", newline="") as f:
        writer = csv.writer(f, quoting=csv.QUOTE_NONNUMERIC)
        writer.writerow(list(frame.columns))
        writer.writerows(frame.itertuples(index=False, name=None))


def _read_csv(path: Path) -> np.ndarray:
    frame = pd.read_csv(path)
    return np.array(list(frame.itertuples(index=False, name=None)), dtype=[(c, float) for c in frame.columns])


def _inputs(experiment: Experiment) -> pd.DataFrame:
    """The input table: every breakpoint of every input, a time repeated where an input steps
    (the first row holds the value before the step, the second the value after it)."""
    counts: dict[float, int] = {}
    for ts, _ in experiment.inputs.values():
        for t in set(ts):
            counts[t] = max(counts.get(t, 0), ts.count(t))
    times = [t for t in sorted(counts) for _ in range(counts[t])]
    columns: dict[str, list[float]] = {"time": times}
    for name, (ts, vs) in experiment.inputs.items():
        column = []
        for k, t in enumerate(times):
            repeat = k - times.index(t)  # 0 for the first row at t
            matches = [j for j, tj in enumerate(ts) if tj == t]
            column.append(vs[matches[min(repeat, len(matches) - 1)]] if matches else float(np.interp(t, ts, vs)))
        columns[name] = column
    return pd.DataFrame(columns)


def _outputs(fmu: Path) -> list[str]:
    md = read_model_description(str(fmu))
    return [v.name for v in md.modelVariables if v.causality == "output"]


def simulate(fmu: Path, inputs: np.ndarray, options: Options) -> pd.DataFrame:
    result = simulate_fmu(
        str(fmu),
        start_time=options.start_time_s,
        stop_time=options.stop_time_s,
        step_size=options.step_s,
        output_interval=options.step_s,
        input=inputs,
        output=_outputs(fmu),
    )
    return pd.DataFrame({name: result[name].astype(float) for name in result.dtype.names})


def write_cross_check(fmu_dir: Path, out_dir: Path, version: str, fmi_version: int = 2) -> list[Path]:
    """Write the cross-check folders of every FMU of one FMI version (its FMUs in ``fmu_dir``);
    returns them."""
    folders = []
    for experiment in EXPERIMENTS:
        fmu = Path(fmu_dir) / f"{experiment.fmu}.fmu"
        platform = PLATFORMS[fmi_version]
        folder = Path(out_dir) / "fmus" / f"{fmi_version}.0" / "cs" / platform / TOOL / version / experiment.fmu
        folder.mkdir(parents=True, exist_ok=True)
        shutil.copy2(fmu, folder / fmu.name)
        inputs = _inputs(experiment)
        _write_csv(inputs, folder / f"{experiment.fmu}_in.csv")
        options = Options(0.0, experiment.stop_time_s, experiment.step_s, REL_TOL)
        options.write(folder / f"{experiment.fmu}_ref.opt")
        reference = simulate(fmu, _read_csv(folder / f"{experiment.fmu}_in.csv"), options)
        _write_csv(reference, folder / f"{experiment.fmu}_ref.csv")
        (folder / "README.md").write_text(_readme(experiment, list(inputs.columns[1:]), list(reference.columns[1:])))
        folders.append(folder)
    return folders


def _readme(experiment: Experiment, inputs: list[str], outputs: list[str]) -> str:
    return (
        f"# {experiment.fmu}\n\n{experiment.title}.\n\n"
        f"- Inputs (`{experiment.fmu}_in.csv`, linear between rows; a repeated time is a step): "
        f"{', '.join(inputs)}.\n"
        f"- Outputs compared (`{experiment.fmu}_ref.csv`): {', '.join(outputs)}.\n"
        f"- Options (`{experiment.fmu}_ref.opt`): start 0 s, stop {experiment.stop_time_s:g} s, "
        f"communication step {experiment.step_s:g} s, relative tolerance {REL_TOL:g}. Default parameters.\n"
        "- Reference computed with fmpy's co-simulation master on Linux x86-64.\n\n"
        "The FMU's model is standard-library Python: its native runtime binds, at instantiation, to "
        "the Python already in the host process, or to $FCHEV_FMU_PYTHON, or starts the interpreter "
        "the FMU carries (x86-64 Linux, glibc 2.35 or newer; nothing needs to be installed). See "
        "`resources/fmu_runtime.txt` inside the FMU.\n"
    )


def replay(folder: Path) -> dict[str, float]:
    """Run a cross-check folder's FMU with its inputs and options and compare with its reference:
    the largest difference of each output relative to that output's range (plus RelTol's floor)."""
    name = folder.name
    options = Options.read(folder / f"{name}_ref.opt")
    result = simulate(folder / f"{name}.fmu", _read_csv(folder / f"{name}_in.csv"), options)
    reference = pd.read_csv(folder / f"{name}_ref.csv")
    errors = {}
    for column in reference.columns[1:]:
        expected = reference[column].to_numpy()
        actual = np.interp(reference["time"], result["time"], result[column])
        scale = max(float(np.ptp(expected)), float(np.abs(expected).max()), 1e-12)
        errors[column] = float(np.abs(actual - expected).max() / scale)
    return errors
