"""Run the Reference FMUs' ``fmusim`` on every folder of a cross-check tree and compare its
results with the references.

    python3 -m orchestrator cross-check --out cross-check
    python3 tools/fmusim_check.py /path/to/fmusim cross-check

Each FMU runs twice from a plain environment (PATH=/usr/bin:/bin and HOME only): once with its
inputs and options, the outputs compared with ``<Model>_ref.csv`` (largest difference relative to
each output's range), and once with ``--log-fmi-calls``, counting the calls that did not return OK.
``fmusim`` is not shipped with the project: tag v0.0.39 of modelica/Reference-FMUs reads FMI 2.0
and 3.0 and builds with zlib 1.3.1, libxml2 2.14.1 and CVODE 7.3.0 (``tools/build_fmusim.sh``).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

CALL_LOG_TIMEOUT_S = 120


def _options(folder: Path) -> dict[str, str]:
    lines = (folder / f"{folder.name}_ref.opt").read_text().splitlines()
    return dict((part.strip() for part in line.split(",", 1)) for line in lines if "," in line)


def _worst(reference: pd.DataFrame, result: pd.DataFrame) -> tuple[float, str]:
    worst, where = 0.0, ""
    for column in reference.columns[1:]:
        if column not in result.columns:
            return float("inf"), f"{column} missing"
        expected = reference[column].astype(float).to_numpy()
        actual = np.interp(reference["time"], result["time"], result[column].astype(float))
        scale = max(float(np.ptp(expected)), float(np.abs(expected).max()), 1e-12)
        error = float(np.abs(actual - expected).max() / scale)
        if error > worst:
            worst, where = error, column
    return worst, where


def check(fmusim: Path, tree: Path) -> list[str]:
    env = {"PATH": "/usr/bin:/bin", "HOME": os.environ.get("HOME", "/root")}
    lines = [
        "| FMI | FMU | fmusim | outputs: largest relative difference | FMI calls | not OK |",
        "|---|---|---|---|---|---|",
    ]
    with tempfile.TemporaryDirectory(prefix="fmusim_") as tmp:
        for fmu in sorted(tree.glob("fmus/*/cs/*/*/*/*/*.fmu")):
            folder, name = fmu.parent, fmu.stem
            version = fmu.relative_to(tree).parts[1]
            opts = _options(folder)
            common = [str(fmusim), "--interface-type", "cs", "--stop-time", opts["StopTime"]]
            common += ["--output-interval", opts["StepSize"], "--input-file", str(folder / f"{name}_in.csv")]
            out, calls = Path(tmp) / f"{version}_{name}.csv", Path(tmp) / f"{version}_{name}_calls.txt"
            command = [*common, "--output-file", str(out), str(fmu)]
            ran = subprocess.run(command, env=env, capture_output=True, text=True)
            if out.is_file():
                worst, where = _worst(pd.read_csv(folder / f"{name}_ref.csv"), pd.read_csv(out))
            else:
                worst, where = float("nan"), ran.stderr.strip()[-200:]
            try:
                subprocess.run(
                    [*common, "--output-file", os.devnull, "--log-fmi-calls", "--fmi-log-file", str(calls), str(fmu)],
                    env=env,
                    capture_output=True,
                    timeout=CALL_LOG_TIMEOUT_S,
                )
                logged = calls.read_text().splitlines()
                counted = f"{len(logged)} | {sum('-> OK' not in line for line in logged)}"
            except subprocess.TimeoutExpired:
                counted = f"fmusim did not finish in {CALL_LOG_TIMEOUT_S} s | -"
            lines.append(f"| {version} | {name} | exit {ran.returncode} | {worst:.2g} ({where}) | {counted} |")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("fmusim", type=Path)
    parser.add_argument("tree", type=Path, help="the folder written by `python3 -m orchestrator cross-check --out`")
    args = parser.parse_args(argv)
    if not args.fmusim.is_file():
        print(f"error: fmusim {args.fmusim} not found", file=sys.stderr)
        return 2
    if not any(args.tree.glob("fmus/*/cs/*/*/*/*/*.fmu")):
        print(f"error: {args.tree} holds no cross-check folders (fmus/<version>/cs/...)", file=sys.stderr)
        return 2
    print("\n".join(check(args.fmusim, args.tree)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
