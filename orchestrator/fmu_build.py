"""Build the project's FMUs with pythonfmu.

Every ``fmus/<Name>.py`` whose name starts with a capital letter is one FMU. Each FMU embeds,
in its ``resources/`` folder, the shared wrapper support (``fmus/fmu_support.py``), a copy of the
physics package ``components`` with its parameter data files, the shipped drive cycles
(``cycles/``), and a ``requirements.txt`` listing
the third-party packages the FMU imports from the host's Python (pythonfmu FMUs run in the host's
interpreter and bring no interpreter of their own).
"""

from __future__ import annotations

import argparse
import shutil
import sys
import tempfile
import time
import zipfile
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
FMU_SOURCES = REPO_ROOT / "fmus"
COMPONENTS_SOURCE = REPO_ROOT / "src" / "components"
CYCLES_SOURCE = REPO_ROOT / "cycles"
DEFAULT_OUT = REPO_ROOT / "build" / "fmus"
FMU_REQUIREMENTS = "numpy>=1.24\nscipy>=1.10\n"
FMU_OPTIONS = {"canGetAndSetFMUstate": True, "canSerializeFMUstate": True}


class FmuBuildError(RuntimeError):
    """Building one FMU failed; the message names it."""


def available_fmus() -> list[str]:
    return sorted(p.stem for p in FMU_SOURCES.glob("*.py") if p.stem[:1].isupper())


