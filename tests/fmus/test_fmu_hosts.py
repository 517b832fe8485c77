"""The FMUs in the hosts a colleague on another machine has: Python 3.11, 3.12 and 3.13 processes
(fmpy), one where the building interpreter's libpython is hidden, C hosts with a plain environment,
a C host that exits without freeing, a Python without numpy and a Python 3.10 host.

The runtime binds to an interpreter when an FMU is instantiated (``fmus/native/python_binding.c``):
the one already in the process, else $FCHEV_FMU_PYTHON, the interpreter the FMU carries, or
python3 on PATH (a machine without any Python: ``test_self_contained.py``). Interpreters that are
not on this machine are skipped with a reason; a present interpreter whose host environment (fmpy,
numpy, scipy) has not been made is skipped outside CI (``python tests/fmus/host_venvs.py`` makes
them; ``.ci/run`` does) and fails in CI.
"""

from __future__ import annotations

import math
import os
import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import numpy
import pytest
from fmpy import read_model_description
from host_venvs import HOST_VERSIONS, find_interpreter, host_python  # beside this file (pytest puts it on sys.path)

HERE = Path(__file__).parent
REPO = HERE.parents[1]
HOST_SOURCE = HERE / "native" / "c_host.c"
SITE_PACKAGES = str(Path(numpy.__file__).resolve().parents[1])
NAMES = ("EMS", "Battery", "Converters", "DriveCycle", "FuelCell", "Ultracapacitor", "EMS")
"""EMS twice: fmpy's simulate_fmu deletes each FMU's extraction folder after its run, so the second
EMS must not find the first one's (vanished) ``fchev_fmu``."""
PLAIN_PATH = "/usr/bin:/bin"

FMPY_SCRIPT = """
import sys
from fmpy import simulate_fmu
for name in sys.argv[2:]:
    result = simulate_fmu(f"{sys.argv[1]}/{name}.fmu", stop_time=1.0, output_interval=0.1)
    print(name, result.dtype.names[1], float(result[-1][1]))
mapped = sorted({line.split()[-1] for line in open("/proc/self/maps") if "libpython3" in line})
print("libpython", sys.version_info[1], *mapped)
print("components", sys.modules["fchev_fmu.components"].__file__, "components" in sys.modules)
"""
EXPECTED = {"FuelCell": 52.5, "Ultracapacitor": 300.0, "Converters": 0.0, "DriveCycle": 0.0}


def _check_fmpy_output(stdout: str, minor: int, embedded: bool = False) -> None:
    """Every FMU ran with its expected output, only the host's libpython is mapped, and with
    ``embedded`` the physics in use is an FMU's own copy (the project not installed), under the
    FMUs' own package name: no top-level ``components`` appears in the host."""
    lines = stdout.strip().splitlines()
    assert [line.split()[0] for line in lines[:-2]] == list(NAMES)
    for line in lines[:-2]:
        name, _, value = line.split()
        if name in EXPECTED:
            assert abs(float(value) - EXPECTED[name]) < 0.01, line
    assert lines[-1].endswith(" False"), lines[-1]
    if embedded:
        assert "/resources/fchev_fmu/components/" in lines[-1], lines[-1]
    libpython = lines[-2].split()
    assert libpython[0] == "libpython" and int(libpython[1]) == minor
    mapped = libpython[2:]
    # never a second interpreter: at most the host's own libpython (none for a static build)
    assert all(f"libpython3.{minor}" in m for m in mapped), f"foreign libpython mapped: {mapped}"


def _host_or_skip(minor: int) -> Path:
    exe = find_interpreter(minor)
    if exe is None:
        pytest.skip(f"Python 3.{minor} is not on this machine")
    host = host_python(minor)
    if host is None:
        message = (
            f"Python 3.{minor} is here ({exe}) but its host environment is not made: python tests/fmus/host_venvs.py"
        )
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)
    return host


