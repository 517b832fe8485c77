"""This project's master against libcosim on the same ``.ssp``: run both, compare step by step.

Each master runs in a child process of its own (``python -m orchestrator run --ssp`` and
``python -m orchestrator libcosim``): libcosim may abort its process when an FMU fails, and two
masters in one interpreter would load two copies of every FMU's runtime. Both write their
per-step signals to ``steps.parquet``; the comparison aligns them on the step index.

With ``algorithm="jacobi"`` and no algebraic-loop iteration our master uses libcosim's scheme
(every instance steps from the outputs at the start of the step; multi-rate outputs handed on at
the end of the longer step), so the two must agree to rounding. The default Gauss-Seidel scheme
with one bus exchange per step differs from it by the scheme's own error.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from orchestrator.exchange.ssp import read_experiment

COMPARED = ("ultracapacitor.v_bus_v", "battery.soc", "ultracapacitor.soc", "fuel_cell.h2_used_g",
            "fuel_cell.h2_flow_lpm", "converters.i_fc_a", "converters.i_bat_a", "drive_cycle.i_load_a")


class CrosscheckError(RuntimeError):
    """One of the masters failed; the message names it and carries the end of its error output."""


def differences(ours: pd.DataFrame, theirs: pd.DataFrame, step_s: float,
                columns: tuple[str, ...] = COMPARED) -> dict:
    """Largest and RMS difference per signal over the steps both recorded, the time of the
    largest, and the relative difference of the hydrogen used at the end."""
    a = ours.assign(step=(ours["time"] / step_s).round().astype(int)).set_index("step")
    b = theirs.assign(step=(theirs["time"] / step_s).round().astype(int)).set_index("step")
    common = a.index.intersection(b.index)
    if len(common) == 0:
        raise CrosscheckError("the two runs have no step in common")
    a, b = a.loc[common], b.loc[common]
    result = {"steps_compared": int(len(common)), "until_s": float(a["time"].iloc[-1]), "signals": {}}
    for column in columns:
        d = (a[column] - b[column]).to_numpy()
        k = int(np.abs(d).argmax())
        result["signals"][column] = {"max_abs": float(abs(d[k])), "at_s": float(a["time"].iloc[k]),
                                     "rms": float(np.sqrt(np.mean(d * d)))}
    h2_ours, h2_theirs = float(a["fuel_cell.h2_used_g"].iloc[-1]), float(b["fuel_cell.h2_used_g"].iloc[-1])
    result["h2_used_g"] = {"ours": h2_ours, "libcosim": h2_theirs,
                           "relative": h2_ours / h2_theirs - 1 if h2_theirs > 0 else 0.0}
    return result


def _child(label: str, argv: list[str]) -> None:
    done = subprocess.run([sys.executable, "-m", "orchestrator", *argv], capture_output=True, text=True)
    if done.returncode != 0:
        how = (f"was killed by signal {-done.returncode}" if done.returncode < 0
               else f"exited with status {done.returncode}")
        lines = [line.rsplit("\r", 1)[-1] for line in (done.stderr or done.stdout).strip().splitlines()]
        tail = "\n".join(line for line in lines[-8:] if line.strip())  # progress-bar redraws dropped
        raise CrosscheckError(f"{label} {how}:\n{tail}")


def compare_masters(ssp: str | Path, out_dir: str | Path, stop_time_s: float,
                    algorithm: str = "gauss_seidel", algebraic_iterations: int = 1,
                    step_s: float | None = None) -> dict:
    """Run ``ssp`` for ``stop_time_s`` in both masters (results under ``out_dir/ours`` and
    ``out_dir/libcosim``) and write ``out_dir/comparison.json`` and ``comparison.md``."""
    ssp, out_dir = Path(ssp).resolve(), Path(out_dir)
    read_experiment(ssp)  # a missing or broken file is named here, before either master starts
    out_dir.mkdir(parents=True, exist_ok=True)
    common = ["--ssp", str(ssp), "--stop-time", repr(float(stop_time_s))]
    if step_s is not None:
        common += ["--step", repr(float(step_s))]
    ours_dir, theirs_dir = out_dir / "ours", out_dir / "libcosim"
    _child("our master", ["run", *common, "--algorithm", algorithm, "--algebraic-iterations",
                          str(algebraic_iterations), "--out", str(ours_dir)])
    _child("libcosim", ["libcosim", *common, "--out", str(theirs_dir)])
    ours_summary = json.loads((ours_dir / "summary.json").read_text())
    theirs_summary = json.loads((theirs_dir / "summary.json").read_text())
    step = ours_summary["config"]["step_s"]
    result = differences(pd.read_parquet(ours_dir / "steps.parquet"),
                         pd.read_parquet(theirs_dir / "steps.parquet"), step)
    result.update(ssp=str(ssp), step_s=step, algorithm=algorithm, algebraic_iterations=algebraic_iterations,
                  wall_time_s={"ours": ours_summary["run_wall_time_s"], "libcosim": theirs_summary["run_wall_time_s"]},
                  load_time_s={"libcosim": theirs_summary["load_time_s"]},
                  claims_hold={"ours": ours_summary["all_claims_hold"], "libcosim": theirs_summary["all_claims_hold"]})
    result["wall_time_ratio"] = result["wall_time_s"]["libcosim"] / result["wall_time_s"]["ours"]
    (out_dir / "comparison.json").write_text(json.dumps(result, indent=2))
    (out_dir / "comparison.md").write_text(comparison_markdown(result))
    return result


def comparison_markdown(result: dict) -> str:
    lines = [f"# Our master against libcosim on {Path(result['ssp']).name}", "",
             f"{result['steps_compared']} steps of {result['step_s'] * 1e3:g} ms compared "
             f"(to {result['until_s']:g} s); our master: {result['algorithm']}, "
             f"{result['algebraic_iterations']} bus exchange(s) per step.", "",
             "| signal | largest difference | at | RMS difference |", "|---|---|---|---|"]
    for name, d in result["signals"].items():
        lines.append(f"| {name} | {d['max_abs']:.3g} | {d['at_s']:g} s | {d['rms']:.3g} |")
    h2, wall = result["h2_used_g"], result["wall_time_s"]
    lines += ["", f"Hydrogen used: {h2['ours']:.6g} g (ours) and {h2['libcosim']:.6g} g (libcosim), "
                  f"relative difference {h2['relative']:.3g}.",
              f"Wall time of the stepping loop, per-step recording included: ours {wall['ours']:.2f} s, "
              f"libcosim {wall['libcosim']:.2f} s (ratio {result['wall_time_ratio']:.2f}).",
              f"All claims hold: ours {result['claims_hold']['ours']}, libcosim {result['claims_hold']['libcosim']}.",
              ""]
    return "\n".join(lines)