def _stage_resources(staging: Path) -> list[Path]:
    components = staging / "components"
    shutil.copytree(COMPONENTS_SOURCE, components,
                    ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    cycles = staging / "cycles"
    shutil.copytree(CYCLES_SOURCE, cycles)
    support = staging / "fmu_support.py"
    shutil.copy2(FMU_SOURCES / "fmu_support.py", support)
    requirements = staging / "requirements.txt"
    requirements.write_text(FMU_REQUIREMENTS)
    return [components, cycles, support, requirements]


def build_fmu(name: str, out_dir: Path, project_files: list[Path],
              native: NativeHostSupport | None = None) -> Path:
    from pythonfmu.builder import FmuBuilder

    script = FMU_SOURCES / f"{name}.py"
    if not script.is_file():
        raise FmuBuildError(f"no FMU source {script}; known FMUs: {', '.join(available_fmus())}")
    try:
        path = Path(FmuBuilder.build_FMU(script, dest=out_dir, project_files=project_files,
                                         **FMU_OPTIONS))
        _post_process(path, native)
    except Exception as exc:  # report which FMU failed, with the builder's reason
        raise FmuBuildError(f"building {name}.fmu failed: {type(exc).__name__}: {exc}") from exc
    return path


NATIVE_SOURCE = FMU_SOURCES / "native" / "pyshim.c"
SHIM_NAME = "libfchev_pyshim.so"


class NativeHostSupport:
    """Builds the libpython shim once and patches each FMU's Linux library to depend on it (see
    ``fmus/native/pyshim.c``): the FMU then loads in C hosts too, with this interpreter's libpython.
    Needs a shared libpython (``Py_ENABLE_SHARED``), gcc and patchelf; without them the FMUs are
    built for Python hosts only, and ``reason`` says why."""

    def __init__(self, work_dir: Path):
        import shutil as sh
        import subprocess
        import sysconfig

        self.shim: Path | None = None
        self.reason = ""
        soname = sysconfig.get_config_var("INSTSONAME")
        libdir = sysconfig.get_config_var("LIBDIR")
        if not sysconfig.get_config_var("Py_ENABLE_SHARED") or not soname:
            self.reason = f"{sys.executable} has no shared libpython"
            return
        beside_python = Path(sys.executable).parent / "patchelf"  # the pip package's binary
        gcc = sh.which("gcc") or sh.which("cc")
        self.patchelf = str(beside_python) if beside_python.is_file() else sh.which("patchelf")
        if not gcc or not self.patchelf:
            self.reason = "gcc and patchelf are needed"
            return
        self.shim = work_dir / SHIM_NAME
        library = soname.split(".so")[0].removeprefix("lib")
        subprocess.run([gcc, "-shared", "-fPIC", "-O2", f'-DFCHEV_LIBPYTHON="{soname}"', str(NATIVE_SOURCE),
                        "-o", str(self.shim), f"-L{libdir}", "-Wl,--no-as-needed", f"-l{library}",
                        f"-Wl,-rpath,{libdir}", "-ldl"], check=True, capture_output=True)

    def patch_binary(self, data: bytes) -> bytes:
        """The FMU's Linux library with a dependency on the shim and rpath $ORIGIN."""
        import subprocess

        with tempfile.TemporaryDirectory() as tmp:
            binary = Path(tmp) / "fmu.so"
            binary.write_bytes(data)
            subprocess.run([self.patchelf, "--add-needed", SHIM_NAME, "--set-rpath", "$ORIGIN", str(binary)],
                           check=True, capture_output=True)
            return binary.read_bytes()


def _post_process(fmu: Path, native: NativeHostSupport | None) -> None:
    """One rewrite of the built FMU: the units pythonfmu does not write (:mod:`orchestrator.units`)
    and, where possible, the libpython shim for C hosts."""
    from orchestrator.units import add_units

    binary = f"binaries/linux64/{fmu.stem}.so"
    with zipfile.ZipFile(fmu) as src:
        entries = [(info, src.read(info.filename)) for info in src.infolist()]
    shim = native.shim if native is not None else None
    with zipfile.ZipFile(fmu, "w", zipfile.ZIP_DEFLATED) as dst:
        for info, data in entries:
            if info.filename == "modelDescription.xml":
                data = add_units(data)
            elif info.filename == binary and shim is not None:
                data = native.patch_binary(data)
            dst.writestr(info, data)
        if shim is not None:
            dst.write(shim, f"binaries/linux64/{SHIM_NAME}")


def build_all(out_dir: Path = DEFAULT_OUT, names: list[str] | None = None) -> list[Path]:
    """Build the named FMUs (default: all) into ``out_dir`` and return their paths."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    names = names or available_fmus()
    with tempfile.TemporaryDirectory(prefix="fmu_resources_") as tmp:
        project_files = _stage_resources(Path(tmp))
        # pythonfmu imports each script in this process to read its variables: make the staged
        # copy of the physics importable for that.
        sys.path.insert(0, tmp)
        try:
            native = NativeHostSupport(Path(tmp))
            if native.shim is None:
                print(f"note: FMUs built for Python hosts only ({native.reason})", file=sys.stderr)
            return [build_fmu(name, out_dir, project_files, native) for name in names]
        finally:
            sys.path.remove(tmp)


def _newest_source_mtime() -> float:
    """Everything that goes into an FMU: wrappers, native shim, physics and data, cycles, and this
    build with its unit table."""
    sources = [p for folder in (FMU_SOURCES, COMPONENTS_SOURCE, CYCLES_SOURCE) for p in folder.rglob("*")
               if p.is_file() and "__pycache__" not in p.parts]
    sources += [Path(__file__), Path(__file__).with_name("units.py")]
    return max(p.stat().st_mtime for p in sources)


def ensure_built(out_dir: Path = DEFAULT_OUT) -> list[Path]:
    """Build the FMUs unless every one exists and is newer than all its sources."""
    out_dir = Path(out_dir)
    paths = [out_dir / f"{name}.fmu" for name in available_fmus()]
    if all(p.is_file() for p in paths) and \
            min(p.stat().st_mtime for p in paths) >= _newest_source_mtime():
        return paths
    return build_all(out_dir)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="build_fmus.py", description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT,
                        help=f"output folder (default: {DEFAULT_OUT.relative_to(REPO_ROOT)})")
    parser.add_argument("names", nargs="*", help=f"FMUs to build (default: all of "
                                                 f"{', '.join(available_fmus())})")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    try:
        paths = build_all(args.out, args.names or None)
    except FmuBuildError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    for path in paths:
        print(f"built {path}")
    print(f"{len(paths)} FMUs in {time.perf_counter() - start:.2f} s")
    return 0
