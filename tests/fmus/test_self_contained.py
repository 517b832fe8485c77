"""FMUs that run on a machine with no Python: every FMU of both FMI versions in a C host (plain
environment) with every interpreter of this machine hidden, the FMUs' Python free of numpy and
scipy, and what the carried interpreter costs in size.

The hiding is a mount namespace (``unshare -m``, as root): every ``python*`` and ``libpython3*``
under the usual prefixes (pyenv's, the system's, bundled ones, venvs) gets /dev/null bound over it,
and the script proves inside the namespace that none of them runs or can be read before the hosts
start. The runtime then has only the interpreter the FMU carries
(``orchestrator/exchange/interpreter.py``), and says so through the logger.
"""

from __future__ import annotations

import os
import shlex
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from fmpy import read_model_description
from test_fmi3 import c_host3  # noqa: F401 (fixture)
from test_fmu_hosts import C_CASES, _expected, c_host, extract, plain_env  # noqa: F401 (fixture)

from orchestrator.exchange.build import available_fmus
from orchestrator.exchange.fmi3_description import PLATFORM, TIME_VALUE_REFERENCE

SEARCHED = ["/usr", "/opt", "/root", "/home", "/srv", "/tmp", sys.base_prefix, sys.prefix]
MAX_FMU_BYTES = 15 * 1024 * 1024


def _interpreters(keep: Path) -> list[str]:
    """Every Python executable and libpython under the usual prefixes (symlinks resolved), except
    what is inside ``keep`` (the FMUs under test)."""
    roots = sorted({str(Path(r).resolve()) for r in SEARCHED if Path(r).is_dir()})
    found = subprocess.run(
        ["find", *roots, "-xdev", "(", "-name", "python", "-o", "-name", "python3*", "-o", "-name", "libpython3*", ")"]
        + ["(", "-type", "f", "-o", "-type", "l", ")"],
        capture_output=True,
        text=True,
    ).stdout.split()
    paths = set()
    for name in found:
        path = Path(name).resolve()
        if path.is_file() and not path.is_relative_to(keep) and path.suffix not in (".py", ".supp", ".pc", ".conf"):
            paths.add(str(path))
    return sorted(paths)


def _host_command(version: int, host: Path, fmu_dir: Path, name: str, folder: Path) -> list[str]:
    md = read_model_description(str(fmu_dir / f"{name}.fmu"))
    vr = {v.name: v.valueReference for v in md.modelVariables}
    inp, value, out, _, _, steps, _ = C_CASES[name]
    platform = "linux64" if version == 2 else PLATFORM
    resources = (folder / "resources").as_uri() if version == 2 else str(folder / "resources") + os.sep
    command = [str(host), str(folder / "binaries" / platform / f"{name}.so"), md.guid, resources]
    command += [str(vr[inp]), str(value), str(vr[out]), str(steps), "0.01"]
    return command + ([str(TIME_VALUE_REFERENCE)] if version == 3 else [])


@pytest.mark.parametrize("version", [2, 3])
def test_every_fmu_runs_in_a_c_host_where_no_python_is_left(fmu_dir, tmp_path, c_host, c_host3, version):  # noqa: F811
    if os.geteuid() != 0:
        pytest.skip("hiding the machine's interpreters needs root (a mount namespace)")
    folder_of = fmu_dir if version == 2 else fmu_dir / "fmi3"
    keep = tmp_path / "fmus"
    host = c_host if version == 2 else c_host3
    runs = []
    for name in C_CASES:
        folder = extract(folder_of / f"{name}.fmu", keep / name)
        runs.append((name, _host_command(version, host, folder_of, name, folder)))
    hidden = _interpreters(keep)
    assert any("libpython3" in p for p in hidden), "no interpreter found to hide: the search is wrong"
    lines = ["set -e"] + [f"mount --bind /dev/null {shlex.quote(p)}" for p in hidden]
    # the proof, inside the namespace: nothing of them is readable, no python runs from PATH
    lines += [f"test ! -s {shlex.quote(p)}" for p in hidden]
    lines += ["for p in python python3 python3.10 python3.11 python3.12 python3.13; do"]
    lines += ['  if command -v "$p" >/dev/null && "$p" -c 1 2>/dev/null; then echo "$p still runs" >&2; exit 3; fi']
    lines += ["done"]
    for name, command in runs:
        extra = f"C_HOST_INPUT_AT_INIT={C_CASES[name][6]} " if C_CASES[name][6] is not None else ""
        log = shlex.quote(str(tmp_path / f"{name}.log"))
        lines.append(f"echo '== {name}'; {extra}C_HOST_LOGGING=1 {shlex.join(command)} 2>{log}; echo; cat {log}")
    script = tmp_path / "hidden.sh"  # a file: thousands of mounts exceed one argument's length limit
    script.write_text("\n".join(lines) + "\n")
    command = ["unshare", "-m", "sh", str(script)]
    proc = subprocess.run(command, capture_output=True, text=True, timeout=600, env=plain_env())
    if proc.returncode != 0 and "unshare failed" in proc.stderr:
        pytest.skip(f"no mount namespace here: {proc.stderr.strip()}")
    assert proc.returncode == 0, proc.stderr[-3000:] + proc.stdout[-3000:]
    blocks = {b.split("\n", 1)[0].strip(): b.split("\n", 1)[1] for b in proc.stdout.split("== ")[1:]}
    assert list(blocks) == list(C_CASES), proc.stdout[-3000:]
    for name, text in blocks.items():
        assert "carried by the FMU" in text, f"{name}: {text}"
        numbers = text.strip().splitlines()[0].split()
        after, before = float(numbers[0]), float(numbers[1])
        assert after - before == pytest.approx(_expected(name), abs=C_CASES[name][4]), (name, text)


