"""Host environments for the FMU host tests: for each Python 3.11-3.13 on the machine other than
the one running the tests, a venv under ``build/hosts/`` with fmpy, numpy and scipy.

    python tests/fmus/host_venvs.py      # make the missing ones (needs the package index)

Interpreters are looked for as ``python3.X`` on PATH and in pyenv's versions folder.
"""

from __future__ import annotations

import glob
import os
import shutil
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
HOSTS = REPO / "build" / "hosts"
HOST_VERSIONS = (11, 12, 13)
HOST_PACKAGES = ("fmpy", "numpy", "scipy")


def find_interpreter(minor: int) -> Path | None:
    """An executable of Python 3.<minor> with a shared libpython, or None."""
    candidates = [shutil.which(f"python3.{minor}")]
    pyenv = os.environ.get("PYENV_ROOT", str(Path.home() / ".pyenv"))
    candidates += sorted(glob.glob(f"{pyenv}/versions/3.{minor}.*/bin/python3.{minor}"), reverse=True)
    for candidate in candidates:
        if candidate and Path(candidate).is_file() and "/shims/" not in candidate:
            return Path(candidate)
    return None


def host_python(minor: int) -> Path | None:
    """The interpreter a test host of Python 3.<minor> runs: this one for the running version,
    else the venv made by :func:`make`; None if not made."""
    if sys.version_info[:2] == (3, minor):
        return Path(sys.executable)
    exe = HOSTS / f"py3.{minor}" / "bin" / "python"
    if not exe.is_file():
        return None
    probe = subprocess.run([str(exe), "-c", "import " + ", ".join(HOST_PACKAGES)], capture_output=True)
    return exe if probe.returncode == 0 else None


def make() -> int:
    """Make the missing venvs; 1 when an interpreter is here but its venv could not be made."""
    failed = 0
    for minor in HOST_VERSIONS:
        if sys.version_info[:2] == (3, minor):
            continue
        base = find_interpreter(minor)
        if base is None:
            print(f"Python 3.{minor}: not on this machine")
            continue
        if host_python(minor) is not None:
            print(f"Python 3.{minor}: {HOSTS / f'py3.{minor}'} is ready")
            continue
        venv = HOSTS / f"py3.{minor}"
        try:
            subprocess.run([str(base), "-m", "venv", "--clear", str(venv)], check=True)
            subprocess.run(
                [
                    str(venv / "bin" / "python"),
                    "-m",
                    "pip",
                    "install",
                    "--quiet",
                    "--disable-pip-version-check",
                    *HOST_PACKAGES,
                ],
                check=True,
            )
        except subprocess.CalledProcessError as exc:
            print(f"Python 3.{minor}: could not make {venv} ({exc})", file=sys.stderr)
            failed = 1
            continue
        print(f"Python 3.{minor}: made {venv}")
    return failed


if __name__ == "__main__":
    sys.exit(make())
