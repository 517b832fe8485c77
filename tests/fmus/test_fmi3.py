"""The FMI 3.0 builds of the FMUs: the same variables as 2.0, the same outputs alone and in the
vehicle, checked by fmpy (3.11, 3.12, 3.13, plain environment) and by a C host compiled against the
FMI 3.0 headers; the runtime's FMI 3.0 calls refuse what the FMUs do not offer with a message."""

from __future__ import annotations

import ctypes
import math
import os
import subprocess
import sys
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.fmi3 import FMU3Slave, fmi3Boolean, fmi3Float64, fmi3Int32, fmi3ValueReference
from fmpy.validation import validate_fmu
from test_fmu_hosts import (  # beside this file
    C_CASES,
    _expected,
    _host_or_skip,
    assert_clean_under_valgrind,
    extract,
    plain_env,
)

from orchestrator.exchange.build import available_fmus
from orchestrator.exchange.fmi3_description import PLATFORM, TIME_VALUE_REFERENCE
from orchestrator.exchange.fmi_types import kind

NAMES = available_fmus()
HOST3_SOURCE = Path(__file__).parent / "native" / "c_host3.c"

STOP_S = 30.0
"""Long enough for the drive cycle to leave its first idle stretch."""
INPUTS = {  # value at STOP_S of a ramp from each input's start value (others keep their start)
    "FuelCell": {"i_fc_a": 250.0},
    "Battery": {"i_bat_a": 40.0},
    "Ultracapacitor": {"i_load_a": 40.0},
    "DriveCycle": {"v_bus_v": 300.0},
    "Converters": {"v_bus_v": 296.0},
    "EMS": {"p_load_w": 8000.0},
    "StorageConverter": {"v_store_v": 45.0},
}


@pytest.mark.parametrize("name", NAMES)
def test_fmi3_fmu_passes_fmpy_validation(fmu3_dir, name):
    """The FMI 3.0 schema and fmpy's own checks of the model description."""
    assert validate_fmu(str(fmu3_dir / f"{name}.fmu")) == []


@pytest.mark.parametrize("name", NAMES)
def test_fmi3_model_description_has_the_2_0_variables(fmu_dir, fmu3_dir, name):
    """The contract holds in both: names, value references, causality, variability, initial, unit,
    start and description; the same direct feedthrough; ``time`` the one independent variable; one
    binary, for 3.0's platform."""
    md2 = read_model_description(str(fmu_dir / f"{name}.fmu"))
    md3 = read_model_description(str(fmu3_dir / f"{name}.fmu"))
    assert md3.fmiVersion == "3.0" and md3.guid and md3.guid != md2.guid
    independent = [v for v in md3.modelVariables if v.causality == "independent"]
    assert [(v.name, v.valueReference, v.type) for v in independent] == [("time", TIME_VALUE_REFERENCE, "Float64")]
    fields = ("name", "valueReference", "causality", "variability", "initial", "unit", "start", "description")
    vars3 = [v for v in md3.modelVariables if v.causality != "independent"]
    assert [tuple(getattr(v, f) for f in fields) for v in vars3] == [
        tuple(getattr(v, f) for f in fields) for v in md2.modelVariables
    ]
    assert [kind(v) for v in vars3] == [v.type for v in md2.modelVariables]

    def feedthrough(md):
        return {o.variable.name: sorted(d.name for d in (o.dependencies or [])) for o in md.outputs}

    assert feedthrough(md3) == feedthrough(md2)
    assert {u.variable.name for u in md3.initialUnknowns} == {o.variable.name for o in md2.outputs}
    assert md3.coSimulation.canGetAndSetFMUstate and md3.coSimulation.canSerializeFMUstate
    import zipfile

    from orchestrator.exchange.interpreter import shared_library

    with zipfile.ZipFile(fmu3_dir / f"{name}.fmu") as z:
        binaries = [n for n in z.namelist() if n.startswith("binaries/")]
    assert binaries == sorted([f"binaries/{PLATFORM}/{name}.so", f"binaries/{PLATFORM}/{shared_library().name}"])


def _ramp_inputs(md, values: dict) -> np.ndarray | None:
    inputs = [v for v in md.modelVariables if v.causality == "input" and kind(v) == "Real"]
    if not inputs:
        return None
    t = np.linspace(0.0, STOP_S, 31)
    dtype = [("time", np.float64)] + [(v.name, np.float64) for v in inputs]
    signal = np.zeros(len(t), dtype=dtype)
    signal["time"] = t
    for v in inputs:
        start = float(v.start or 0.0)
        signal[v.name] = start + (values.get(v.name, start) - start) * t / STOP_S
    return signal


