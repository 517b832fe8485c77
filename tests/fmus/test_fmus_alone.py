"""Each FMU built, validated by fmpy and simulated alone."""

import numpy as np
import pytest
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

from orchestrator.exchange.build import available_fmus

SOURCES = ["FuelCell", "Battery", "Ultracapacitor", "DriveCycle", "Converters", "EMS", "StorageConverter"]


def test_every_fmu_source_is_built(fmu_dir):
    assert set(SOURCES) <= set(available_fmus())
    for name in available_fmus():
        assert (fmu_dir / f"{name}.fmu").is_file()


@pytest.mark.parametrize("name", SOURCES)
def test_fmu_passes_fmpy_validation(fmu_dir, name):
    assert validate_fmu(str(fmu_dir / f"{name}.fmu")) == []


@pytest.mark.parametrize("fmi_version", [2, 3])
@pytest.mark.parametrize("name", SOURCES)
def test_fmu_passes_the_fmu_manipulation_toolbox_check(fmu_dir, name, fmi_version):
    """An independent checker of the modelDescription against the schema and rules of its FMI
    version, for both builds."""
    import subprocess
    import sys

    from orchestrator.exchange.build import fmu_folder

    fmu = fmu_folder(fmu_dir, fmi_version) / f"{name}.fmu"
    proc = subprocess.run(
        [sys.executable, "-m", "fmu_manipulation_toolbox", "-input", str(fmu), "-check"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    out = proc.stdout + proc.stderr
    assert (
        f"compliant with FMI-{fmi_version}.0" in out
        and f"No semantic error against the FMI-{fmi_version} standard" in out
    ), out


@pytest.mark.parametrize("name", SOURCES)
def test_fmu_declares_units_calculated_outputs_and_feedthrough(fmu_dir, name):
    md = read_model_description(str(fmu_dir / f"{name}.fmu"))
    reals = [v for v in md.modelVariables if v.type == "Real"]
    assert all(v.unit for v in reals), [v.name for v in reals if not v.unit]
    outputs = [v for v in md.modelVariables if v.causality == "output"]
    assert all(v.initial == "calculated" and v.start is None for v in outputs)
    assert {u.variable.name for u in md.initialUnknowns} == {v.name for v in outputs}
    feedthrough = {u.variable.name: sorted(d.name for d in u.dependencies) for u in md.outputs if u.dependencies}
    bus_currents = ["i_bat_bus_a", "i_fc_bus_a", "i_load_a"]
    battery_node = sorted(["i_bat_a", "i_load_a", "i_fc_bus_a", "i_uc_bus_a"])
    expected = {
        "DriveCycle": {"i_load_a": ["v_bus_v"]},
        "Ultracapacitor": {n: bus_currents for n in ("v_bus_v", "i_uc_a", "p_uc_w", "p_loss_w")},
        "Battery": {n: battery_node for n in ("v_bat_v", "p_bat_w", "p_ohmic_w", "p_polarisation_w")},
    }
    assert feedthrough == expected.get(name, {})


def test_the_same_sources_give_the_same_fmus_and_guids(fmu_dir, tmp_path):
    """Both FMI versions: the same bytes, and a GUID (2.0) or instantiation token (3.0) of each FMU
    its own."""
    from orchestrator.exchange.build import FMI_VERSIONS, build_all

    again = build_all(tmp_path, fmi_versions=FMI_VERSIONS)
    assert len(again) == 2 * len(SOURCES)
    for path in again:
        name = path.relative_to(tmp_path)
        assert path.read_bytes() == (fmu_dir / name).read_bytes(), f"{name} differs between builds"
    guids = {read_model_description(str(p)).guid for p in again}
    assert len(guids) == len(again)


def _inputs(**columns):
    names = list(columns)
    rows = list(zip(*columns.values(), strict=True))
    return np.array(rows, dtype=[(n, float) for n in names])


def test_fuel_cell_current_ramp_follows_the_polarisation_curve(fmu_dir):
    ramp = _inputs(time=[0.0, 20.0, 30.0], i_fc_a=[0.0, 250.0, 250.0])
    result = simulate_fmu(
        str(fmu_dir / "FuelCell.fmu"),
        stop_time=30.0,
        step_size=0.01,
        output_interval=0.01,
        input=ramp,
        output=["v_fc_v", "h2_flow_lpm", "h2_used_g", "efficiency"],
    )
    assert result["v_fc_v"][0] == pytest.approx(52.5)
    assert result["v_fc_v"][-1] == pytest.approx(41.15, rel=5e-3)
    assert result["h2_flow_lpm"][-1] == pytest.approx(114.9, rel=5e-3)
    assert result["efficiency"][-1] == pytest.approx(0.5, rel=5e-3)
    assert np.all(np.diff(result["v_fc_v"]) <= 1e-9)
    assert np.all(np.diff(result["h2_used_g"]) >= 0)
    # H2 mass: 10 s ramp-average plus 10 s at 250 A, 0.4598 lpm/A * x_h2 at 318.15 K, 1.16 atm
    g_per_lpm_s = 0.9995 * 1.16 * 101325 / (60000 * 8.3145 * 318.15) * 2.01588
    expected = g_per_lpm_s * 0.45978 * (250 * 20 / 2 + 250 * 10)
    assert result["h2_used_g"][-1] == pytest.approx(expected, rel=2e-3)


def test_battery_constant_current_discharge_to_cut_off(fmu_dir):
    current = 40.0
    result = simulate_fmu(
        str(fmu_dir / "Battery.fmu"),
        stop_time=3800.0,
        step_size=1.0,
        output_interval=1.0,
        start_values={"soc_init": 1.0},
        input=_inputs(time=[0.0, 3800.0], i_bat_a=[current, current]),
        output=["v_bat_v", "soc", "it_ah"],
    )
    below = np.flatnonzero(result["v_bat_v"] < 36.0)
    assert below.size > 0, "the pack never reached its cut-off voltage"
    delivered_ah = result["it_ah"][below[0]]
    assert 37.0 < delivered_ah < 41.56
    assert result["soc"][0] == pytest.approx(1.0)
    assert np.all(np.diff(result["soc"]) <= 0)


def test_ultracapacitor_charge_then_discharge(fmu_dir):
    # 10 s charged at 40 A by the FC converter, 10 s resting, 20 s discharged at 40 A by the load
    t = [0.0, 9.999, 10.0, 19.999, 20.0, 40.0]
    inputs = _inputs(time=t, i_load_a=[0, 0, 0, 0, 40, 40], i_fc_bus_a=[40, 40, 0, 0, 0, 0], i_bat_bus_a=[0] * 6)
    result = simulate_fmu(
        str(fmu_dir / "Ultracapacitor.fmu"),
        stop_time=40.0,
        step_size=0.01,
        output_interval=0.01,
        input=inputs,
        output=["v_bus_v", "i_uc_a", "soc"],
    )
    time = result["time"]
    at = {s: np.argmin(np.abs(time - s)) for s in (5.0, 15.0, 30.0, 40.0)}
    assert result["i_uc_a"][at[5.0]] == pytest.approx(-40.0)
    assert result["i_uc_a"][at[30.0]] == pytest.approx(40.0)
    assert result["v_bus_v"][at[15.0]] > 330.0 > 300.0
    # back at the starting charge after 20 s at 40 A out, 10 s at 40 A in: 10 s of net discharge
    assert result["v_bus_v"][at[40.0]] == pytest.approx(256.3, abs=0.5)


@pytest.mark.parametrize("name", SOURCES)
def test_model_description_carries_units_and_descriptions(fmu_dir, name):
    from fmpy import read_model_description

    md = read_model_description(str(fmu_dir / f"{name}.fmu"))
    defined = {u.name for u in md.unitDefinitions}
    reals = [v for v in md.modelVariables if v.type == "Real"]
    assert all(v.description for v in md.modelVariables)
    assert all(v.unit in defined for v in reals if v.unit)
    with_units = {v.name: v.unit for v in reals if v.unit}
    assert with_units, "no unit at all"
    for variable, unit in with_units.items():
        if variable.endswith("_v") and not variable.endswith(("_a_per_v", "_v_per_v")):
            assert unit == "V"
        if variable.endswith("_lpm"):
            assert unit == "l/min"
    assert md.defaultExperiment is not None and md.coSimulation.canGetAndSetFMUstate


def test_the_fmu_pages_in_docs_are_up_to_date(fmu_dir, tmp_path):
    from pathlib import Path

    from orchestrator.exchange.fmu_pages import write_docs

    committed = Path(__file__).resolve().parents[2] / "docs" / "fmus"
    for page in write_docs(fmu_dir, tmp_path):
        assert page.read_text() == (committed / page.name).read_text(), (
            f"docs/fmus/{page.name} is stale: run python -m orchestrator fmu-docs --out docs/fmus"
        )


@pytest.mark.parametrize("name", available_fmus())
def test_every_real_carries_the_unit_its_name_says(fmu_dir, name):
    """Units are part of the names (_v, _a, _w, _j, _s, ...): each Real's declared unit is the one
    its suffix names, and a Real without a unit suffix says it is dimensionless ('1') or carries
    the unit of a named exception."""
    from fmpy import read_model_description

    from orchestrator.exchange.units import unit_of

    md = read_model_description(str(fmu_dir / f"{name}.fmu"))
    for v in md.modelVariables:
        if v.type != "Real":
            continue
        assert v.unit, f"{name}.{v.name} has no unit"
        expected = unit_of(v.name)
        if expected is not None:
            assert v.unit == expected, f"{name}.{v.name}: unit {v.unit}, its name says {expected}"
    assert md.generationTool.startswith("fchev-cosim") and md.coSimulation.needsExecutionTool is False


def test_two_commands_building_the_fmus_at_once_both_get_whole_fmus(tmp_path):
    """One builds while the other waits on the folder's build lock, then finds them built."""
    import subprocess
    import sys
    import zipfile

    script = (
        "import sys; from pathlib import Path; from orchestrator.exchange.build import ensure_built; "
        "print(len(ensure_built(Path(sys.argv[1]))))"
    )
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", script, str(tmp_path)], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
        )
        for _ in range(2)
    ]
    outputs = [p.communicate(timeout=300) for p in procs]
    assert [p.returncode for p in procs] == [0, 0], outputs
    for fmu in tmp_path.glob("*.fmu"):
        assert zipfile.ZipFile(fmu).testzip() is None


