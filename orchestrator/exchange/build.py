"""Build the project's FMUs with pythonfmu.

Every ``fmus/<Name>.py`` whose name starts with a capital letter is one FMU. Each FMU embeds,
in its ``resources/`` folder the package ``fchev_fmu`` (the shared wrapper support
``fmus/fmu_support.py`` and a copy of the physics package ``components`` with its parameter data
files, under names that cannot meet a host's own modules), the shipped drive cycles
(``cycles/``), and the interpreter it runs where no Python is installed: the building CPython's
library and the part of its standard library the FMU imports
(:mod:`orchestrator.exchange.interpreter`). The FMUs need no third-party package: their Python
(wrappers, physics, the bundled pythonfmu) is standard-library Python. In a Python host they run in
the host's interpreter.
"""

from __future__ import annotations

import argparse
import hashlib
import os
import shutil
import sys
import tempfile
import time
import zipfile
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING

from orchestrator.exchange import compiled

if TYPE_CHECKING:
    from orchestrator.exchange.interpreter import CarriedInterpreter

REPO_ROOT = Path(__file__).resolve().parents[2]
CHECKOUT = (REPO_ROOT / "fmus" / "fmu_support.py").is_file() and (REPO_ROOT / "pyproject.toml").is_file()
"""Running from the repository (a checkout, installed editable or not) rather than from a wheel."""


def _package_folder(name: str) -> Path:
    """Where an installed package's data folder is (the wheel carries fmus/ and cycles/ as data)."""
    import importlib.util

    spec = importlib.util.find_spec(name)
    if spec is None or not spec.submodule_search_locations:
        raise FmuBuildError(f"the package data '{name}' is missing: reinstall fchev-cosim")
    return Path(next(iter(spec.submodule_search_locations)))


def _user_cache() -> Path:
    import os
    from importlib.metadata import PackageNotFoundError, version

    try:
        release = version("fchev-cosim")
    except PackageNotFoundError:
        release = "unknown"
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return base / "fchev-cosim" / release / "fmus"


class FmuBuildError(RuntimeError):
    """Building one FMU failed; the message names it."""


if CHECKOUT:
    FMU_SOURCES = REPO_ROOT / "fmus"
    CYCLES_SOURCE = REPO_ROOT / "cycles"
    DEFAULT_OUT = REPO_ROOT / "build" / "fmus"
else:  # an installed wheel: its package data, FMUs built into the user's cache
    FMU_SOURCES = _package_folder("orchestrator.fmu_sources")
    CYCLES_SOURCE = _package_folder("components.cycles")
    DEFAULT_OUT = _user_cache()
COMPONENTS_SOURCE = Path(__import__("components").__file__).resolve().parent
FMU_REQUIREMENTS = "# none: the FMU's Python needs only the standard library\n"
RESOURCES_PACKAGE = "fchev_fmu"
"""The FMUs' own package in their resources (see ``fmus/fmu_support.py``)."""
FMU_OPTIONS = {"canGetAndSetFMUstate": True, "canSerializeFMUstate": True}


def available_fmus() -> list[str]:
    return sorted(p.stem for p in FMU_SOURCES.glob("*.py") if p.stem[:1].isupper())


def _stage_resources(staging: Path, compile_physics: bool = True) -> list[Path]:
    """The FMUs' shared resources: the package ``fchev_fmu`` (the wrapper support and a copy of the
    physics, imported by the wrappers under that name, its step's modules compiled where they can
    be: :mod:`orchestrator.exchange.compiled`), the shipped cycles and the requirements (none)."""
    from components.ems.fuzzy import write_surface_cache

    package = staging / RESOURCES_PACKAGE
    package.mkdir()
    (package / "__init__.py").write_text('"""The Python of a fchev-cosim FMU: wrapper support and physics."""\n')
    shutil.copy2(FMU_SOURCES / "fmu_support.py", package / "fmu_support.py")
    components = package / "components"
    shutil.copytree(
        COMPONENTS_SOURCE, components, ignore=shutil.ignore_patterns("__pycache__", "*.pyc", "*.surface.npz", "cycles")
    )
    for rules in sorted((components / "data").glob("ems_fuzzy*.toml")):
        write_surface_cache(rules)  # the EMS then starts without tabulating
    _, shared = compiled.compile_physics(package, enabled=compile_physics)
    cycles = staging / "cycles"
    shutil.copytree(CYCLES_SOURCE, cycles)
    requirements = staging / "requirements.txt"
    requirements.write_text(FMU_REQUIREMENTS)
    return [package, *shared, cycles, requirements]