@pytest.mark.parametrize("name", NAMES)
def test_each_fmi3_fmu_alone_gives_the_2_0_outputs(fmu_dir, fmu3_dir, name):
    """Under fmpy, the same input ramps: every output of the 3.0 build equals the 2.0 build's."""
    results = []
    for folder in (fmu_dir, fmu3_dir):
        md = read_model_description(str(folder / f"{name}.fmu"))
        outputs = [v.name for v in md.modelVariables if v.causality == "output"]
        results.append(
            simulate_fmu(
                str(folder / f"{name}.fmu"),
                stop_time=STOP_S,
                step_size=0.05,
                output_interval=0.5,
                input=_ramp_inputs(md, INPUTS[name]),
                output=outputs,
            )
        )
    fmi2, fmi3 = results
    assert fmi2.dtype.names == fmi3.dtype.names and len(fmi2) == len(fmi3) == 61
    for column in fmi2.dtype.names:
        assert np.array_equal(fmi2[column], fmi3[column]), column
    moved = [c for c in fmi2.dtype.names[1:] if np.ptp(fmi2[c].astype(float)) > 0]
    assert moved, f"{name}: no output moved under the input ramps"


def _vehicle_records(fmus: Path, native_loop: bool):
    from orchestrator.masters.master import MasterOptions, run_system
    from orchestrator.system import vehicle_system

    system = vehicle_system("udds", "flc", "wnn_pi", {})
    options = MasterOptions(step_s=0.05, stop_time_s=60.0, native_loop=native_loop)
    result = run_system(system, fmus, options)
    assert result.completed
    return result.steps, result.frame


@pytest.mark.parametrize("native_loop", [True, False], ids=["C loop", "Python loop"])
def test_the_vehicle_from_the_fmi3_fmus_gives_the_2_0_records(fmu_dir, fmu3_dir, native_loop):
    """60 s of UDDS co-simulated by this master from each build: the same records, bit for bit
    (the Integer and Boolean outputs of 3.0 read as Int32 and one-byte Boolean)."""
    steps2, frame2 = _vehicle_records(fmu_dir, native_loop)
    steps3, frame3 = _vehicle_records(fmu3_dir, native_loop)
    assert steps2.equals(steps3)
    assert frame2.equals(frame3)
    assert frame3["battery.within_limits"].astype(bool).any()


@pytest.mark.parametrize("native_loop", [True, False], ids=["C loop", "Python loop"])
def test_fmi3_booleans_read_by_the_master_are_the_2_0_ones_when_several_are_true(fmu_dir, fmu3_dir, native_loop):
    """A full Battery charged at 30 A: ``within_limits`` false (past the 20 A charge limit) and
    ``limit_active`` true (full). FMI 3.0 returns its Booleans one byte each, read together into
    one buffer: only a correct widening gives each its own value (the vehicle's first minute never
    has a true Boolean after a false one)."""
    from orchestrator.masters.master import MasterOptions, run_system
    from orchestrator.system import Component, SystemDescription

    frames = []
    for folder in (fmu_dir, fmu3_dir):
        system = SystemDescription(
            "battery", [Component("battery", "Battery", {"soc_init": 1.0, "i_bat_a": -30.0})], {}
        )
        result = run_system(system, folder, MasterOptions(step_s=0.05, stop_time_s=1.0, native_loop=native_loop))
        assert result.completed
        frames.append(result.frame)
    assert set(frames[0]["battery.within_limits"]) == {0.0} and set(frames[0]["battery.limit_active"]) == {1.0}
    assert frames[0].equals(frames[1])


def test_an_ssp_of_fmi3_fmus_is_exported_and_runs(fmu_dir, fmu3_dir, tmp_path):
    """The vehicle's SSP written from the 3.0 FMUs (they are packed inside it) runs in this master
    and gives the records of the 2.0 SSP."""
    from orchestrator.exchange.ssp import read_ssp, write_ssp
    from orchestrator.masters.master import MasterOptions, run_system
    from orchestrator.system import vehicle_system

    system = vehicle_system("udds", "flc", "wnn_pi", {})
    frames = []
    for folder, out in ((fmu_dir, tmp_path / "fmi2.ssp"), (fmu3_dir, tmp_path / "fmi3.ssp")):
        path = write_ssp(system, folder, out, 0.05, 30.0)
        read, experiment = read_ssp(path)
        result = run_system(read, folder, MasterOptions(step_s=experiment.step_s, stop_time_s=experiment.stop_time_s))
        assert result.completed
        frames.append(result.frame)
    import zipfile

    with zipfile.ZipFile(path) as ssp:
        packed = [n for n in ssp.namelist() if n.endswith(".fmu")]
        assert packed
        for name in packed:
            with ssp.open(name) as fmu, zipfile.ZipFile(fmu) as inner:
                assert b'fmiVersion="3.0"' in inner.read("modelDescription.xml")
    assert frames[0].equals(frames[1])


