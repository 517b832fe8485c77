"""The interpreter an FMU carries, so that it runs where no Python is installed.

The FMUs' step path is standard-library Python (``components`` reads cycles, surfaces and networks
without numpy), so an FMU needs a CPython and the part of its standard library the wrappers import,
and nothing else. The build packs, from the CPython that builds:

* ``binaries/<platform>/libpython3.X.so.1.0``: its shared library, stripped of symbols it does not
  export (5.7 MB for 3.11);
* ``resources/python/lib/python3X.zip``: the standard-library modules the wrappers, the physics, the
  bundled pythonfmu and the runtime's helper import (found by :mod:`modulefinder`, function-level
  imports included), compiled to unchecked hash-based ``.pyc`` (so the same sources give the same
  bytes), stored uncompressed so that importing needs no zlib (the FMU archive deflates them);
* ``resources/python/lib/python3.X/lib-dynload/``: the extension modules among them whose libraries
  are the C library's own and zlib's (``_hashlib``, which needs OpenSSL, is left out: ``hashlib``
  then uses its built-in SHA-2).

That is the layout CPython derives from its home: the runtime (``fmus/native/python_binding.c``)
starts the carried library with ``resources/python`` as home, isolated (no site, no user site, no
PYTHON* variables). A host that already runs a Python (fmpy) keeps using its own; what the FMU
needs of the machine is then x86-64 Linux with glibc at least :attr:`CarriedInterpreter.glibc`.

A CPython built without ``--enable-shared`` has no library to carry: the FMUs are built without an
interpreter and say so (``resources/fmu_runtime.txt``); they then need a Python on the machine.
"""

from __future__ import annotations

import io
import re
import shutil
import subprocess
import sys
import sysconfig
import zipfile
from dataclasses import dataclass, field
from modulefinder import ModuleFinder
from pathlib import Path

HOME = "resources/python"
"""The carried interpreter's home inside the FMU (its ``sys.prefix``)."""
EXCLUDED = (
    "numpy",
    "scipy",
    "pandas",
    "mypy",
    "mypyc",
    "tkinter",
    "idlelib",
    "test",
    "unittest",
    "pydoc",
    "lib2to3",
    "ensurepip",
    "distutils",
    "setuptools",
    "pip",
    "curses",
    "sqlite3",
    "dbm",
    "ctypes",
    "asyncio",
    "multiprocessing",
    "concurrent",
    "http",
    "urllib.request",
    "ssl",
    "email",
    "socket",
    "pdb",
    "bdb",
    "cmd",
    "code",
    "codeop",
    "doctest",
    "difflib",
    "decimal",
    "_pydecimal",
    "tarfile",
    "gzip",
    "plistlib",
    "unicodedata",
    "stringprep",
)
"""Packages no FMU imports on its way (a function-level import of numpy serves analysis code that
the FMU never calls; the rest are imported only on paths of the standard library it does not take)."""
EXTRA_MODULES = ("encodings", "importlib.util", "json", "traceback", "xml.etree.ElementTree", "math")
"""Imported without an ``import`` statement modulefinder could see: the codecs (looked up by name at
start-up and when text is decoded) and the runtime helper's imports (it is a C string in the binary)."""
ALLOWED_LIBRARIES = re.compile(
    r"^(libc\.so\.6|libm\.so\.6|libpthread\.so\.0|libdl\.so\.2|librt\.so\.1|libutil\.so\.1|libz\.so\.1"
    r"|ld-linux-x86-64\.so\.2)$"
)
"""What a carried extension module may need of the machine: glibc's libraries and zlib."""


def is_carried(name: str) -> bool:
    """Whether an FMU's entry belongs to the interpreter it carries (a Python host, which runs the
    FMU in its own interpreter, needs none of them)."""
    parts = name.split("/")
    return name.startswith(HOME + "/") or (parts[0] == "binaries" and parts[-1].startswith("libpython3."))


class InterpreterError(RuntimeError):
    """The building CPython cannot be carried (the message says why)."""


