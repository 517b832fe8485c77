"""The FMUs in a host that is not Python: a small C program, compiled here with gcc, dlopens each
FMU's library (RTLD_LOCAL), instantiates it, steps it and checks an output."""

import os
import shutil
import site
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description

HOST_SOURCE = Path(__file__).parent / "native" / "c_host.c"

# FMU: (input, value, output, expected, tolerance) after 100 steps of 10 ms
CASES = {
    "FuelCell": ("i_fc_a", 0.0, "v_fc_v", 52.5, 1e-9),
    "Battery": ("i_bat_a", 0.0, "soc", 0.70, 1e-9),
    "Ultracapacitor": ("i_load_a", 0.0, "v_bus_v", 300.0, 1e-2),
    "DriveCycle": ("v_bus_v", 300.0, "speed_mps", 0.0, 1e-12),
    "Converters": ("v_bus_v", 300.0, "i_bat_a", 0.0, 1e-9),
    "EMS": ("p_load_w", 1000.0, "p_load_filtered_w", 1000.0, 1e-6),
}


@pytest.fixture(scope="module")
def host(tmp_path_factory):
    gcc = shutil.which("gcc") or shutil.which("cc")
    assert gcc, "gcc is needed to build the C host"
    exe = tmp_path_factory.mktemp("host") / "c_host"
    subprocess.run([gcc, "-O1", "-o", str(exe), str(HOST_SOURCE), "-ldl"], check=True)
    return exe


@pytest.mark.parametrize("name", list(CASES))
def test_fmu_runs_in_a_c_host(fmu_dir, tmp_path, host, name):
    fmu = fmu_dir / f"{name}.fmu"
    with zipfile.ZipFile(fmu) as z:
        z.extractall(tmp_path)
    md = read_model_description(str(fmu))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    inp, value, out, expected, tol = CASES[name]
    env = {**os.environ, "PYTHONMALLOC": "malloc",
           "PYTHONPATH": os.pathsep.join(site.getsitepackages() + [p for p in sys.path if p.endswith("src")])}
    proc = subprocess.run([str(host), str(tmp_path / "binaries" / "linux64" / f"{name}.so"), md.guid,
                           (tmp_path / "resources").as_uri(), str(vr[inp]), str(value), str(vr[out]), "100",
                           "0.01"], capture_output=True, text=True, timeout=120, env=env)
    assert proc.returncode == 0, proc.stderr
    result, load_s = map(float, proc.stdout.split())
    assert result == pytest.approx(expected, abs=tol)
    assert load_s < 30.0