# ---- other hosts ------------------------------------------------------------------------------
FMPY_CLI = """
import sys
from fmpy.cli import main
sys.argv = ["fmpy", *sys.argv[1:]]
main()
"""


@pytest.mark.parametrize("minor", (11, 12, 13))
def test_fmpy_validates_and_simulates_every_fmi3_fmu_in_each_python(fmu3_dir, tmp_path, minor):
    """``fmpy validate`` and ``fmpy simulate`` from a plain environment (PATH=/usr/bin:/bin and
    HOME only), in Python 3.11, 3.12 and 3.13."""
    host = _host_or_skip(minor)
    for name in NAMES:
        fmu = str(fmu3_dir / f"{name}.fmu")
        checked = subprocess.run(
            [str(host), "-c", FMPY_CLI, "validate", fmu], capture_output=True, text=True, env=plain_env(), timeout=120
        )
        assert checked.returncode == 0 and "No problems found" in checked.stdout, checked.stdout + checked.stderr
        out = tmp_path / f"{name}.csv"
        ran = subprocess.run(
            [str(host), "-c", FMPY_CLI, "simulate", fmu, "--stop-time", "1", "--output-file", str(out)],
            capture_output=True,
            text=True,
            env=plain_env(),
            timeout=300,
        )
        assert ran.returncode == 0, ran.stderr[-3000:]
        rows = out.read_text().strip().splitlines()
        assert rows[0].startswith('"time"') and len(rows) > 2, rows[:3]


@pytest.fixture(scope="module")
def c_host3(tmp_path_factory) -> Path:
    import shutil

    gcc = shutil.which("gcc") or shutil.which("cc")
    assert gcc, "gcc is needed to build the C host"
    exe = tmp_path_factory.mktemp("host3") / "c_host3"
    headers = Path(fmpy.__file__).parent / "c-code"
    subprocess.run([gcc, "-O1", "-Wall", f"-I{headers}", "-o", str(exe), str(HOST3_SOURCE), "-ldl"], check=True)
    return exe


def _run_c_host3(host: Path, fmu3_dir: Path, name: str, folder: Path, env: dict):
    md = read_model_description(str(fmu3_dir / f"{name}.fmu"))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    inp, value, out, _, _, steps, at_init = C_CASES[name]
    if at_init is not None:
        env = {**env, "C_HOST_INPUT_AT_INIT": str(at_init)}
    return subprocess.run(
        [
            str(host),
            str(folder / "binaries" / PLATFORM / f"{name}.so"),
            md.guid,
            str(folder / "resources") + os.sep,
            str(vr[inp]),
            str(value),
            str(vr[out]),
            str(steps),
            "0.01",
            str(TIME_VALUE_REFERENCE),
        ],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )


@pytest.mark.parametrize("name", list(C_CASES))
def test_fmi3_fmu_runs_in_a_c_host_with_a_plain_environment(fmu3_dir, tmp_path, c_host3, name):
    """The FMI 2.0 C host's cases, through FMI 3.0's calls: the same output change, fmi3DoStep's
    lastSuccessfulTime and the independent variable at the end time, no event, stop or early
    return reported."""
    proc = _run_c_host3(c_host3, fmu3_dir, name, extract(fmu3_dir / f"{name}.fmu", tmp_path), plain_env())
    assert proc.returncode == 0, proc.stderr
    after, before, _, last_s, time_s = map(float, proc.stdout.split())
    assert after - before == pytest.approx(_expected(name), abs=C_CASES[name][4]), (after, before)
    end = C_CASES[name][5] * 0.01
    assert last_s == pytest.approx(end, abs=1e-9) and time_s == pytest.approx(end, abs=1e-9)


def test_a_c_host_that_exits_without_freeing_an_fmi3_fmu_exits_cleanly(fmu3_dir, tmp_path, c_host3):
    env = plain_env(C_HOST_FREE="0", PYTHONMALLOC="malloc", MALLOC_PERTURB_="165")
    proc = _run_c_host3(c_host3, fmu3_dir, "Converters", extract(fmu3_dir / "Converters.fmu", tmp_path), env)
    assert proc.returncode == 0, proc.stderr
    assert "corrupted" not in proc.stderr and "double free" not in proc.stderr