@dataclass
class CarriedInterpreter:
    """The files of one carried interpreter, by their path in the FMU (``{platform}`` in a path is
    the FMI version's platform folder)."""

    version: str
    library: str
    files: dict[str, bytes] = field(default_factory=dict)
    glibc: str = ""
    """The newest glibc symbol version any carried binary needs."""

    def description(self, platform: str) -> str:
        return (
            f"carried_python={self.version}\n"
            f"carried_library=binaries/{platform}/{self.library}\n"
            f"carried_home={HOME}\n"
            f"requires_glibc=>={self.glibc}\n"
        )

    def entries(self, platform: str) -> dict[str, bytes]:
        return {name.replace("{platform}", platform): data for name, data in self.files.items()}


def shared_library() -> Path:
    """The building CPython's shared library, or InterpreterError."""
    if not sysconfig.get_config_var("Py_ENABLE_SHARED"):
        raise InterpreterError(
            f"{sys.executable} is built without --enable-shared: it has no libpython to carry "
            "(pyenv: PYTHON_CONFIGURE_OPTS=--enable-shared)"
        )
    name = sysconfig.get_config_var("INSTSONAME") or sysconfig.get_config_var("LDLIBRARY")
    path = Path(sysconfig.get_config_var("LIBDIR") or "") / name
    if not path.is_file():
        raise InterpreterError(f"the shared library {path} of {sys.executable} is missing")
    return path


def _stripped(path: Path, work: Path) -> bytes:
    """The binary without the symbols it does not export (as it is when ``strip`` is missing)."""
    tool = shutil.which("strip")
    if tool is None:
        return path.read_bytes()
    out = work / (path.name + ".stripped")
    proc = subprocess.run([tool, "--strip-unneeded", "-o", str(out), str(path)], capture_output=True)
    return out.read_bytes() if proc.returncode == 0 else path.read_bytes()


def _dynamic_needs(data: bytes, work: Path) -> tuple[list[str], str]:
    """(the libraries an ELF binary needs, the newest GLIBC_ symbol version it uses), by readelf."""
    tool = shutil.which("readelf")
    if tool is None:
        raise InterpreterError("readelf (binutils) is needed to check what a carried binary needs of the machine")
    probe = work / "probe.so"
    probe.write_bytes(data)
    dynamic = subprocess.run([tool, "-d", str(probe)], capture_output=True, text=True).stdout
    symbols = subprocess.run([tool, "--dyn-syms", "-W", str(probe)], capture_output=True, text=True).stdout
    versions = {tuple(map(int, v.split("."))) for v in re.findall(r"@GLIBC_([0-9.]+)", symbols)}
    newest = ".".join(map(str, max(versions))) if versions else ""
    return re.findall(r"\(NEEDED\)\s+Shared library: \[([^\]]+)\]", dynamic), newest


_COMPILE = """
import importlib.util, sys
from importlib._bootstrap_external import _code_to_hash_pyc
from pathlib import Path
out = Path(sys.argv[1])
for k, line in enumerate(sys.stdin.read().splitlines()):
    path, relative = line.split("\\t")
    source = Path(path).read_bytes()
    code = compile(source, "<fmu-python>/" + relative, "exec", dont_inherit=True)
    pyc = _code_to_hash_pyc(code, importlib.util.source_hash(source), checked=False)
    (out / f"{k}.pyc").write_bytes(bytes(pyc))
"""


def _pycs(sources: list[tuple[Path, str]], work: Path) -> list[bytes]:
    """Unchecked hash-based ``.pyc`` of each (source file, name in the archive), compiled in a fresh
    interpreter (isolated, no site): marshal writes a string as interned or not, and by reference or
    not, by what the process holds when it compiles, so compiling in the build's own process made
    the bytes depend on what that process had run before (a test session's history). The same
    sources then give the same bytes, wherever and after whatever they are built."""
    out = work / "pyc"
    out.mkdir()
    listing = "".join(f"{path}\t{name}\n" for path, name in sources)
    proc = subprocess.run(
        [sys.executable, "-I", "-S", "-X", "utf8", "-c", _COMPILE, str(out)],
        input=listing.encode("utf-8"),
        capture_output=True,
        timeout=600,
    )
    if proc.returncode != 0:
        raise InterpreterError(f"compiling the carried standard library failed: {proc.stderr.decode()[-500:]}")
    return [(out / f"{k}.pyc").read_bytes() for k in range(len(sources))]