def build_fmu(
    name: str, out_dir: Path, project_files: list[Path], runtime: RuntimeLibrary, carried: CarriedInterpreter | str
) -> Path:
    from pythonfmu.builder import FmuBuilder

    script = FMU_SOURCES / f"{name}.py"
    if not script.is_file():
        raise FmuBuildError(f"no FMU source {script}; known FMUs: {', '.join(available_fmus())}")
    try:
        path = Path(FmuBuilder.build_FMU(script, dest=out_dir, project_files=project_files, **FMU_OPTIONS))
        _post_process(path, runtime, _direct_feedthrough(script), carried)
    except Exception as exc:  # report which FMU failed, with the builder's reason
        raise FmuBuildError(f"building {name}.fmu failed: {type(exc).__name__}: {exc}") from exc
    return path


NATIVE_DIR = FMU_SOURCES / "native"
RUNTIME_SOURCES = {
    version: [NATIVE_DIR / "python_binding.c", NATIVE_DIR / "instance.c", NATIVE_DIR / f"fmi{version}_runtime.c"]
    for version in (2, 3)
}
"""The runtime's C sources for each FMI version: the shared layers and that version's binding."""
HELPER_SOURCE = NATIVE_DIR / "runtime_helper.py"
RUNTIME_DESCRIPTION = "fmu_runtime.txt"
REQUIRES_PYTHON = (3, 11)


class RuntimeLibrary:
    """The FMUs' native runtime for one FMI version (``fmus/native/``: the shared layers and
    ``fmi<version>_runtime.c``), compiled once per build with the system C compiler: one library
    serves every FMU of that version (it reads the slave's module name from the FMU's resources) and
    every Python from 3.11 on (it binds to one when the FMU is instantiated). The Python helper is
    embedded in it as a C string; the FMI headers are fmpy's."""

    def __init__(self, work_dir: Path, fmi_version: int = 2):
        import shutil as sh
        import subprocess

        import fmpy

        compiler = sh.which("gcc") or sh.which("cc")
        if not compiler:
            raise FmuBuildError("a C compiler (gcc or cc) is needed to build the FMUs' runtime library")
        header = work_dir / "runtime_helper.h"
        helper = HELPER_SOURCE.read_text()
        module = f"_fchev_runtime_helper_{hashlib.sha256(helper.encode()).hexdigest()[:12]}"
        from orchestrator.exchange.fmi3_description import TIME_VALUE_REFERENCE

        header.write_text(
            f"#define FCHEV_HELPER_SOURCE {_c_string(helper)}\n"
            f'#define FCHEV_HELPER_MODULE "{module}"\n'
            f"#define FCHEV_TIME_VR {TIME_VALUE_REFERENCE}u\n"
        )
        self.fmi_version = fmi_version
        self.path = work_dir / f"fmi{fmi_version}_runtime.so"
        # messages are cut to their buffers on purpose: -Wno-format-truncation
        command = [
            compiler,
            "-shared",
            "-fPIC",
            "-O2",
            "-fvisibility=hidden",
            "-Wall",
            "-Wextra",
            "-Wno-unused-parameter",
            "-Wno-format-truncation",
            f"-I{Path(fmpy.__file__).parent / 'c-code'}",
            f"-I{work_dir}",
            f"-I{NATIVE_DIR}",
            *map(str, RUNTIME_SOURCES[fmi_version]),
            "-o",
            str(self.path),
            "-ldl",
            "-lpthread",
            "-lm",
        ]
        proc = subprocess.run(command, capture_output=True, text=True)
        if proc.returncode != 0:
            raise FmuBuildError(f"compiling the FMI {fmi_version} runtime failed:\n{proc.stderr}")
        self.warnings = proc.stderr
        self.data = self.path.read_bytes()