# ---- the FMI 3.0 calls ------------------------------------------------------------------------
class Host:
    """One FMI 3.0 instance under fmpy, its log kept; raw calls through ``dll``."""

    def __init__(self, fmu3_dir: Path, name: str, tmp_path: Path, token: str | None = None, **instantiate):
        self.md = read_model_description(str(fmu3_dir / f"{name}.fmu"))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        self.log: list[tuple[int, str]] = []
        self.slave = FMU3Slave(
            guid=token or self.md.guid,
            unzipDirectory=str(extract(fmu3_dir / f"{name}.fmu", tmp_path / name)),
            modelIdentifier=self.md.coSimulation.modelIdentifier,
            instanceName=name,
        )
        self.dll = self.slave.dll

        def keep(_env, status, _category, message):
            self.log.append((status, message.decode()))

        self.slave.instantiate(logMessage=keep, **{"loggingOn": True, **instantiate})

    def start(self):
        self.slave.enterInitializationMode(startTime=0.0)
        self.slave.exitInitializationMode()
        return self

    def raw(self, function: str, *args) -> int:
        return getattr(self.dll, function)(ctypes.c_void_p(self.slave.component), *args)

    def last_message(self) -> str:
        return self.log[-1][1] if self.log else ""


def _refs(*vr):
    return (fmi3ValueReference * len(vr))(*vr)


def test_an_instantiation_token_of_another_build_is_refused_with_a_message(fmu3_dir, tmp_path):
    with pytest.raises(Exception, match="Failed to instantiate"):
        Host(fmu3_dir, "Battery", tmp_path, token="{00000000-0000-0000-0000-000000000000}")


def test_event_mode_and_intermediate_updates_are_refused_at_instantiation(fmu3_dir, tmp_path):
    for k, options in enumerate(({"eventModeUsed": True}, {"requiredIntermediateVariables": [0]})):
        log = []
        md = read_model_description(str(fmu3_dir / "Battery.fmu"))
        slave = FMU3Slave(
            guid=md.guid,
            unzipDirectory=str(
                extract(fmu3_dir / "Battery.fmu", tmp_path / f"b{k}")
            ),  # a loaded library is never overwritten
            modelIdentifier="Battery",
            instanceName="b",
        )
        with pytest.raises(Exception, match="Failed to instantiate"):
            slave.instantiate(
                logMessage=lambda _e, s, _c, m, log=log: log.append(m.decode()), loggingOn=True, **options
            )
        assert "fmi3InstantiateCoSimulation" in log[-1] and ("event mode" in log[-1] or "intermediate" in log[-1])


def test_the_independent_variable_reads_as_the_time_and_cannot_be_set(fmu3_dir, tmp_path):
    host = Host(fmu3_dir, "Battery", tmp_path).start()
    host.slave.doStep(0.0, 0.25)
    time_s, soc = host.slave.getFloat64([TIME_VALUE_REFERENCE, host.vr["soc"]])
    assert time_s == 0.25 and 0.0 < soc < 1.0
    status = host.raw(
        "fmi3SetFloat64", _refs(TIME_VALUE_REFERENCE), ctypes.c_size_t(1), (fmi3Float64 * 1)(3.0), ctypes.c_size_t(1)
    )
    assert status == 3 and "'time'" in host.last_message() and "fmi3SetFloat64" in host.last_message()


def test_calls_that_do_not_fit_the_fmus_are_refused_naming_the_call(fmu3_dir, tmp_path):
    """Array sizes that are not the scalars', a type the FMU has none of, event mode, Model
    Exchange: each an Error with a message that names the call (and the variable where there is
    one); the instance stays usable."""
    host = Host(fmu3_dir, "Battery", tmp_path).start()
    soc = host.vr["soc"]
    values = (fmi3Float64 * 2)()
    assert host.raw("fmi3GetFloat64", _refs(soc), ctypes.c_size_t(1), values, ctypes.c_size_t(2)) == 3
    assert "fmi3GetFloat64" in host.last_message() and "scalars" in host.last_message()
    assert host.raw("fmi3GetFloat32", _refs(soc), ctypes.c_size_t(1), (ctypes.c_float * 1)(), ctypes.c_size_t(1)) == 3
    assert "fmi3GetFloat32" in host.last_message() and f"value reference {soc}" in host.last_message()
    assert host.raw("fmi3EnterEventMode") == 3 and "hasEventMode=false" in host.last_message()
    assert host.raw("fmi3SetTime", fmi3Float64(1.0)) == 3 and "co-simulation only" in host.last_message()
    within = host.vr["within_limits"]
    flags = (fmi3Boolean * 1)()
    assert host.raw("fmi3GetBoolean", _refs(within), ctypes.c_size_t(1), flags, ctypes.c_size_t(1)) == 0
    assert flags[0] is True
    mode = (fmi3Int32 * 1)()
    integers = [v.valueReference for v in host.md.modelVariables if v.type == "Int32"]
    if integers:
        assert host.raw("fmi3GetInt32", _refs(integers[0]), ctypes.c_size_t(1), mode, ctypes.c_size_t(1)) == 0
    host.slave.doStep(0.0, 0.1)  # still usable
    assert host.slave.getFloat64([TIME_VALUE_REFERENCE]) == [pytest.approx(0.1)]


