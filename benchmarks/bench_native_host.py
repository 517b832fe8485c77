"""The FMUs' runtime: load time in a C host, and the cost of one call against pythonfmu's runtime.

    python benchmarks/bench_native_host.py [--calls N]

1. Each FMU in the C host the tests use, started with a plain environment (PATH=/usr/bin:/bin,
   HOME): dlopen + fmi2Instantiate, which includes starting the interpreter recorded at build.
2. In this Python process, through fmpy's ctypes functions with pre-built arguments: the median
   cost of fmi2SetReal (the FMU's inputs), fmi2DoStep and fmi2GetReal (its outputs) with this
   project's runtime and with pythonfmu 0.7's C++ runtime (the same FMU with pythonfmu's Linux
   library put back), measured alternately in one run; the ratio is pythonfmu's over ours.
"""

import argparse
import ctypes
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import zipfile
from pathlib import Path

from fmpy import read_model_description

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from record import figure, write_if_asked  # noqa: E402  (benchmarks/record.py)

from orchestrator.exchange.build import DEFAULT_OUT, ensure_built  # noqa: E402

CASES = {
    "FuelCell": ("i_fc_a", 100.0, "v_fc_v"),
    "Battery": ("i_bat_a", 20.0, "soc"),
    "Ultracapacitor": ("i_load_a", 40.0, "v_bus_v"),
    "DriveCycle": ("v_bus_v", 300.0, "speed_mps"),
    "Converters": ("v_bus_v", 299.0, "i_bat_a"),
    "EMS": ("p_load_w", 2000.0, "p_fc_ref_w"),
}


def call_costs_us(folder: Path, name: str, calls: int) -> dict[str, float]:
    """Median µs of fmi2SetReal / fmi2DoStep / fmi2GetReal on an extracted FMU, in this process."""
    from fmpy.fmi2 import FMU2Slave

    md = read_model_description(str(folder / "modelDescription.xml"))
    inputs = [v.valueReference for v in md.modelVariables if v.causality == "input"]
    outputs = [v.valueReference for v in md.modelVariables if v.causality == "output" and v.type == "Real"]
    values = {v.valueReference: float(v.start or 0.0) for v in md.modelVariables if v.causality == "input"}
    slave = FMU2Slave(
        guid=md.guid,
        unzipDirectory=str(folder),
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName=f"bench_{folder.name}",
    )
    slave.instantiate(loggingOn=False)
    slave.setupExperiment(startTime=0.0)
    slave.enterInitializationMode()
    slave.exitInitializationMode()
    dll, component = slave.dll, ctypes.c_void_p(slave.component)
    set_real, do_step, get_real = dll["fmi2SetReal"], dll["fmi2DoStep"], dll["fmi2GetReal"]  # untyped
    in_vr = (ctypes.c_uint * len(inputs))(*inputs)
    in_values = (ctypes.c_double * len(inputs))(*[values[v] for v in inputs])
    out_vr = (ctypes.c_uint * len(outputs))(*outputs)
    out_values = (ctypes.c_double * len(outputs))()
    n_in, n_out = ctypes.c_size_t(len(inputs)), ctypes.c_size_t(len(outputs))
    h = 1e-3
    timing = {"fmi2SetReal": [], "fmi2DoStep": [], "fmi2GetReal": []}
    for k in range(calls):
        t0 = time.perf_counter()
        set_real(component, in_vr, n_in, in_values)
        t1 = time.perf_counter()
        do_step(component, ctypes.c_double(k * h), ctypes.c_double(h), 1)
        t2 = time.perf_counter()
        get_real(component, out_vr, n_out, out_values)
        t3 = time.perf_counter()
        timing["fmi2SetReal"].append(t1 - t0)
        timing["fmi2DoStep"].append(t2 - t1)
        timing["fmi2GetReal"].append(t3 - t2)
    return {call: 1e6 * statistics.median(samples) for call, samples in timing.items()}


def with_pythonfmu_runtime(folder: Path, name: str) -> Path:
    """A copy of an extracted FMU with pythonfmu's own Linux library as its binary."""
    import pythonfmu

    copy = folder.with_name(folder.name + "_pythonfmu")
    shutil.copytree(folder, copy)
    original = Path(pythonfmu.__file__).parent / "resources" / "binaries" / "linux64" / "libpythonfmu-export.so"
    shutil.copy2(original, copy / "binaries" / "linux64" / f"{name}.so")
    return copy


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=5000)
    args = parser.parse_args()
    ensure_built(DEFAULT_OUT)
    with tempfile.TemporaryDirectory() as tmp:
        exe = Path(tmp) / "c_host"
        subprocess.run(
            [shutil.which("gcc"), "-O1", "-o", str(exe), str(REPO / "tests/fmus/native/c_host.c"), "-ldl"], check=True
        )
        print(f"{'FMU':16s} {'load s':>8s} {'output after 1 s':>18s}")
        for name, (first_input, value_in, output) in CASES.items():
            folder = Path(tmp) / name
            with zipfile.ZipFile(DEFAULT_OUT / f"{name}.fmu") as z:
                z.extractall(folder)
            md = read_model_description(str(DEFAULT_OUT / f"{name}.fmu"))
            vr = {v.name: v.valueReference for v in md.modelVariables}
            library = folder / "binaries/linux64" / f"{name}.so"
            proc = subprocess.run(
                [
                    str(exe),
                    str(library),
                    md.guid,
                    (folder / "resources").as_uri(),
                    str(vr[first_input]),
                    str(value_in),
                    str(vr[output]),
                    "100",
                    "0.01",
                ],
                capture_output=True,
                text=True,
                env={"PATH": "/usr/bin:/bin", "HOME": os.environ.get("HOME", "/root")},
            )
            value, _, load_s = proc.stdout.split() if proc.returncode == 0 else ("failed", "", "nan")
            print(f"{name:16s} {float(load_s):8.3f} {output + ' = ' + value:>18s}")
            figure(f"{name} load in a C host", float(load_s), "s", output=output, output_value=value)

        print(f"\none call in a Python host (µs, median of {args.calls}; pythonfmu's runtime / ours)")
        print(
            f"{'FMU':16s} "
            + " ".join(
                f"{c + ' ours':>17s} {'pythonfmu':>9s} {'ratio':>5s}"
                for c in ("fmi2SetReal", "fmi2DoStep", "fmi2GetReal")
            )
        )
        for name in CASES:
            ours_dir = Path(tmp) / name
            theirs_dir = with_pythonfmu_runtime(ours_dir, name)
            ours = call_costs_us(ours_dir, name, args.calls)
            theirs = call_costs_us(theirs_dir, name, args.calls)
            print(
                f"{name:16s} " + " ".join(f"{ours[c]:17.2f} {theirs[c]:9.2f} {theirs[c] / ours[c]:5.2f}" for c in ours)
            )
            for call in ours:
                figure(f"{name} {call}", ours[call], "us", pythonfmu_us=theirs[call])
    sys.stdout.flush()
    write_if_asked()
    os._exit(0)  # pythonfmu's runtime corrupts the heap at exit (see FMI-NOTES); ours does not need this


if __name__ == "__main__":
    main()