def _version_key(version: str) -> tuple[int, ...]:
    return tuple(int(v) for v in version.split(".")) if version else ()


def carried_interpreter(packages: list[Path], scripts: list[Path], work: Path) -> CarriedInterpreter:
    """The interpreter the FMUs of ``scripts`` carry, or InterpreterError. ``packages``: the folders
    the scripts' own packages are imported from (the staged ``fchev_fmu``, the pythonfmu the FMUs
    bundle); what they import of the standard library is carried, nothing of theirs."""
    library = shared_library()
    paths = sysconfig.get_paths()
    stdlib = Path(paths["stdlib"]).resolve()
    dynload = Path(sysconfig.get_config_var("DESTSHARED") or Path(paths["platstdlib"]) / "lib-dynload").resolve()
    own = [p.resolve() for p in packages] + [Path(paths[k]).resolve() for k in ("purelib", "platlib")]
    search = [str(p) for p in packages] + [str(stdlib), str(dynload)]
    finder = ModuleFinder(path=search, excludes=list(EXCLUDED))
    for script in scripts:
        finder.run_script(str(script))
    wanted = list(EXTRA_MODULES) + [
        f"encodings.{path.stem}"  # the East Asian codecs and IDNA left out
        for path in sorted((stdlib / "encodings").glob("*.py"))
        if not re.search(rb"import _codecs_|import unicodedata|import stringprep", path.read_bytes())
    ]
    for name in wanted:
        try:
            finder.import_hook(name)
        except ImportError as exc:
            raise InterpreterError(f"the standard library of {sys.executable} lacks {name} ({exc})") from None
    tag = f"{sys.version_info[0]}{sys.version_info[1]}"
    minor = f"python{sys.version_info[0]}.{sys.version_info[1]}"
    platform_library = f"binaries/{{platform}}/{library.name}"
    carried = CarriedInterpreter(".".join(map(str, sys.version_info[:3])), library.name)
    data = _stripped(library, work)
    _, carried.glibc = _dynamic_needs(data, work)
    carried.files[platform_library] = data
    archive = io.BytesIO()
    files = sorted({Path(m.__file__).resolve() for m in finder.modules.values() if m.__file__})
    files = [  # a module without a file is built into the interpreter
        p
        for p in files
        if not any(p.is_relative_to(s) for s in own) and not {"site-packages", "dist-packages"} & set(p.parts)
    ]  # the FMUs' own packages, and third-party ones, are not the interpreter's
    sources = [(p, p.relative_to(stdlib).as_posix()) for p in files if p.suffix == ".py" and p.is_relative_to(stdlib)]
    with zipfile.ZipFile(archive, "w", zipfile.ZIP_STORED) as z:
        for (_, relative), pyc in zip(sources, _pycs(sources, work), strict=True):
            z.writestr(zipfile.ZipInfo(relative[:-3] + ".pyc", date_time=(1980, 1, 1, 0, 0, 0)), pyc)
        for path in files:
            if path.is_relative_to(dynload):
                binary = _stripped(path, work)
                needs, glibc = _dynamic_needs(binary, work)
                if not all(ALLOWED_LIBRARIES.match(n) for n in needs):
                    continue  # needs a library a bare machine may lack: the module is left out
                carried.files[f"{HOME}/lib/{minor}/lib-dynload/{path.name}"] = binary
                if _version_key(glibc) > _version_key(carried.glibc):
                    carried.glibc = glibc
    carried.files[f"{HOME}/lib/python{tag}.zip"] = archive.getvalue()
    return carried