def test_fmi3_do_step_reports_no_event_stop_or_early_return_and_the_time_reached(fmu3_dir, tmp_path):
    host = Host(fmu3_dir, "Ultracapacitor", tmp_path).start()
    event, stop, early = fmi3Boolean(True), fmi3Boolean(True), fmi3Boolean(True)
    last = fmi3Float64(-1.0)
    status = host.raw(
        "fmi3DoStep",
        fmi3Float64(0.0),
        fmi3Float64(0.5),
        fmi3Boolean(True),
        ctypes.byref(event),
        ctypes.byref(stop),
        ctypes.byref(early),
        ctypes.byref(last),
    )
    assert status == 0 and not (event.value or stop.value or early.value) and last.value == 0.5
    assert host.raw("fmi3DoStep", fmi3Float64(0.2), fmi3Float64(0.5), fmi3Boolean(True), None, None, None, None) == 3
    assert "not the FMU's time" in host.last_message()


def test_fmi3_fmu_state_is_saved_restored_and_serialised(fmu3_dir, tmp_path):
    """Save, step on, restore: the outputs of the saved time again; through the serialised bytes as
    well, which another instance of the same FMU takes."""
    host = Host(fmu3_dir, "Battery", tmp_path).start()
    current = host.vr["i_bat_a"]
    host.slave.setFloat64([current], [40.0])
    host.slave.doStep(0.0, 1.0)
    outputs = [v.valueReference for v in host.md.modelVariables if v.causality == "output" and v.type == "Float64"]
    saved_values = host.slave.getFloat64(outputs)
    state = host.slave.getFMUState()
    data = host.slave.serializeFMUState(state)
    host.slave.doStep(1.0, 5.0)
    assert host.slave.getFloat64(outputs) != saved_values
    host.slave.setFMUState(state)
    assert host.slave.getFloat64(outputs) == saved_values
    host.slave.freeFMUState(state)
    other = Host(fmu3_dir, "Battery", tmp_path / "other").start()
    restored = other.slave.deserializeFMUState(data)
    other.slave.setFMUState(restored)
    assert other.slave.getFloat64(outputs) == saved_values
    assert other.slave.getFloat64([TIME_VALUE_REFERENCE]) == [1.0]
    warm = Host(fmu3_dir, "Battery", tmp_path / "warm")  # not initialised: FMI 3.0's warm start
    warm.slave.setFMUState(warm.slave.deserializeFMUState(data))
    assert warm.slave.getFloat64(outputs) == saved_values
    warm.slave.doStep(1.0, 5.0)
    host.slave.doStep(1.0, 5.0)
    assert warm.slave.getFloat64(outputs) == host.slave.getFloat64(outputs)


def test_model_exchange_is_refused_with_a_message(fmu3_dir, tmp_path):
    md = read_model_description(str(fmu3_dir / "EMS.fmu"))
    folder = extract(fmu3_dir / "EMS.fmu", tmp_path)
    lib = ctypes.CDLL(str(folder / "binaries" / PLATFORM / "EMS.so"))
    lib.fmi3InstantiateModelExchange.restype = ctypes.c_void_p
    log = []
    from fmpy.fmi3 import fmi3LogMessageCallback

    callback = fmi3LogMessageCallback(lambda _e, s, _c, m: log.append(m.decode()))
    resources = (str(folder / "resources") + "/").encode()
    instance = lib.fmi3InstantiateModelExchange(b"me", md.guid.encode(), resources, False, True, None, callback)
    assert instance is None and "co-simulation only" in log[-1]
    quiet = lib.fmi3InstantiateModelExchange(b"me", md.guid.encode(), resources, False, False, None, callback)
    assert quiet is None and len(log) == 1  # loggingOn false: refused without a call to logMessage


def test_an_fmi3_vehicle_run_says_so_in_its_report(fmu_dir, tmp_path):
    from orchestrator.case import Case
    from orchestrator.exchange.build import fmu_folder
    from orchestrator.run import run_vehicle

    summary = run_vehicle(Case(stop_time_s=5.0), tmp_path / "run", fmu_folder(fmu_dir, 3))
    assert summary["completed"] and summary["config"]["fmi_version"] == "3.0"
    assert "of the FMI 3.0 FMUs" in (tmp_path / "run" / "report.md").read_text()


