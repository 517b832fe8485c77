"""Cost of the component FMUs: build time, and one communication step under fmpy beside a
direct call of the same physics (ratio measured in the same run).

    python benchmarks/bench_components.py [--steps N] [--repeats R]

An FMU step is ``setReal(inputs) + doStep + getReal(outputs)`` through fmpy's ``FMU2Slave``;
the direct call is ``model.step(state, ...)`` plus ``model.outputs(state, ...)`` on the same
component class the FMU wraps.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from record import figure  # noqa: E402  (benchmarks/record.py)

from components.battery import Battery  # noqa: E402
from components.converters import ConverterInputs, ConverterPair  # noqa: E402
from components.drive_cycle import load_cycle  # noqa: E402
from components.ems.fuzzy import FuzzySurface, load_system  # noqa: E402
from components.ems.strategies import EnergyManager  # noqa: E402
from components.fuel_cell import FuelCell  # noqa: E402
from components.ultracapacitor import Ultracapacitor  # noqa: E402
from components.vehicle import LoadProfile, load_vehicle  # noqa: E402
from orchestrator.exchange.build import build_all  # noqa: E402
from orchestrator.masters.fmu_instance import FmuInstance  # noqa: E402

DT = 0.01
CASES = {
    "FuelCell": ({"i_fc_a": 150.0}, ["v_fc_v", "p_fc_w", "h2_flow_lpm", "h2_used_g", "efficiency"]),
    "Battery": ({"i_bat_a": 20.0}, ["v_bat_v", "soc", "p_bat_w"]),
    "Ultracapacitor": ({"i_load_a": 30.0, "i_fc_bus_a": 20.0, "i_bat_bus_a": 5.0}, ["v_bus_v", "i_uc_a", "soc"]),
    "DriveCycle": ({"v_bus_v": 299.0}, ["p_load_w", "i_load_a", "speed_mps"]),
    "Converters": (
        {
            "v_bus_v": 299.0,
            "v_fc_v": 45.0,
            "v_bat_v": 50.0,
            "i_fc_max_a": 40.0,
            "i_bat_max_a": 80.0,
            "i_bat_chg_max_a": 20.0,
        },
        ["i_fc_a", "i_bat_a", "i_fc_bus_a", "i_bat_bus_a", "d_fc", "d_bat_boost", "d_bat_buck"],
    ),
    "EMS": (
        {"p_load_w": 2500.0, "soc_bat": 0.7, "soc_uc": 0.85, "v_fc_v": 45.0, "v_bus_v": 299.0},
        ["p_fc_ref_w", "i_fc_max_a", "i_bat_max_a", "i_bat_chg_max_a"],
    ),
}


def fmu_step_us(fmu_path: Path, name: str, steps: int) -> float:
    inputs, outputs = CASES[name]
    with FmuInstance(fmu_path, name.lower(), logging_on=False) as fmu:
        fmu.initialize()
        slave = fmu.slave
        in_vrs = [fmu.vr(n) for n in inputs]
        in_vals = list(inputs.values())
        out_vrs = [fmu.vr(n) for n in outputs]
        t = 0.0
        start = time.perf_counter()
        for _ in range(steps):
            slave.setReal(in_vrs, in_vals)
            slave.doStep(t, DT)
            slave.getReal(out_vrs)
            t += DT
        return (time.perf_counter() - start) / steps * 1e6


def direct_step_us(name: str, steps: int) -> float:
    if name == "FuelCell":
        model = FuelCell()
        state = model.initial_state()

        def one():
            model.step(state, 150.0, DT)
            model.outputs(state, 150.0)
    elif name == "Battery":
        model = Battery()
        state = model.initial_state()

        def one():
            model.step(state, 20.0, DT)
            model.outputs(state, 20.0)
    elif name == "Ultracapacitor":
        model = Ultracapacitor()
        state = model.initial_state()

        def one():
            i = model.node_current(30.0, 20.0, 5.0)
            model.step(state, i, DT)
            model.outputs(state, i)
    elif name == "DriveCycle":
        profile = LoadProfile(load_cycle("udds"), load_vehicle("thesis"))
        clock = [0.0]

        def one():
            t = clock[0] = (clock[0] + DT) % 1369.0
            profile.mean_power_w(t, t + DT) / 299.0
            profile.speed_mps(t)
    elif name == "Converters":
        model = ConverterPair()
        state = model.initial_state()
        inputs = ConverterInputs(299.0, 45.0, 50.0, 40.0, 80.0, 20.0)

        def one():
            inputs.validate()
            model.step(state, inputs, DT)
    else:
        model = EnergyManager()
        state = model.initial_state(2500.0, 0.7)

        def one():
            model.step(state, 2500.0, 0.7, DT)
            model.outputs(state, 0.7, 45.0)

    start = time.perf_counter()
    for _ in range(steps):
        one()
    return (time.perf_counter() - start) / steps * 1e6


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=20000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()

    with tempfile.TemporaryDirectory() as tmp:
        build_times = []
        for k in range(args.repeats):
            start = time.perf_counter()
            build_all(Path(tmp) / f"b{k}")
            build_times.append(time.perf_counter() - start)
        fmu_dir = Path(tmp) / "b0"
        print(
            f"build of all FMUs ({len(CASES)}): first (cold, with imports) "
            f"{build_times[0]:.3f} s; median {statistics.median(build_times):.3f} s over "
            f"{args.repeats} builds"
        )
        figure("build of all FMUs, median", statistics.median(build_times), "s", first_cold_s=build_times[0])
        print(f"{'FMU':16s} {'FMU step us':>12s} {'direct us':>10s} {'ratio':>7s}")
        for name in CASES:
            fmu_us = statistics.median(
                fmu_step_us(fmu_dir / f"{name}.fmu", name, args.steps) for _ in range(args.repeats)
            )
            direct_us = statistics.median(direct_step_us(name, args.steps) for _ in range(args.repeats))
            print(f"{name:16s} {fmu_us:12.2f} {direct_us:10.2f} {fmu_us / direct_us:7.2f}")
            figure(f"{name} step through FMI", fmu_us, "us", direct_us=direct_us, ratio=fmu_us / direct_us)

    system = load_system()
    start = time.perf_counter()
    surface = FuzzySurface(system)
    build_s = time.perf_counter() - start
    points = [(0.3 + 0.0004 * k, -2000.0 + 7.0 * k) for k in range(1000)]
    start = time.perf_counter()
    for soc, p in points * 20:
        surface(soc, p)
    surface_us = (time.perf_counter() - start) / (20 * len(points)) * 1e6
    start = time.perf_counter()
    for soc, p in points:
        system.evaluate(soc, p)
    direct_us = (time.perf_counter() - start) / len(points) * 1e6
    worst = max(abs(surface(s, p) - system.evaluate(s, p)) for s, p in points)
    figure("fuzzy surface evaluation", surface_us, "us", direct_mamdani_us=direct_us, largest_difference_w=worst)
    print(
        f"fuzzy controller: tabulated surface {surface_us:.2f} us per evaluation, direct Mamdani "
        f"{direct_us:.1f} us (ratio {direct_us / surface_us:.0f}); surface built in {build_s:.2f} s; "
        f"largest difference {worst:.2f} W on these points"
    )


if __name__ == "__main__":
    main()
