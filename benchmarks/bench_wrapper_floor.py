"""What the six Python slaves cost a communication step with physics that costs nothing: the floor
under the stepping loop that faster models alone cannot go below.

    python benchmarks/bench_wrapper_floor.py [--steps N] [--repeats R] [--fmu-dir DIR]

Each FMU of the vehicle is extracted and its slave made through the runtime's Python side
(``fmus/native/runtime_helper.py``), and stepped as the native runtime steps it in step mode: one
``set_real`` of all its Real inputs, ``do_step``, one ``get_real`` of all its Real outputs, at its
own period (the EMS every second step), given the inputs the vehicle gave it at each step of a
whole UDDS, from a new slave each repeat. Timed twice: with its model, and with every method of
its model answered by the value that method returned on one step in mid-cycle (the model's step
then costs a call; the wrapper's checks, publishing and entry points run as always). The crossings from C into
Python are in neither figure (the C loop and its crossings are about a tenth of the loop,
docs/cosimulation.md).
"""

from __future__ import annotations

import argparse
import importlib.util
import sys
import tempfile
import time
import zipfile
from pathlib import Path

import pandas as pd
from record import calibration_s, figure, udds_in_child  # benchmarks/record.py

from orchestrator.exchange.build import DEFAULT_OUT, ensure_built
from orchestrator.masters.master import DEFAULT_STEP_S

HELPER = Path(__file__).resolve().parents[1] / "fmus" / "native" / "runtime_helper.py"
MODEL_ATTRIBUTES = ("model", "profile")
"""Where a wrapper keeps its physics (the drive cycle's is its load profile)."""
LOOP_TARGET_US = 36.0
"""The stepping loop's target per step at the default step (the UDDS loop in 1.0 s)."""


def runtime_helper():
    spec = importlib.util.spec_from_file_location("_bench_runtime_helper", HELPER)
    helper = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(helper)
    return helper


class Recording:
    """Passes every call to the model through and keeps what each method last returned."""

    def __init__(self, model):
        self._model = model
        self.returned: dict[str, object] = {}

    def __getattr__(self, name):
        value = getattr(self._model, name)
        if not callable(value):
            return value

        def call(*args, **kwargs):
            result = self.returned[name] = value(*args, **kwargs)
            return result

        return call


class Answered:
    """The model with each method that was called answered by its recorded value."""

    def __init__(self, model, returned: dict[str, object]):
        self._model = model
        for name, value in returned.items():
            setattr(self, name, lambda *args, _value=value, **kwargs: _value)

    def __getattr__(self, name):
        return getattr(self._model, name)


def input_trace(folder: Path) -> pd.DataFrame:
    """Every connected output of the vehicle at each step of a whole UDDS (``instance.variable``
    columns): the inputs each FMU was given, to give it again. Run in a child process: the first
    FMU a process loads gives every later one its ``fchev_fmu`` package (compiled or not), and
    this process is to load only the FMUs it times."""
    path = folder / "trace.parquet"
    fmus = ensure_built(DEFAULT_OUT)[0].parent
    udds_in_child(fmus, path)
    return pd.read_parquet(path)


def new_slave(helper, folder: Path, name: str):
    slave = helper.create_slave(str(folder / "resources"), name, False)
    slave.enter_initialization_mode()
    slave.exit_initialization_mode()
    return slave