if sys.platform != "linux":  # the FMI 3.0 builds carry only the Linux binary
    pytestmark = pytest.mark.skip("FMI 3.0 builds are Linux-only")


def test_ecos_runs_the_fmi3_ssp_as_the_2_0_one_and_libcosim_refuses_it_by_name(fmu_dir, fmu3_dir, tmp_path):
    """ecos (ecospy) takes FMI 3.0 FMUs: the SSP of the 3.0 builds gives its 2.0 records exactly.
    libcosim (libcosimpy 0.0.6) is FMI 1.0/2.0 only: it refuses the 3.0 SSP with a message that
    says so (no crash)."""
    from orchestrator.exchange.ssp import write_ssp
    from orchestrator.masters import ecos, libcosim
    from orchestrator.system import vehicle_system

    system = vehicle_system("udds", "flc", "wnn_pi", {})
    record = ["ultracapacitor.v_bus_v", "battery.soc", "battery.within_limits"]
    ssp2 = write_ssp(system, fmu_dir, tmp_path / "fmi2.ssp", 0.05, 20.0)
    ssp3 = write_ssp(system, fmu3_dir, tmp_path / "fmi3.ssp", 0.05, 20.0)
    two, three = (ecos.run_ssp_isolated(path, 20.0, record).steps for path in (ssp2, ssp3))
    assert len(three) == 400 and two.equals(three)
    with pytest.raises(libcosim.LibcosimError, match="Unsupported FMI version"):
        libcosim.run_ssp_isolated(ssp3, 20.0, record)


def _step(host: Host, t: float, h: float) -> int:
    return host.raw("fmi3DoStep", fmi3Float64(t), fmi3Float64(h), fmi3Boolean(True), None, None, None, None)


def _set_float(host: Host, name: str, value: float) -> int:
    return host.raw(
        "fmi3SetFloat64", _refs(host.vr[name]), ctypes.c_size_t(1), (fmi3Float64 * 1)(value), ctypes.c_size_t(1)
    )


def _last_error(host: Host) -> str:
    return next((m for s, m in reversed(host.log) if s >= 3), "")


def test_fmi3_calls_out_of_order_are_errors_and_the_instance_stays_usable(fmu3_dir, tmp_path):
    host = Host(fmu3_dir, "Ultracapacitor", tmp_path)
    assert _step(host, 0.0, 0.1) == 3 and "fmi3DoStep is not allowed in state 'instantiated'" in _last_error(host)
    assert host.raw("fmi3ExitInitializationMode") == 3 and host.raw("fmi3Terminate") == 3
    host.start()
    assert host.raw("fmi3ExitInitializationMode") == 3 and "fmi3ExitInitializationMode" in _last_error(host)
    assert _step(host, 0.0, 0.1) == 0


def test_a_bad_fmi3_input_is_named_and_failed_instances_terminate_and_free_without_a_crash(fmu3_dir, tmp_path):
    host = Host(fmu3_dir, "Converters", tmp_path).start()
    assert _set_float(host, "v_bus_v", math.nan) == 0  # held until the model runs
    assert _step(host, 0.0, 0.1) == 3 and "input 'v_bus_v'" in _last_error(host)
    assert _step(host, 0.0, 0.1) == 3 and "an earlier call failed" in _last_error(host)
    assert host.raw("fmi3Terminate") == 0
    host.dll.fmi3FreeInstance(ctypes.c_void_p(host.slave.component))
    host.dll.fmi3FreeInstance(ctypes.c_void_p(host.slave.component))  # a second free: refused, not a crash
    assert _step(host, 0.0, 0.1) == 3


def test_setting_an_fmi3_output_or_an_unknown_reference_is_refused_naming_it(fmu3_dir, tmp_path):
    host = Host(fmu3_dir, "Battery", tmp_path).start()
    assert _set_float(host, "soc", 0.5) == 3 and "soc" in _last_error(host) and "fmi3SetFloat64" in _last_error(host)
    values = (fmi3Float64 * 1)()
    assert host.raw("fmi3GetFloat64", _refs(4242), ctypes.c_size_t(1), values, ctypes.c_size_t(1)) == 3
    assert "4242" in _last_error(host) and "fmi3GetFloat64" in _last_error(host)