def _c_string(text: str) -> str:
    """``text`` as a C string literal, one source line per line of text."""
    lines = text.splitlines(keepends=True)
    escaped = (line.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") for line in lines)
    return "\\\n".join(f'"{line}"' for line in escaped) if lines else '""'


def runtime_description(carried: CarriedInterpreter | str, platform: str) -> str:
    """``resources/fmu_runtime.txt``: what the FMU needs of a Python on the machine, and the
    interpreter it carries (the runtime's choice after $FCHEV_FMU_PYTHON) or why it carries none.
    Nothing in it depends on the folder or the venv of the build."""
    text = (
        "# How this FMU's native runtime finds Python: see docs/using-the-fmus.md\n"
        f"requires_python=>={REQUIRES_PYTHON[0]}.{REQUIRES_PYTHON[1]}\n"
        "requires_packages=\n"
    )
    if isinstance(carried, str):
        return text + f"carried_python=none ({carried})\n"
    return text + carried.description(platform)


def _direct_feedthrough(script: Path) -> dict[str, tuple[str, ...]]:
    """The wrapper's DIRECT_FEEDTHROUGH (output -> the inputs it follows within a step); {} if none."""
    import importlib.util

    spec = importlib.util.spec_from_file_location(f"_fchev_build_{script.stem}", script)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return dict(getattr(module, "DIRECT_FEEDTHROUGH", {}))


FIXED_DATE = (1980, 1, 1, 0, 0, 0)
FMI_VERSIONS = (2, 3)
FMI3_FOLDER = "fmi3"


def fmu_folder(out_dir: Path, fmi_version: int = 2) -> Path:
    """Where the FMUs of one FMI version are: the FMU folder itself for 2.0, its ``fmi3/`` for 3.0
    (the same file names, ``<Name>.fmu``, in both)."""
    return Path(out_dir) if fmi_version == 2 else Path(out_dir) / FMI3_FOLDER


def _read_fmu(fmu: Path) -> dict[str, bytes]:
    with zipfile.ZipFile(fmu) as src:
        return {info.filename: src.read(info.filename) for info in src.infolist() if not info.is_dir()}


DEFLATE_LEVEL = 1
"""zlib's fastest level: a third of the default's time for the 11 MB of the carried interpreter
(0.23 s against 0.66 s an FMU, 14 of them a build), 10 % larger FMUs (5.4 MB against 4.9 MB)."""


def _write_fmu(fmu: Path, files: dict[str, bytes]) -> None:
    """Entries in name order with a fixed date, so the same sources give the same file."""
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as dst:
        for name in sorted(files):
            info = zipfile.ZipInfo(name, date_time=FIXED_DATE)
            info.compress_type = zipfile.ZIP_DEFLATED
            info._compresslevel = DEFLATE_LEVEL  # the level of an entry given as a ZipInfo (3.13: compress_level)
            dst.writestr(info, files[name])


def _post_process(
    fmu: Path, runtime: RuntimeLibrary, feedthrough: dict[str, tuple[str, ...]], carried: CarriedInterpreter | str
) -> None:
    """One rewrite of the built FMU: the modelDescription completed
    (:mod:`orchestrator.exchange.model_description`), this project's runtime as the Linux binary,
    the interpreter it carries, the runtime's description in the resources, and a GUID from the
    contents."""
    from orchestrator.exchange.model_description import complete, content_guid, with_guid

    binary = f"binaries/linux64/{fmu.stem}.so"
    files = _read_fmu(fmu)
    if f"binaries/win64/{fmu.stem}.dll" not in files:
        raise FmuBuildError(
            f"{fmu.name}: pythonfmu wrote no win64 binary (is the pythonfmu in use the "
            "installed package, not a copy from an FMU's resources?)"
        )
    # pythonfmu's own win64 binary was never run with these wrappers: a Windows host that finds no
    # binary for its platform refuses the FMU with a message, where it would load that one and fail
    # in ways nobody has seen (docs/using-the-fmus.md: the WSL2 route)
    del files[f"binaries/win64/{fmu.stem}.dll"]
    files[binary] = runtime.data
    if not isinstance(carried, str):
        files.update(carried.entries("linux64"))
    files[f"resources/{RUNTIME_DESCRIPTION}"] = runtime_description(carried, "linux64").encode("utf-8")
    files["modelDescription.xml"] = complete(
        files["modelDescription.xml"],
        feedthrough,
        f">={REQUIRES_PYTHON[0]}.{REQUIRES_PYTHON[1]}",
        FMU_REQUIREMENTS.split(),
    )
    files["modelDescription.xml"] = with_guid(files["modelDescription.xml"], content_guid(files))
    _write_fmu(fmu, files)


def fmi3_fmu(fmu2: Path, out_dir: Path, runtime: RuntimeLibrary, carried: CarriedInterpreter | str) -> Path:
    """The FMI 3.0 build of a finished FMI 2.0 FMU: the same resources (wrapper, physics, cycles),
    the FMI 3.0 model description (:mod:`orchestrator.exchange.fmi3_description`), the FMI 3.0
    runtime as its one binary, and an instantiation token from the contents."""
    from orchestrator.exchange.fmi3_description import PLATFORM, fmi3_description, with_token
    from orchestrator.exchange.model_description import content_guid

    files = {n: d for n, d in _read_fmu(fmu2).items() if not n.startswith(("binaries/", "sources/"))}
    files[f"binaries/{PLATFORM}/{fmu2.stem}.so"] = runtime.data
    if not isinstance(carried, str):
        files.update(carried.entries(PLATFORM))
    files[f"resources/{RUNTIME_DESCRIPTION}"] = runtime_description(carried, PLATFORM).encode("utf-8")
    files["modelDescription.xml"] = fmi3_description(files["modelDescription.xml"])
    files["modelDescription.xml"] = with_token(files["modelDescription.xml"], content_guid(files))
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / fmu2.name
    _write_fmu(path, files)
    return path


ISOLATED_PACKAGES = ("pythonfmu", RESOURCES_PACKAGE)


@contextmanager
def _isolated_imports():
    """The installed pythonfmu and the staged wrapper support and physics, for the length of a build.

    After an FMU ran in this process, ``import pythonfmu`` (and ``fchev_fmu``)
    finds that FMU's own copies: they come first on ``sys.path`` and are in ``sys.modules``, and
    its pythonfmu has no binaries, so a build with it would write FMUs without their Windows
    library, or fail to see the wrappers' slave classes (as would a wrapper module left in
    ``sys.modules`` by an earlier build, whose classes derive from that build's pythonfmu). The
    build gets fresh imports, the installed pythonfmu first on ``sys.path``; the process's own
    modules are put back afterwards."""
    import importlib.metadata

    scripts = set(available_fmus())  # pythonfmu imports each wrapper by its bare name

    def ours(name: str) -> bool:
        return name in scripts or any(name == p or name.startswith(p + ".") for p in ISOLATED_PACKAGES)

    installed = Path(importlib.metadata.distribution("pythonfmu").locate_file("pythonfmu/__init__.py")).resolve()
    saved = {n: m for n, m in sys.modules.items() if ours(n)}
    for name in saved:
        del sys.modules[name]
    site = str(installed.parent.parent)
    sys.path.insert(0, site)
    try:
        yield
    finally:
        sys.path.remove(site)
        for name in [n for n in sys.modules if ours(n)]:
            del sys.modules[name]
        sys.modules.update(saved)


def build_all(
    out_dir: Path = DEFAULT_OUT,
    names: list[str] | None = None,
    fmi_versions: tuple[int, ...] = (2,),
    compile_physics: bool = True,
) -> list[Path]:
    """Build the named FMUs (default: all) of each FMI version in ``fmi_versions`` (see
    :func:`fmu_folder`) and return their paths. The 3.0 FMUs are made from the 2.0 build, which
    goes to a temporary folder when 2.0 is not asked for. ``compile_physics``: the physics' step
    compiled for this Python where it can be (:mod:`orchestrator.exchange.compiled`)."""
    out_dir = Path(out_dir)
    if out_dir.exists() and not out_dir.is_dir():
        raise FmuBuildError(f"the FMU folder {out_dir} is a file")
    unknown = sorted(set(fmi_versions) - set(FMI_VERSIONS))
    if unknown or not fmi_versions:
        raise FmuBuildError(f"FMI version {unknown or fmi_versions} is not built here; choose from {FMI_VERSIONS}")
    try:
        return _build_all(out_dir, names or available_fmus(), fmi_versions, compile_physics)
    except OSError as exc:  # a full disk, a file-size limit, a folder that cannot be written
        where = f" ({exc.filename})" if exc.filename else ""
        raise FmuBuildError(
            f"building the FMUs into {out_dir} failed: {exc.strerror or exc}{where}; the FMUs there are "
            "left as they were"
        ) from None


def _build_all(out_dir: Path, names: list[str], fmi_versions: tuple[int, ...], compile_physics: bool) -> list[Path]:
    out_dir.mkdir(parents=True, exist_ok=True)
    with _isolated_imports(), tempfile.TemporaryDirectory(prefix="fmu_resources_") as tmp:
        project_files = _stage_resources(Path(tmp), compile_physics)
        # pythonfmu imports each script in this process to read its variables: make the staged
        # copy of the physics importable for that.
        sys.path.insert(0, tmp)
        try:
            runtime = RuntimeLibrary(Path(tmp))
            carried = _carried(Path(tmp))
            staged = fmu_folder(Path(tmp) / "built", 2)
            staged.mkdir(parents=True)
            built = [build_fmu(name, staged, project_files, runtime, carried) for name in names]
            if 3 in fmi_versions:
                runtime3 = RuntimeLibrary(Path(tmp), fmi_version=3)
                fmi3 = [fmi3_fmu(path, fmu_folder(staged, 3), runtime3, carried) for path in built]
                built = (built if 2 in fmi_versions else []) + fmi3
            return [_put_in_place(path, out_dir / path.relative_to(staged)) for path in built]
        finally:
            sys.path.remove(tmp)


def _put_in_place(built: Path, path: Path) -> Path:
    """Move a finished FMU to ``path`` through a temporary file beside it renamed over it: a build
    that fails (a full disk) leaves the FMU that was there whole and no partial file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    handle, name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".partial", dir=path.parent)
    os.close(handle)  # a fresh name: no file of the user's beside it is ever written or removed
    partial = Path(name)
    try:
        shutil.copy2(built, partial)
        os.replace(partial, path)
    finally:
        partial.unlink(missing_ok=True)
    return path


def _carried(staging: Path) -> CarriedInterpreter | str:
    """The interpreter every FMU of this build carries (the closure of all wrappers' imports, so
    that the FMUs carry one and the same), or why there is none."""
    import importlib.metadata

    from orchestrator.exchange.interpreter import InterpreterError, carried_interpreter

    pythonfmu = Path(importlib.metadata.distribution("pythonfmu").locate_file("pythonfmu")).resolve()
    work = staging / "interpreter"
    work.mkdir()
    scripts = [FMU_SOURCES / f"{name}.py" for name in available_fmus()]
    try:
        return carried_interpreter([staging, pythonfmu.parent], scripts, work)
    except InterpreterError as exc:
        return str(exc)


def _newest_source_mtime() -> float:
    """Everything that goes into an FMU: wrappers, native runtime, physics and data, cycles, and this
    build with its unit table."""
    sources = [
        p
        for folder in (FMU_SOURCES, COMPONENTS_SOURCE, CYCLES_SOURCE)
        for p in folder.rglob("*")
        if p.is_file() and "__pycache__" not in p.parts
    ]
    sources += [Path(__file__)] + [
        Path(__file__).with_name(n)
        for n in ("units.py", "model_description.py", "fmi3_description.py", "interpreter.py")
    ]
    return max(p.stat().st_mtime for p in sources)


def fmi_version_of(path: Path) -> str | None:
    """The ``fmiVersion`` of an FMU file's model description, None if it is not a readable FMU."""
    import re

    try:
        with zipfile.ZipFile(path) as archive:
            head = archive.read("modelDescription.xml")[:4096].decode("utf-8", "replace")
    except (OSError, KeyError, zipfile.BadZipFile):
        return None
    found = re.search(r'fmiVersion="([^"]+)"', head)
    return found.group(1) if found else None


def ensure_built(out_dir: Path = DEFAULT_OUT, on_build=None, fmi_version: int = 2) -> list[Path]:
    """Build the FMUs of one FMI version unless every one exists and is newer than all its sources
    (``on_build()`` is called first when a build is needed: a command says what it is doing).
    Commands started at once share the folder: an exclusive lock on ``.build.lock`` in it makes one
    build while the others wait and then find the FMUs built (no command reads a half-written FMU)."""
    import fcntl

    out_dir = Path(out_dir)
    paths = [fmu_folder(out_dir, fmi_version) / f"{name}.fmu" for name in available_fmus()]

    def fresh() -> bool:
        return all(p.is_file() for p in paths) and min(p.stat().st_mtime for p in paths) >= _newest_source_mtime()

    def checked() -> list[Path]:  # a file in the folder that is not an FMU is the user's to remove
        for path in paths:
            if not zipfile.is_zipfile(path):
                raise FmuBuildError(f"{path} is not an FMU (not a zip archive); remove it, and the FMUs are rebuilt")
        return paths

    for path in paths:
        if path.exists() and not path.is_file():
            raise FmuBuildError(f"{path} is not a file; remove it, and the FMUs are rebuilt")
        found = fmi_version_of(path) if path.is_file() else None
        if found is not None and found != f"{fmi_version}.0":  # the other build's FMU is never overwritten
            hint = f"; use --fmu-dir {out_dir.parent} --fmi-version 3" if out_dir.name == FMI3_FOLDER else ""
            raise FmuBuildError(
                f"{path} is an FMI {found} FMU, not {fmi_version}.0 (an FMU folder holds the 2.0 FMUs and its "
                f"{FMI3_FOLDER}/ the 3.0 ones){hint}"
            )
    if fresh():
        return checked()
    if on_build is not None:
        on_build()
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        lock = open(out_dir / ".build.lock", "a")  # noqa: SIM115 (held for the build)
    except OSError as exc:
        raise FmuBuildError(f"cannot build the FMUs into {out_dir} ({exc.strerror})") from None
    with lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if fresh():  # another command built them while this one waited
            return checked()
        return build_all(out_dir, fmi_versions=(fmi_version,))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="build_fmus.py (or python -m orchestrator build-fmus)", description=__doc__.splitlines()[0]
    )
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"output folder (default: {DEFAULT_OUT})")
    parser.add_argument(
        "--fmi-version",
        choices=("2", "3", "both"),
        default="both",
        help="FMI 2.0 (into the output folder), 3.0 (into its fmi3/ subfolder) or both (default)",
    )
    parser.add_argument("names", nargs="*", help=f"FMUs to build (default: all of {', '.join(available_fmus())})")
    parser.add_argument(
        "--no-compile", action="store_true", help="leave the physics as Python source (no mypyc compilation)"
    )
    args = parser.parse_args(argv)
    versions = FMI_VERSIONS if args.fmi_version == "both" else (int(args.fmi_version),)
    start = time.perf_counter()
    try:
        paths = build_all(args.out, args.names or None, versions, compile_physics=not args.no_compile)
    except FmuBuildError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    for path in paths:
        print(f"built {path}")
    print(f"{len(paths)} FMUs in {time.perf_counter() - start:.2f} s; physics {compiled_account(paths[0])}")
    return 0


def compiled_account(fmu: Path) -> str:
    """What a built FMU says of its compiled physics (:mod:`orchestrator.exchange.compiled`)."""
    try:
        with zipfile.ZipFile(fmu) as archive:
            return archive.read(f"resources/{RESOURCES_PACKAGE}/{compiled.ACCOUNT_FILE}").decode().strip()
    except (OSError, KeyError, zipfile.BadZipFile):
        return "not compiled (the FMU says nothing of it)"
