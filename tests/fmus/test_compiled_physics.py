"""The FMUs carry the physics' step compiled with mypyc for the Python that built them, beside its
source (orchestrator/exchange/compiled.py): a host with that Python runs the compiled modules and
gets the source's numbers to the bit; a build that cannot compile says why and ships the source."""

import subprocess
import sys
import sysconfig
import textwrap
import zipfile

import pandas as pd
import pytest

from orchestrator.exchange import compiled
from orchestrator.exchange.build import RESOURCES_PACKAGE, _stage_resources, build_all, compiled_account

SUFFIX = sysconfig.get_config_var("EXT_SUFFIX")

RUN = """
import sys
from orchestrator.case import Case, run_case
fmu_dir, topology, out = sys.argv[1:4]
result = run_case(Case(topology=topology, stop_time_s=200.0), fmu_dir)
assert result.completed, result.error
result.steps.to_parquet(out)
print(sys.modules["fchev_fmu.components.converters"].__file__)
"""


def test_the_fmus_carry_the_step_compiled_for_this_python(fmu_dir):
    with zipfile.ZipFile(fmu_dir / "Converters.fmu") as archive:
        names = set(archive.namelist())
    package = f"resources/{RESOURCES_PACKAGE}/components"
    for module in compiled.COMPILED_MODULES:
        assert f"{package}/{module}{SUFFIX}" in names, module
        assert f"{package}/{module}.py" in names, module  # the source, for every other Python
    assert any(n.startswith("resources/") and n.count("/") == 1 and n.endswith(SUFFIX) for n in names)
    account = compiled_account(fmu_dir / "Converters.fmu")
    assert account.startswith("compiled with mypy"), account
    assert f"{sys.version_info.major}.{sys.version_info.minor}" in account


def _run(fmu_dir, topology: str, out) -> str:
    proc = subprocess.run(
        [sys.executable, "-c", RUN, str(fmu_dir), topology, str(out)], capture_output=True, text=True, timeout=600
    )
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.stdout.strip().splitlines()[-1]


@pytest.mark.parametrize("topology", ["uc_on_bus", pytest.param("fully_active", marks=pytest.mark.slow)])
def test_the_compiled_physics_runs_and_gives_the_sources_numbers_to_the_bit(fmu_dir, tmp_path, topology):
    """Each run in a process of its own: the first FMU a process loads gives every later one its
    ``fchev_fmu`` package."""
    source_fmus = tmp_path / "source"
    build_all(source_fmus, compile_physics=False)
    assert compiled_account(source_fmus / "Converters.fmu").startswith("not compiled")
    ran_compiled = _run(fmu_dir, topology, tmp_path / "compiled.parquet")
    ran_source = _run(source_fmus, topology, tmp_path / "source.parquet")
    assert ran_compiled.endswith(f"converters{SUFFIX}")
    assert ran_source.endswith("converters.py")
    a, b = pd.read_parquet(tmp_path / "compiled.parquet"), pd.read_parquet(tmp_path / "source.parquet")
    assert len(a) == 4001
    pd.testing.assert_frame_equal(a, b, check_exact=True)


def _staged_copy(tmp_path):
    """A staged ``fchev_fmu`` package as the build stages it, left as source."""
    stage = tmp_path / "stage"
    stage.mkdir()
    _stage_resources(stage, compile_physics=False)
    return stage / RESOURCES_PACKAGE


def test_a_type_error_leaves_the_source_and_the_fmu_says_why(tmp_path, monkeypatch):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    package = _staged_copy(tmp_path)
    numerics = package / "components" / "numerics.py"
    numerics.write_text(numerics.read_text() + "\n\ndef broken() -> int:\n    return 'not an int'\n")
    account, beside = compiled.compile_physics(package)
    assert account.startswith("not compiled (") and "numerics.py" in account and "error" in account, account
    assert beside == []
    assert not list(package.parent.rglob(f"*{SUFFIX}"))
    assert (package / compiled.ACCOUNT_FILE).read_text().strip() == account


def test_without_mypy_the_build_says_so(tmp_path, monkeypatch):
    monkeypatch.setattr(compiled, "_tool_versions", lambda: None)
    package = _staged_copy(tmp_path)
    account, beside = compiled.compile_physics(package)
    assert account.startswith("not compiled: mypy or a C compiler is not installed"), account
    assert beside == [] and not list(package.parent.rglob(f"*{SUFFIX}"))


def test_the_compiled_modules_load_under_their_package_name(fmu_dir, tmp_path):
    """The extension modules are named for ``fchev_fmu.components``, not ``components``: imported
    from the FMU's resources they are the package's own modules."""
    zipfile.ZipFile(fmu_dir / "FuelCell.fmu").extractall(tmp_path)
    code = textwrap.dedent(f"""
        import sys
        sys.path.insert(0, {str(tmp_path / "resources")!r})
        from fchev_fmu.components.fuel_cell import FuelCell, FuelCellDatasheet
        import fchev_fmu.components.fuel_cell as module
        model = FuelCell(FuelCellDatasheet.default())
        state = model.initial_state()
        model.step(state, 40.0, 0.05)
        print(module.__file__, repr(model.outputs(state, 40.0).v_fc_v))
    """)
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    path, value = proc.stdout.split()
    assert path.endswith(f"fuel_cell{SUFFIX}")
    assert 40.0 < float(value) < 70.0


def test_the_cache_keeps_the_most_recently_used_builds_and_nothing_else_is_touched(tmp_path):
    import os

    builds = [tmp_path / f"mypyc-{k:016x}" for k in range(compiled.KEPT_BUILDS + 3)]
    for k, build in enumerate(builds):  # build k used at time k: the last is the newest
        build.mkdir()
        (build / "module.so").write_bytes(b"")
        os.utime(build, (1e9 + k, 1e9 + k))
    foreign = [tmp_path / "mypyc-notours", tmp_path / "step-loop-0123456789abcdef.so", tmp_path / "mine"]
    foreign[0].mkdir()
    foreign[1].write_bytes(b"")
    foreign[2].mkdir()
    keep = builds[0]  # the build just made is kept, whatever its time
    compiled._prune(tmp_path, keep=keep)
    left = [p for p in builds if p.exists()]
    assert left == [keep, *builds[-(compiled.KEPT_BUILDS - 1) :]]
    assert all(p.exists() for p in foreign)
