"""Load time of each FMU in a C host (dlopen + fmi2Instantiate), with the host the tests use.

    python benchmarks/bench_native_host.py
"""

import os
import shutil
import subprocess
import sys
import tempfile
import zipfile
from pathlib import Path

from fmpy import read_model_description

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from orchestrator.fmu_build import DEFAULT_OUT, ensure_built  # noqa: E402

CASES = {"FuelCell": ("i_fc_a", 100.0, "v_fc_v"), "Battery": ("i_bat_a", 20.0, "soc"),
         "Ultracapacitor": ("i_load_a", 40.0, "v_bus_v"), "DriveCycle": ("v_bus_v", 300.0, "speed_mps"),
         "Converters": ("v_bus_v", 299.0, "i_bat_a"), "EMS": ("p_load_w", 2000.0, "p_fc_ref_w")}


def main() -> None:
    ensure_built(DEFAULT_OUT)
    with tempfile.TemporaryDirectory() as tmp:
        exe = Path(tmp) / "c_host"
        subprocess.run([shutil.which("gcc"), "-O1", "-o", str(exe), str(REPO / "tests/fmus/native/c_host.c"),
                        "-ldl"], check=True)
        print(f"{'FMU':16s} {'load s':>8s} {'output after 1 s':>18s}")
        for name, (first_input, value_in, output) in CASES.items():
            folder = Path(tmp) / name
            with zipfile.ZipFile(DEFAULT_OUT / f"{name}.fmu") as z:
                z.extractall(folder)
            md = read_model_description(str(DEFAULT_OUT / f"{name}.fmu"))
            vr = {v.name: v.valueReference for v in md.modelVariables}
            library = folder / "binaries/linux64" / f"{name}.so"
            proc = subprocess.run([str(exe), str(library), md.guid, (folder / "resources").as_uri(),
                                   str(vr[first_input]), str(value_in), str(vr[output]), "100", "0.01"],
                                  capture_output=True, text=True,
                                  env={**os.environ, "PYTHONMALLOC": "malloc"})
            value, load_s = proc.stdout.split() if proc.returncode == 0 else ("failed", "nan")
            print(f"{name:16s} {float(load_s):8.3f} {output + ' = ' + value:>18s}")


if __name__ == "__main__":
    main()
