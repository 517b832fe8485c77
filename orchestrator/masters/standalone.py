"""Each FMU run alone with fmpy: the quick check that a built FMU behaves as its datasheet says.

``python -m orchestrator standalone --out DIR`` builds the FMUs, runs the experiments below, writes
one CSV per experiment into DIR and prints a short summary.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from fmpy import simulate_fmu


@dataclass(frozen=True)
class Experiment:
    fmu: str
    title: str
    stop_time_s: float
    step_s: float
    inputs: dict[str, tuple[list[float], list[float]]]
    outputs: list[str]
    start_values: dict[str, float]


EXPERIMENTS = [
    Experiment("FuelCell", "current ramp 0 -> 250 A in 20 s, then held", 30.0, 0.01,
               {"i_fc_a": ([0.0, 20.0, 30.0], [0.0, 250.0, 250.0])},
               ["i_fc_a", "v_fc_v", "p_fc_w", "h2_flow_lpm", "h2_used_g", "efficiency"], {}),
    Experiment("Battery", "40 A constant-current discharge from full charge", 3800.0, 1.0,
               {"i_bat_a": ([0.0, 3800.0], [40.0, 40.0])},
               ["i_bat_a", "v_bat_v", "soc", "it_ah"], {"soc_init": 1.0}),
    Experiment("Ultracapacitor", "40 A discharge for 10 s from 300 V, then rest", 20.0, 0.01,
               {"i_load_a": ([0.0, 9.999, 10.0, 20.0], [40.0, 40.0, 0.0, 0.0]),
                "i_fc_bus_a": ([0.0, 20.0], [0.0, 0.0]), "i_bat_bus_a": ([0.0, 20.0], [0.0, 0.0])},
               ["i_uc_a", "v_bus_v", "soc"], {}),
]


def _input_table(inputs: dict[str, tuple[list[float], list[float]]]) -> np.ndarray:
    times = sorted({t for ts, _ in inputs.values() for t in ts})
    columns = {name: np.interp(times, ts, vs) for name, (ts, vs) in inputs.items()}
    dtype = [("time", float)] + [(name, float) for name in inputs]
    return np.array(list(zip(times, *columns.values(), strict=True)), dtype=dtype)


def run_experiment(fmu_path: Path, experiment: Experiment) -> pd.DataFrame:
    inputs = _input_table(experiment.inputs)
    outputs = [o for o in experiment.outputs if o not in experiment.inputs]
    result = simulate_fmu(str(fmu_path), stop_time=experiment.stop_time_s,
                          step_size=experiment.step_s, output_interval=experiment.step_s,
                          input=inputs, output=outputs, start_values=experiment.start_values)
    frame = pd.DataFrame({name: result[name] for name in result.dtype.names})
    for name in experiment.inputs:
        frame.insert(1, name, np.interp(frame["time"], inputs["time"], inputs[name]))
    return frame


def summarise(experiment: Experiment, frame: pd.DataFrame) -> str:
    last = frame.iloc[-1]
    if experiment.fmu == "FuelCell":
        return (f"at {last.i_fc_a:.0f} A: {last.v_fc_v:.2f} V, {last.p_fc_w / 1e3:.2f} kW, "
                f"H2 {last.h2_flow_lpm:.1f} l/min, efficiency {last.efficiency:.3f}, "
                f"H2 used {last.h2_used_g:.2f} g")
    if experiment.fmu == "Battery":
        cut = frame[frame.v_bat_v < 36.0]
        if cut.empty:
            return f"did not reach cut-off; {last.v_bat_v:.2f} V at SOC {last.soc:.3f}"
        first = cut.iloc[0]
        return (f"cut-off 36 V reached after {first.time / 60:.1f} min, {first.it_ah:.2f} Ah "
                f"delivered (rated 40 Ah)")
    at_10 = frame.iloc[(frame.time - 10.0).abs().argmin()]
    return (f"{frame.v_bus_v.iloc[0]:.1f} V -> {at_10.v_bus_v:.1f} V after 10 s at 40 A, "
            f"{last.v_bus_v:.1f} V at rest; SOC {frame.soc.iloc[0]:.3f} -> {last.soc:.3f}")


def run_all(fmu_dir: Path, out_dir: Path) -> list[str]:
    out_dir.mkdir(parents=True, exist_ok=True)
    lines = []
    for experiment in EXPERIMENTS:
        frame = run_experiment(fmu_dir / f"{experiment.fmu}.fmu", experiment)
        csv = out_dir / f"{experiment.fmu}.csv"
        frame.to_csv(csv, index=False)
        lines.append(f"{experiment.fmu}: {experiment.title}\n    {summarise(experiment, frame)}"
                     f"\n    -> {csv}")
    return lines