STRATEGY_SCRIPT = """
import sys
sys.modules["numpy"] = None
sys.modules["scipy"] = None
resources = sys.argv[1]
sys.path.insert(0, resources)
import importlib.util
spec = importlib.util.spec_from_file_location("EMS", resources + "/EMS.py")
module = importlib.util.module_from_spec(spec)
spec.loader.exec_module(module)
for strategy in sys.argv[2:]:
    slave = module.EMS(instance_name="ems", resources=resources, visible=False)
    slave.setup_experiment(0.0, None, None)
    slave.enter_initialization_mode()
    slave.strategy = strategy
    slave.p_load_w = 4000.0
    if strategy == "mpc":
        slave.mpc_predictor, slave.preview_cycle = "preview", "udds"
    slave.exit_initialization_mode()
    for k in range(30):
        slave.do_step(0.1 * k, 0.1)
    print(strategy, slave.p_load_filtered_w)
"""


def test_every_ems_strategy_steps_without_numpy_or_scipy(fmu_dir, tmp_path):
    """The EMS FMU's Python in an isolated interpreter where importing numpy or scipy fails: every
    registered strategy starts and steps (the carried interpreter has neither)."""
    from components.ems.registry import strategy_names

    folder = extract(fmu_dir / "EMS.fmu", tmp_path)
    names = list(strategy_names())
    proc = subprocess.run(
        [sys.executable, "-I", "-S", "-c", STRATEGY_SCRIPT, str(folder / "resources"), *names],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    stepped = [line.split()[0] for line in proc.stdout.splitlines()]
    assert stepped == names
    assert all(float(line.split()[1]) > 0 for line in proc.stdout.splitlines())  # the filter followed the load


def test_each_fmu_carries_its_interpreter_within_15_mb(fmu_dir):
    """Size: the carried libpython, standard library and extension modules, with the FMU's own
    files, stay under 15 MB; the runtime description names the interpreter and the glibc it needs
    and nothing of the building machine's folders."""
    for folder, platform in ((fmu_dir, "linux64"), (fmu_dir / "fmi3", PLATFORM)):
        for name in available_fmus():
            fmu = folder / f"{name}.fmu"
            assert fmu.stat().st_size <= MAX_FMU_BYTES, (fmu, fmu.stat().st_size)
            with zipfile.ZipFile(fmu) as archive:
                names = archive.namelist()
                description = archive.read("resources/fmu_runtime.txt").decode()
            assert any(n.startswith(f"binaries/{platform}/libpython3.") for n in names), fmu
            assert any(n.startswith("resources/python/lib/python3") and n.endswith(".zip") for n in names), fmu
            assert "requires_glibc=>=2." in description and f"carried_library=binaries/{platform}/" in description
            assert sys.prefix not in description and "built_with" not in description, description


@pytest.mark.slow
def test_a_build_from_another_venv_and_folder_gives_the_same_bytes(fmu_dir, tmp_path):
    """The same sources and the same CPython give byte-identical FMUs from another venv (made
    from this interpreter) and another copy of the sources: nothing of the building machine's
    folders is in them (the carried interpreter included)."""
    import shutil

    repo = Path(__file__).resolve().parents[2]
    copy = tmp_path / "sources"
    copy.mkdir()
    for part in ("build_fmus.py", "pyproject.toml", "fmus", "src", "orchestrator", "cycles"):
        source = repo / part
        if source.is_dir():
            shutil.copytree(
                source, copy / part, symlinks=True, ignore=shutil.ignore_patterns("__pycache__", "*.surface.npz")
            )
        else:
            shutil.copy2(source, copy / part)
    venv = tmp_path / "venv"
    subprocess.run(
        [sys.executable, "-m", "venv", "--without-pip", "--system-site-packages", str(venv)], check=True, timeout=300
    )
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": f"{copy / 'src'}:{copy}"}
    proc = subprocess.run(
        [str(venv / "bin" / "python"), str(copy / "build_fmus.py"), "--out", str(out)],
        capture_output=True,
        text=True,
        timeout=900,
        env=env,
        cwd=copy,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    for name in available_fmus():
        for relative in (f"{name}.fmu", f"fmi3/{name}.fmu"):
            assert (out / relative).read_bytes() == (fmu_dir / relative).read_bytes(), relative