def time_slave(make, inputs: tuple, rows: list, outputs: tuple, step_s: float, repeats: int, answered=None) -> float:
    """Best time per step (µs) of set_real + do_step + get_real over ``rows`` (the inputs' values
    of each step), each repeat from a new slave; with the model's methods ``answered`` if given."""
    best = float("inf")
    for _ in range(repeats):
        slave = make()
        if answered is not None:
            attribute, returned = answered
            setattr(slave, attribute, Answered(getattr(slave, attribute), returned))
        t = 0.0
        start = time.perf_counter()
        for values in rows:
            slave.set_real(inputs, values)
            slave.do_step(t, step_s)
            slave.get_real(outputs)
            t += step_s
        best = min(best, (time.perf_counter() - start) / len(rows))
    return 1e6 * best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, help="the first N steps of UDDS (default: all of it)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--fmu-dir", type=Path, help="FMUs to time (default: those run uses, built when stale)")
    args = parser.parse_args()
    if (args.steps is not None and args.steps < 1) or args.repeats < 1:
        parser.error("--steps and --repeats must be at least 1")
    from orchestrator.system import vehicle_system

    fmu_dir = args.fmu_dir or ensure_built(DEFAULT_OUT)[0].parent
    system = vehicle_system("udds")
    missing = [c.fmu for c in system.components if not (fmu_dir / f"{c.fmu}.fmu").is_file()]
    if missing:
        parser.error(f"--fmu-dir {fmu_dir}: no {', '.join(f'{m}.fmu' for m in missing)} there")
    with tempfile.TemporaryDirectory() as tmp:
        trace = input_trace(Path(tmp))
    if args.steps is not None:
        trace = trace.iloc[: args.steps + 1]
    helper = runtime_helper()
    calibration = calibration_s()
    steps = len(trace) - 1
    print(
        f"default step {DEFAULT_STEP_S} s; calibration {calibration:.3f} s; {steps} steps of UDDS, "
        f"best of {args.repeats}"
    )
    print(f"{'FMU':<16} {'with model':>12} {'wrapper only':>14}  (us per step)")
    totals = [0.0, 0.0]
    with tempfile.TemporaryDirectory() as tmp:
        for component in system.components:
            folder = Path(tmp) / component.name
            zipfile.ZipFile(fmu_dir / f"{component.fmu}.fmu").extractall(folder)

            def make(folder=folder, name=component.name):
                return new_slave(helper, folder, name)

            slave = make()
            reals = {v.name: vr for vr, v in slave.vars.items() if type(v).__name__ == "Real"}
            wired = [
                (reals[name.split(".", 1)[1]], source)
                for name, source in system.connections.items()
                if name.startswith(component.name + ".")
            ]
            inputs = tuple(vr for vr, _ in wired)
            multiple = component.multiple_at(DEFAULT_STEP_S)
            # the values set before each step: those at its start
            rows = trace[[source for _, source in wired]].to_numpy()[:-1:multiple].tolist()
            outputs = tuple(vr for vr, v in slave.vars.items() if v.causality.name == "output" and vr in reals.values())
            attribute = next(a for a in MODEL_ATTRIBUTES if getattr(slave, a, None) is not None)
            model_file = Path(sys.modules[type(getattr(slave, attribute)).__module__].__file__).name
            recording = Recording(getattr(slave, attribute))
            setattr(slave, attribute, recording)
            slave.set_real(inputs, rows[len(rows) // 2])
            slave.do_step(0.0, multiple * DEFAULT_STEP_S)  # what the model returns, for the second timing
            io = (inputs, rows, outputs, multiple * DEFAULT_STEP_S, args.repeats)
            with_model = time_slave(make, *io)
            floor = time_slave(make, *io, answered=(attribute, recording.returned))
            totals[0] += with_model / multiple
            totals[1] += floor / multiple
            figure(f"{component.fmu} step, with its model", with_model, "us", every_n_steps=multiple)
            figure(f"{component.fmu} step, wrapper only", floor, "us", every_n_steps=multiple)
            every = f"  (stepped every {multiple} steps)" if multiple > 1 else ""
            print(f"{component.fmu:<16} {with_model:>12.2f} {floor:>14.2f}  {model_file}{every}")
    print(f"{'a vehicle step':<16} {totals[0]:>12.2f} {totals[1]:>14.2f}  (each FMU by how often it steps)")
    share = totals[1] / LOOP_TARGET_US
    print(f"the loop's target: {LOOP_TARGET_US:g} us per step; the wrappers alone: x{share:.2f} of it")
    figure("six slaves a step, with their models", totals[0], "us")
    figure("six slaves a step, wrappers only", totals[1], "us", target=f"<= {LOOP_TARGET_US:g} (the loop's)")


if __name__ == "__main__":
    main()
