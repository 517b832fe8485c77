"""The FMUs in Python hosts other than this project's environment: an interpreter that does not
have the project installed (the FMUs then run their own embedded ``components``), and Debian's
statically linked python3.11, whose C-API lives in the executable rather than in a libpython: the
FMUs' runtime finds it there and uses it."""

import os
import subprocess
import sys
from pathlib import Path

import numpy

SITE_PACKAGES = Path(numpy.__file__).resolve().parents[1]
"""Where numpy, scipy, fmpy and pythonfmu are; the project itself is installed in editable mode,
through a .pth hook that an interpreter started with -S (or a foreign one) does not run."""

NAMES = ("EMS", "Battery", "Converters", "DriveCycle", "FuelCell", "Ultracapacitor", "EMS")

SCRIPT = """
import sys
from fmpy import simulate_fmu
for name in sys.argv[2:]:
    # simulate_fmu extracts each FMU to a temporary folder and deletes it afterwards
    result = simulate_fmu(f"{sys.argv[1]}/{name}.fmu", stop_time=1.0, output_interval=0.1)
    print(name, result.dtype.names[1], float(result[-1][1]))
import components
print("components from", components.__file__)
"""

EXPECTED = {"FuelCell": 52.5, "Ultracapacitor": 300.0, "Converters": 0.0, "DriveCycle": 0.0}


def _run(interpreter: list[str], fmu_dir: Path) -> str:
    env = {**os.environ, "PYTHONPATH": str(SITE_PACKAGES)}
    proc = subprocess.run([*interpreter, "-c", SCRIPT, str(fmu_dir), *NAMES], capture_output=True, text=True,
                          env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc.stdout


def _check(stdout: str) -> None:
    lines = stdout.strip().splitlines()
    assert [line.split()[0] for line in lines[:-1]] == list(NAMES)
    for line in lines[:-1]:
        name, _, value = line.split()
        if name in EXPECTED:
            assert abs(float(value) - EXPECTED[name]) < 0.01, line
    # not the repository's package: each FMU used the copy in its own resources
    assert "/resources/components/" in lines[-1], lines[-1]


def test_fmus_run_one_after_another_where_the_project_is_not_installed(fmu_dir):
    """Each FMU's extraction folder is deleted before the next FMU starts: the next one must
    import its own embedded ``components``, not the vanished one."""
    _check(_run([sys.executable, "-S"], fmu_dir))


def test_a_statically_linked_interpreter_runs_the_fmus(fmu_dir):
    static = Path(f"/usr/bin/python{sys.version_info.major}.{sys.version_info.minor}")
    assert static.is_file(), f"{static} (Debian's interpreter, part of this machine kind) is missing"
    linked = subprocess.run(["ldd", str(static)], capture_output=True, text=True).stdout
    assert "libpython" not in linked, f"{static} is not statically linked:\n{linked}"
    _check(_run([str(static)], fmu_dir))