def _run_fmpy_host(interpreter: list[str], fmu_dir: Path, env: dict) -> str:
    proc = subprocess.run(
        [*interpreter, "-c", FMPY_SCRIPT, str(fmu_dir), *NAMES], capture_output=True, text=True, timeout=300, env=env
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc.stdout


def test_fmus_run_one_after_another_where_the_project_is_not_installed(fmu_dir):
    """``-S``: no site hooks, so not the editable install either; the FMUs use their own copies."""
    stdout = _run_fmpy_host([sys.executable, "-S"], fmu_dir, {**os.environ, "PYTHONPATH": SITE_PACKAGES})
    _check_fmpy_output(stdout, sys.version_info[1], embedded=True)


def test_a_statically_linked_interpreter_runs_the_fmus(fmu_dir):
    """Debian's /usr/bin/python3.X keeps the C-API in the executable, not in a libpython: the runtime
    finds it there."""
    static = Path(f"/usr/bin/python{sys.version_info.major}.{sys.version_info.minor}")
    if not static.is_file():
        pytest.skip(f"{static} is not on this machine")
    linked = subprocess.run(["ldd", str(static)], capture_output=True, text=True).stdout
    assert "libpython" not in linked, f"{static} is not statically linked:\n{linked}"
    stdout = _run_fmpy_host([str(static)], fmu_dir, {**os.environ, "PYTHONPATH": SITE_PACKAGES})
    _check_fmpy_output(stdout, sys.version_info[1], embedded=True)


@pytest.mark.parametrize("minor", HOST_VERSIONS)
def test_fmus_run_under_fmpy_in_each_python(fmu_dir, minor):
    host = _host_or_skip(minor)
    _check_fmpy_output(_run_fmpy_host([str(host)], fmu_dir, {**os.environ, "PYTHONPATH": ""}), minor)


def test_a_python_3_12_host_runs_the_fmus_where_the_building_libpython_is_hidden(fmu_dir, tmp_path):
    """The build's libpython3.11 replaced by an empty file in a private mount namespace."""
    if shutil.which("unshare") is None:
        pytest.skip("unshare (util-linux) is not on this machine")
    host = _host_or_skip(12)
    import sysconfig

    building = Path(sysconfig.get_config_var("LIBDIR")) / sysconfig.get_config_var("INSTSONAME")
    assert building.is_file(), f"the building interpreter's libpython {building} is missing"
    script = tmp_path / "hosts.py"
    script.write_text(FMPY_SCRIPT)
    shell = (
        f"mount --bind /dev/null {building} && test ! -s {building} && exec {host} {script} {fmu_dir} {' '.join(NAMES)}"
    )
    proc = subprocess.run(
        ["unshare", "-m", "sh", "-c", shell],
        capture_output=True,
        text=True,
        timeout=300,
        env={**os.environ, "PYTHONPATH": ""},
    )
    if proc.returncode != 0 and "unshare failed" in proc.stderr:
        pytest.skip(f"no mount namespace here: {proc.stderr.strip()}")
    assert proc.returncode == 0, proc.stderr[-3000:]
    _check_fmpy_output(proc.stdout, 12)


# -- C hosts ------------------------------------------------------------------------------------
# FMU: (input, value, output, expected change of the output over the steps, tolerance, steps of
# 10 ms, input value at initialisation). Each change is derived here without the physics code and
# is not zero: a doStep that did nothing fails.
FARADAY_C_PER_MOL, M_H2_G_PER_MOL = 96485.33212, 2.01588


def _udds_speed_mps(t_s: float) -> float:
    rows = [
        line.split(",")
        for line in (REPO / "cycles" / "udds.csv").read_text().splitlines()
        if line and not line.startswith("#")
    ][1:]
    return next(float(v) for t, v in rows if float(t) == t_s)


C_CASES = {
    # 250 A for 1 s: 65 cells x 250 C / 2F of hydrogen
    "FuelCell": (
        "i_fc_a",
        250.0,
        "h2_consumed_g",
        65 * 250.0 / (2 * FARADAY_C_PER_MOL) * M_H2_G_PER_MOL,
        1e-6,
        100,
        None,
    ),
    # 40 A for 1 s: 40 As more extracted charge
    "Battery": ("i_bat_a", 40.0, "it_ah", 40.0 / 3600.0, 1e-9, 100, None),
    # 40 A for 1 s through the 69.6 mOhm ESR: R i^2 t
    "Ultracapacitor": ("i_load_a", 40.0, "e_loss_j", 0.0696 * 40.0**2 * 1.0, 1e-6, 100, None),
    # the UDDS trace's speed at 25 s, from standing
    "DriveCycle": ("v_bus_v", 300.0, "speed_mps", None, 1e-9, 2500, None),
    # bus at 296 V, below the battery loop's 300 V: the pack current from 0 to the loop's limit, the
    # EMS limit input's 80 A start value
    "Converters": ("v_bus_v", 296.0, "i_bat_a", 80.0, 1e-6, 100, None),
    # a 1 kW load step at t = 0 through the 25 s first-order filter: 1000 (1 - exp(-1/25)) after 1 s
    "EMS": ("p_load_w", 1000.0, "p_load_filtered_w", -1000.0 * math.expm1(-1.0 / 25.0), 1e-6, 100, 0.0),
    # storage 2.5 V below its 47.5 V reference: the bus reference 1.25 V below the bus, so after 1 s
    # the charge current, 0 before the first step, is kp e + ki e t = 20 x -1.25 + 200 x -1.25 x 1 = -275 A
    "StorageConverter": ("v_store_v", 45.0, "i_store_a", -275.0, 0.5, 100, None),
}


def _expected(name: str) -> float:
    expected = C_CASES[name][3]
    return _udds_speed_mps(25.0) if expected is None else expected


@pytest.fixture(scope="module")
def c_host(tmp_path_factory) -> Path:
    gcc = shutil.which("gcc") or shutil.which("cc")
    assert gcc, "gcc is needed to build the C host"
    exe = tmp_path_factory.mktemp("host") / "c_host"
    subprocess.run([gcc, "-O1", "-o", str(exe), str(HOST_SOURCE), "-ldl"], check=True)
    return exe


def plain_env(**extra: str) -> dict[str, str]:
    """What a C host started from a desktop has: no Python variables, no pyenv on PATH."""
    return {"PATH": PLAIN_PATH, "HOME": os.environ.get("HOME", "/root"), **extra}


def extract(fmu: Path, where: Path) -> Path:
    with zipfile.ZipFile(fmu) as z:
        z.extractall(where)
    return where


def run_c_host(host: Path, fmu_dir: Path, name: str, folder: Path, env: dict, steps: int | None = None):
    md = read_model_description(str(fmu_dir / f"{name}.fmu"))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    inp, value, out, _, _, case_steps, at_init = C_CASES[name]
    if at_init is not None:
        env = {**env, "C_HOST_INPUT_AT_INIT": str(at_init)}
    return subprocess.run(
        [
            str(host),
            str(folder / "binaries" / "linux64" / f"{name}.so"),
            md.guid,
            (folder / "resources").as_uri(),
            str(vr[inp]),
            str(value),
            str(vr[out]),
            str(steps or case_steps),
            "0.01",
        ],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )


def _assert_ran(proc, name):
    assert proc.returncode == 0, proc.stderr
    assert "corrupted" not in proc.stderr and "double free" not in proc.stderr, proc.stderr
    after, before, _ = map(float, proc.stdout.split())
    assert after - before == pytest.approx(_expected(name), abs=C_CASES[name][4]), (after, before)


@pytest.mark.parametrize("name", list(C_CASES))
def test_fmu_runs_in_a_c_host_with_a_plain_environment(fmu_dir, tmp_path, c_host, name):
    """PATH=/usr/bin:/bin and HOME only: the runtime starts the interpreter the FMU carries."""
    proc = run_c_host(c_host, fmu_dir, name, extract(fmu_dir / f"{name}.fmu", tmp_path), plain_env())
    _assert_ran(proc, name)


@pytest.mark.parametrize("name", ["Converters", "EMS", "DriveCycle", "Battery"])
def test_a_c_host_that_exits_without_freeing_exits_cleanly(fmu_dir, tmp_path, c_host, name):
    """No fmi2FreeInstance, a normal return from main with numpy and scipy imported: nothing runs at
    exit (pythonfmu's runtime aborted here with "corrupted unsorted chunks")."""
    env = plain_env(C_HOST_FREE="0", PYTHONMALLOC="malloc", MALLOC_PERTURB_="165")
    proc = run_c_host(c_host, fmu_dir, name, extract(fmu_dir / f"{name}.fmu", tmp_path), env)
    _assert_ran(proc, name)


def _without_carried_interpreter(folder: Path) -> Path:
    """The FMU as a build by a CPython without a shared library would be: nothing carried."""
    for library in (folder / "binaries").glob("*/libpython3.*"):
        library.unlink()
    return folder


def test_fchev_fmu_python_names_a_venv_whose_packages_are_used(fmu_dir, tmp_path, c_host):
    """A venv made from the building interpreter, with system site-packages: the runtime starts it
    as the venv (its pyvenv.cfg is read) without PYTHONHOME or PYTHONPATH."""
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", "--system-site-packages", str(venv)], check=True)
    folder = _without_carried_interpreter(extract(fmu_dir / "Battery.fmu", tmp_path / "fmu"))
    proc = run_c_host(c_host, fmu_dir, "Battery", folder, plain_env(FCHEV_FMU_PYTHON=str(venv), C_HOST_LOGGING="1"))
    _assert_ran(proc, "Battery")
    assert f"started by this FMU's runtime from {venv}/bin/python3" in proc.stderr, proc.stderr


def test_python3_on_path_is_the_last_choice(fmu_dir, tmp_path, c_host):
    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    (bin_dir / "python3").symlink_to(sys.executable)
    folder = _without_carried_interpreter(extract(fmu_dir / "FuelCell.fmu", tmp_path / "fmu"))
    proc = run_c_host(
        c_host, fmu_dir, "FuelCell", folder, plain_env(PATH=f"{bin_dir}:{PLAIN_PATH}", C_HOST_LOGGING="1")
    )
    _assert_ran(proc, "FuelCell")
    assert "started by this FMU's runtime" in proc.stderr


@pytest.mark.parametrize("name", ["Battery", "EMS", "DriveCycle"])
def test_a_python_without_numpy_runs_the_fmus(fmu_dir, tmp_path, c_host, name):
    """A venv without any package (no numpy, no scipy) as $FCHEV_FMU_PYTHON: the FMUs' Python is
    standard-library Python, so that interpreter serves."""
    venv = tmp_path / "bare"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    folder = _without_carried_interpreter(extract(fmu_dir / f"{name}.fmu", tmp_path / "fmu"))
    proc = run_c_host(c_host, fmu_dir, name, folder, plain_env(FCHEV_FMU_PYTHON=str(venv), C_HOST_LOGGING="1"))
    _assert_ran(proc, name)
    assert f"started by this FMU's runtime from {venv}/bin/python3" in proc.stderr, proc.stderr


def test_no_python_at_all_is_named_through_the_logger(fmu_dir, tmp_path, c_host):
    folder = _without_carried_interpreter(extract(fmu_dir / "Battery.fmu", tmp_path / "fmu"))
    proc = run_c_host(c_host, fmu_dir, "Battery", folder, plain_env(PATH=str(tmp_path)))
    assert proc.returncode == 5, proc.stderr
    assert "no usable Python found" in proc.stderr and "FCHEV_FMU_PYTHON" in proc.stderr, proc.stderr


CTYPES_HOST = """
import ctypes, sys
lib = ctypes.CDLL(sys.argv[1])
LOGGER = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_char_p, ctypes.c_int, ctypes.c_char_p, ctypes.c_char_p)
class Callbacks(ctypes.Structure):
    _fields_ = [("logger", LOGGER), ("allocate", ctypes.c_void_p), ("free", ctypes.c_void_p),
                ("step_finished", ctypes.c_void_p), ("env", ctypes.c_void_p)]
def log(env, name, status, category, message):
    print("LOG", status, message.decode())
callbacks = Callbacks(LOGGER(log), None, None, None, None)
lib.fmi2Instantiate.restype = ctypes.c_void_p
c = lib.fmi2Instantiate(b"host", 1, sys.argv[2].encode(), sys.argv[3].encode(), ctypes.byref(callbacks), 0, 0)
print("INSTANCE", c)
"""


def test_a_python_3_10_host_gets_a_clear_message_through_the_logger(fmu_dir, tmp_path):
    exe = find_interpreter(10)
    if exe is None:
        pytest.skip("Python 3.10 is not on this machine")
    folder = extract(fmu_dir / "Battery.fmu", tmp_path)
    md = read_model_description(str(fmu_dir / "Battery.fmu"))
    proc = subprocess.run(
        [
            str(exe),
            "-c",
            CTYPES_HOST,
            str(folder / "binaries" / "linux64" / "Battery.so"),
            md.guid,
            (folder / "resources").as_uri(),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 0, proc.stderr
    assert "INSTANCE None" in proc.stdout
    assert "this process runs Python 3.10" in proc.stdout and "needs Python 3.11 or newer" in proc.stdout


def assert_clean_under_valgrind(host_command: list[str], log: Path) -> None:
    """memcheck on a C host's command, exiting without freeing: no invalid read, write or free
    anywhere in the process. Checks of uninitialised values are off: CPython built without
    --with-valgrind reports its own frame and GC internals there; ld.so's reports are suppressed."""
    if shutil.which("valgrind") is None:
        pytest.fail("valgrind is needed for this test (apt-get install valgrind)")
    proc = subprocess.run(
        ["valgrind", "--error-exitcode=99", "--errors-for-leak-kinds=none", "--undef-value-errors=no"]
        + [f"--suppressions={HERE / 'native' / 'ld-so.supp'}", f"--log-file={log}", *host_command],
        capture_output=True,
        text=True,
        timeout=1200,
        env=plain_env(PYTHONMALLOC="malloc", C_HOST_FREE="0"),
    )
    text = log.read_text()
    assert proc.returncode == 0, text[-5000:]
    for error in ("Invalid read", "Invalid write", "Invalid free", "Mismatched free"):
        assert error not in text, text[-5000:]
    assert "ERROR SUMMARY: 0 errors" in text, text[-5000:]


@pytest.mark.slow
def test_the_runtime_is_clean_under_valgrind(fmu_dir, tmp_path, c_host):
    """The Battery FMU (numpy imported by the battery model) stepped by the C host under memcheck
    (pythonfmu's runtime showed six invalid reads at every exit)."""
    folder = extract(fmu_dir / "Battery.fmu", tmp_path)
    md = read_model_description(str(fmu_dir / "Battery.fmu"))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    assert_clean_under_valgrind(
        [str(c_host), str(folder / "binaries" / "linux64" / "Battery.so"), md.guid, (folder / "resources").as_uri()]
        + [str(vr["i_bat_a"]), "10.0", str(vr["soc"]), "20", "0.01"],
        tmp_path / "valgrind.log",
    )


@pytest.mark.parametrize("given", ["missing", "not a python"])
def test_a_bad_fchev_fmu_python_passed_over_is_said_with_logging_off(fmu_dir, tmp_path, c_host, given):
    """$FCHEV_FMU_PYTHON names an interpreter that cannot serve (it does not exist, or is a program
    that does not answer as Python): the runtime uses the next one (the interpreter the FMU
    carries) and says so, as a warning that reaches the logger with logging off."""
    if given == "missing":
        chosen = tmp_path / "no-such-python"
    else:
        chosen = tmp_path / "python3"
        chosen.write_text("#!/bin/sh\necho hello\n")
        chosen.chmod(0o755)
    folder = extract(fmu_dir / "Battery.fmu", tmp_path / "fmu")
    proc = run_c_host(c_host, fmu_dir, "Battery", folder, plain_env(FCHEV_FMU_PYTHON=str(chosen)))
    _assert_ran(proc, "Battery")
    assert f"FCHEV_FMU_PYTHON={chosen}" in proc.stderr and "instead" in proc.stderr, proc.stderr


def test_an_fmu_unpacked_under_a_non_ascii_path_runs_in_a_c_host_under_the_c_locale(fmu_dir, tmp_path, c_host):
    """A C host under the C/POSIX locale (no LANG, as plain_env gives it): the interpreter the FMU
    starts runs in UTF-8 mode, so a resources path with 'ü' and 'é' in it is found; the host's own
    environment is left without PYTHONUTF8."""
    folder = extract(fmu_dir / "DriveCycle.fmu", tmp_path / "Müller" / "modèles")
    proc = run_c_host(c_host, fmu_dir, "DriveCycle", folder, plain_env(LC_ALL="C"))
    _assert_ran(proc, "DriveCycle")