def test_an_fmi3_step_past_the_stop_time_is_an_error_and_a_foreign_state_is_refused(fmu3_dir, tmp_path):
    battery = Host(fmu3_dir, "Battery", tmp_path)
    battery.slave.enterInitializationMode(startTime=0.0, stopTime=1.0)
    battery.slave.exitInitializationMode()
    assert _step(battery, 0.0, 1.0) == 0
    assert _step(battery, 1.0, 0.5) == 3 and "after the stop time" in _last_error(battery)
    uc = Host(fmu3_dir, "Ultracapacitor", tmp_path).start()
    state = uc.slave.getFMUState()
    assert battery.raw("fmi3SetFMUState", state) == 3 and "another instance's or FMU's" in _last_error(battery)


@pytest.mark.slow
def test_the_fmi3_runtime_is_clean_under_valgrind(fmu3_dir, tmp_path, c_host3):
    """The Battery's 3.0 build stepped by the FMI 3.0 C host under memcheck, as the 2.0 build is."""
    folder = extract(fmu3_dir / "Battery.fmu", tmp_path)
    md = read_model_description(str(fmu3_dir / "Battery.fmu"))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    assert_clean_under_valgrind(
        [str(c_host3), str(folder / "binaries" / PLATFORM / "Battery.so"), md.guid, str(folder / "resources") + os.sep]
        + [str(vr["i_bat_a"]), "10.0", str(vr["soc"]), "20", "0.01", str(TIME_VALUE_REFERENCE)],
        tmp_path / "valgrind.log",
    )


def test_fmi3_reset_gives_a_fresh_instance_that_runs_as_a_new_one(fmu3_dir, tmp_path):
    host = Host(fmu3_dir, "Battery", tmp_path).start()
    host.slave.setFloat64([host.vr["i_bat_a"]], [40.0])
    host.slave.doStep(0.0, 10.0)
    soc = host.vr["soc"]
    assert host.slave.getFloat64([soc])[0] < 0.7
    assert host.raw("fmi3Reset") == 0
    host.start()
    assert host.slave.getFloat64([soc, TIME_VALUE_REFERENCE]) == [pytest.approx(0.7), 0.0]
    host.slave.doStep(0.0, 1.0)


def test_a_folder_of_the_other_builds_fmus_is_named_not_overwritten(fmu3_dir, tmp_path):
    """The 3.0 folder given where the 2.0 FMUs belong: refused with the right options named, and
    every FMU in it left as it was."""
    from orchestrator.exchange.build import FmuBuildError, ensure_built

    before = {p.name: p.read_bytes() for p in fmu3_dir.glob("*.fmu")}
    with pytest.raises(FmuBuildError, match=r"is an FMI 3\.0 FMU, not 2\.0.*--fmi-version 3"):
        ensure_built(fmu3_dir)
    assert {p.name: p.read_bytes() for p in fmu3_dir.glob("*.fmu")} == before


def test_export_ssp_packs_the_fmi3_fmus_and_a_run_of_it_says_so(fmu_dir, tmp_path):
    from orchestrator.cli import main

    ssp = tmp_path / "vehicle3.ssp"
    assert main(["export-ssp", "--fmu-dir", str(fmu_dir), "--fmi-version", "3", "--out", str(ssp)]) == 0
    out = tmp_path / "run"
    assert main(["run", "--ssp", str(ssp), "--stop-time", "5", "--fmu-dir", str(fmu_dir), "--out", str(out)]) == 0
    assert "of the FMI 3.0 FMUs" in (out / "report.md").read_text()


def _build(tmp_path: Path, source: str, *flags: str) -> Path:
    import shutil

    gcc = shutil.which("gcc") or shutil.which("cc")
    out = tmp_path / Path(source).stem
    headers = Path(fmpy.__file__).parent / "c-code"
    subprocess.run(
        [
            gcc,
            "-O1",
            "-Wall",
            *flags,
            f"-I{headers}",
            "-o",
            str(out),
            str(Path(__file__).parent / "native" / source),
            "-ldl",
        ],
        check=True,
    )
    return out


