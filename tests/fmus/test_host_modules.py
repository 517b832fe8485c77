"""The FMUs carry their Python under a package name of their own (``fchev_fmu``), so a host with
its own ``components`` or ``orchestrator`` module runs them unaffected, and the FMUs' physics never
takes the place of the host's module. Each case runs in a fresh interpreter whose ``sys.path``
starts with a folder holding the host's own ``components`` and ``orchestrator`` packages."""

import json
import subprocess
import sys
import textwrap

import pytest

HOST_PACKAGES = ("components", "orchestrator")

SIMULATE = """
import fmpy
result = fmpy.simulate_fmu(FMU, stop_time=2.0, output_interval=0.1, input=INPUT, output=["v_bat_v", "soc"])
fmu_results = [float(result["v_bat_v"][-1]), float(result["soc"][-1])]
"""


def _host(tmp_path):
    """A folder with the host's own ``components`` and ``orchestrator`` packages (no physics)."""
    for name in HOST_PACKAGES:
        package = tmp_path / "host" / name
        package.mkdir(parents=True)
        (package / "__init__.py").write_text(f"OWNER = 'host'\nNAME = {name!r}\n")
    return tmp_path / "host"


def _run(tmp_path, fmu, body: str) -> dict:
    script = (
        textwrap.dedent(f"""
        import json, sys
        import numpy as np
        sys.path.insert(0, {str(_host(tmp_path))!r})
        FMU = {str(fmu)!r}
        INPUT = np.array([(0.0, 20.0), (2.0, 20.0)], dtype=[("time", float), ("i_bat_a", float)])
    """)
        + textwrap.dedent(body)
        + textwrap.dedent("""
        import components, orchestrator
        print(json.dumps({
            "owners": [components.OWNER, orchestrator.OWNER],
            "fmu_results": fmu_results,
            "fmu_package": sorted({m.split(".")[0] for m in sys.modules if m.startswith("fchev_fmu")}),
            "host_has_physics": any(m.startswith("components.") for m in sys.modules),
        }))
    """)
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("order", ["host modules imported first", "FMU run first"])
def test_a_host_with_its_own_components_and_orchestrator_modules(fmu_dir, tmp_path, order):
    fmu = fmu_dir / "Battery.fmu"
    if order == "host modules imported first":
        body = "import components, orchestrator\n" + SIMULATE
    else:
        body = SIMULATE
    seen = _run(tmp_path, fmu, body)
    assert seen["owners"] == ["host", "host"]  # the host's own modules, not the FMU's physics
    assert not seen["host_has_physics"]
    assert seen["fmu_package"] == ["fchev_fmu"]
    v_bat_v, soc = seen["fmu_results"]
    # the battery ran: 20 A for 2 s took 40 As from its 40 Ah rated (about 41.6 Ah maximum) at 70 %
    assert 40.0 / (3600 * 42.0) < 0.7 - soc < 40.0 / (3600 * 40.0)
    assert 45.0 < v_bat_v < 55.0