def test_every_parameters_declared_unit_is_its_datasheets(fmu_dir):
    """The unit each model description declares for a datasheet parameter (from the name's suffix,
    orchestrator/exchange/units.py) is the unit the datasheet TOML states for it, an independent
    source: a suffix read wrong (``kp_v_a_per_v`` as volts, ``..._pct_per_h`` as henries) fails.
    Currency (USD) is no FMI unit and a fitted coefficient with a fractional exponent none either:
    both are declared "1"."""
    import tomllib

    from components.parameters import data_files

    def parameters(table):
        for key, value in table.items():
            if isinstance(value, dict) and "value" in value and "unit" in value:
                yield key, value["unit"]
            elif isinstance(value, dict):
                yield from parameters(value)

    stated: dict[str, set[str]] = {}
    for path in data_files().glob("*.toml"):
        for name, unit in parameters(tomllib.loads(path.read_text())):
            stated.setdefault(name, set()).add(unit)

    def fmi(unit: str) -> str:
        if "USD" in unit or "^" in unit:
            return "1"
        return {"V/V": "1", "A/(V s)": "A/(V.s)", "Ah": "A.h"}.get(unit, unit)

    checked = 0
    for name in SOURCES:
        md = read_model_description(str(fmu_dir / f"{name}.fmu"))
        for v in md.modelVariables:
            if v.type == "Real" and v.causality == "parameter" and v.name in stated:
                assert {fmi(u) for u in stated[v.name]} == {v.unit}, (name, v.name, v.unit, stated[v.name])
                checked += 1
    assert checked > 100


def test_no_binary_ships_that_was_never_run_with_these_wrappers(fmu_dir):
    """Linux x86-64 only: pythonfmu's own win64 binary is left out, so a Windows host refuses the
    FMU by name instead of loading an untested runtime; beside the runtime, the interpreter the FMU
    carries."""
    import zipfile

    from orchestrator.exchange.interpreter import shared_library

    for name in SOURCES:
        with zipfile.ZipFile(fmu_dir / f"{name}.fmu") as fmu:
            binaries = sorted(n for n in fmu.namelist() if n.startswith("binaries/") and not n.endswith("/"))
        assert binaries == sorted([f"binaries/linux64/{name}.so", f"binaries/linux64/{shared_library().name}"])