def test_an_fmi2_and_an_fmi3_runtime_starting_python_at_once_start_one_interpreter(fmu_dir, fmu3_dir, tmp_path):
    """Two runtime binaries (the Battery's 2.0 build, the Ultracapacitor's 3.0 build), each with its
    own lock, loaded RTLD_LOCAL into one C host with a plain environment and instantiated at the
    same moment from two threads. A shim (``slow_python_start.c``, LD_PRELOAD) makes starting the
    interpreter take half a second and counts the starts: one start, never two at once, and both
    FMUs run on it (without the runtimes' common lock: two starts at once, and Python's fatal error
    "failed to initialize importlib")."""
    exe = _build(tmp_path, "c_host_both.c", "-pthread")
    shim = tmp_path / "slow_python_start.so"
    subprocess.run(
        [
            "gcc",
            "-shared",
            "-fPIC",
            "-o",
            str(shim),
            str(Path(__file__).parent / "native" / "slow_python_start.c"),
            "-ldl",
        ],
        check=True,
    )
    two = extract(fmu_dir / "Battery.fmu", tmp_path / "two")
    three = extract(fmu3_dir / "Ultracapacitor.fmu", tmp_path / "three")
    md2 = read_model_description(str(fmu_dir / "Battery.fmu"))
    md3 = read_model_description(str(fmu3_dir / "Ultracapacitor.fmu"))
    vr2 = {v.name: v.valueReference for v in md2.modelVariables}["soc"]
    vr3 = {v.name: v.valueReference for v in md3.modelVariables}["v_bus_v"]
    proc = subprocess.run(
        [str(exe), str(two / "binaries" / "linux64" / "Battery.so"), md2.guid, (two / "resources").as_uri()]
        + [str(three / "binaries" / PLATFORM / "Ultracapacitor.so"), md3.guid, str(three / "resources") + os.sep]
        + [str(vr2), str(vr3)],
        capture_output=True,
        text=True,
        timeout=120,
        env=plain_env(LD_PRELOAD=str(shim)),
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "Py_InitializeEx calls=1 most_at_once=1" in proc.stderr, proc.stderr
    failed2, failed3, soc, v_bus, libpythons = proc.stdout.split()
    assert (failed2, failed3, libpythons) == ("0", "0", "1")
    assert float(soc) == pytest.approx(0.7) and float(v_bus) == pytest.approx(300.0, abs=0.01)


def test_a_lock_file_that_is_not_the_users_own_is_passed_over(fmu3_dir, tmp_path, c_host3):
    """The common lock's file a link planted in the runtime folder: not followed, and the FMU runs
    with its own library's lock."""
    runtime_dir = tmp_path / "runtime"
    runtime_dir.mkdir(mode=0o700)
    target = tmp_path / "elsewhere"
    (runtime_dir / "fchev-fmu-python.lock").symlink_to(target)
    env = plain_env(XDG_RUNTIME_DIR=str(runtime_dir))
    proc = _run_c_host3(c_host3, fmu3_dir, "Battery", extract(fmu3_dir / "Battery.fmu", tmp_path / "b"), env)
    assert proc.returncode == 0, proc.stderr
    assert not target.exists()


def test_logging_follows_fmi3s_rules(fmu3_dir, tmp_path):
    """FMI 3.0: with loggingOn false at instantiation logMessage is never called (the failure is
    still returned); fmi3SetDebugLogging switches every category or the named ones; an unknown
    category is an error naming the known ones."""
    bad = (fmi3Float64 * 1)(3.0)
    quiet = Host(fmu3_dir, "Battery", tmp_path / "quiet", loggingOn=False).start()
    i_bat = _refs(TIME_VALUE_REFERENCE)  # the independent variable: a refused set, the instance intact
    assert quiet.raw("fmi3SetFloat64", i_bat, ctypes.c_size_t(1), bad, ctypes.c_size_t(1)) != 0
    assert quiet.log == []
    errors = (ctypes.c_char_p * 1)(b"logStatusError")
    assert quiet.raw("fmi3SetDebugLogging", fmi3Boolean(True), ctypes.c_size_t(1), errors) == 0
    assert quiet.raw("fmi3SetFloat64", i_bat, ctypes.c_size_t(1), bad, ctypes.c_size_t(1)) != 0
    assert [status for status, _ in quiet.log] == [3] and "'time'" in quiet.last_message()
    assert quiet.raw("fmi3SetDebugLogging", fmi3Boolean(False), ctypes.c_size_t(0), None) == 0
    assert quiet.raw("fmi3SetFloat64", i_bat, ctypes.c_size_t(1), bad, ctypes.c_size_t(1)) != 0
    assert len(quiet.log) == 1
    unknown = (ctypes.c_char_p * 1)(b"logEverything")
    assert quiet.raw("fmi3SetDebugLogging", fmi3Boolean(True), ctypes.c_size_t(0), None) == 0
    assert quiet.raw("fmi3SetDebugLogging", fmi3Boolean(True), ctypes.c_size_t(1), unknown) == 3
    assert "logEverything" in quiet.last_message() and "logStatusError" in quiet.last_message()
    with pytest.raises(Exception, match="Failed to instantiate"):
        Host(fmu3_dir, "Battery", tmp_path / "refused", token="{00000000-0000-0000-0000-000000000000}", loggingOn=False)
